"""Reading recordings back: steps as plain objects, a health report, recovery.

``iter_steps(path)`` gives one ``Step`` per simulation step (the robots'
states, the metrics, the events and any routes planned at that step), as the
recorder was handed them. ``read_metadata`` and ``read_warehouse`` give the
run's settings and its map. ``inspect(path)`` (``fleet.logs.checks``) reports
what a file holds and checks it (schemas, time order, timestamps, one message
per step, the map, and that no two robots ever collide); ``recover(path, out)``
(``fleet.logs.recovery``) copies every complete message of a file cut off
mid-write into a new, valid file. All three are importable from here.

Bad input raises ``RecordingError`` naming the file and the problem
(``run.mcap: not an MCAP file``, ``run.mcap: truncated at byte 81234; run
fleet inspect --recover``).

Example::

    from fleet.logs.reader import inspect, iter_steps
    for step in iter_steps("run.mcap"):
        print(step.step, step.metrics["throughput"], len(step.robots))
    report = inspect("run.mcap")
    print(report)            # a text summary; report.ok, report.failed
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from foxglove_schemas_protobuf.Grid_pb2 import Grid

from fleet.envs.maps import Cell, Warehouse
from fleet.logs._file import Recording, decode_event, decode_robots, decode_routes, grid_warehouse
from fleet.logs._types import Event, RecordingError, RobotState
from fleet.logs.checks import Check, Report, TopicInfo, inspect
from fleet.logs.recovery import recover

__all__ = [
    "Step",
    "iter_steps",
    "read_metadata",
    "read_warehouse",
    # from fleet.logs.checks and fleet.logs.recovery:
    "Check",
    "Report",
    "TopicInfo",
    "inspect",
    "recover",
]

_STEP_TOPICS = ("/fleet/robots", "/fleet/metrics", "/fleet/events", "/routes")


@dataclass(frozen=True)
class Step:
    """One simulation step read back from a recording.

    ``routes`` holds the paths planned at this step, by robot; an empty path
    means the robot's route was removed (it left, or its route was cleared).
    """

    step: int
    time_ns: int
    robots: tuple[RobotState, ...]
    metrics: dict[str, float | int]
    events: tuple[Event, ...] = ()
    routes: dict[str, tuple[Cell, ...]] = field(default_factory=dict)


def read_metadata(path: str | Path) -> dict[str, str]:
    """The run's ``fleet`` metadata record: map name and hash, robots, seed, ...

    Raises:
        RecordingError: for a missing, truncated or non-MCAP file.
    """
    with Recording(path) as rec:
        return dict(rec.metadata)


def read_warehouse(path: str | Path) -> Warehouse:
    """The run's map, rebuilt from ``/map`` (its ``content_hash`` equals the
    metadata's ``map_hash``).

    Raises:
        RecordingError: for a bad file, or one with no ``/map`` message.
    """
    with Recording(path) as rec:
        name = rec.metadata.get("map", "map")
        for _, _, message in rec.messages(["/map"]):
            return grid_warehouse(Grid.FromString(message.data), name)
    raise RecordingError(f"{path}: no /map message")


def iter_steps(path: str | Path) -> Iterator[Step]:
    """The recording's steps in order, as plain Python objects.

    Raises:
        RecordingError: for a missing, truncated or non-MCAP file.

    Example::

        waiting = [s.metrics["waiting"] for s in iter_steps("run.mcap")]
    """
    with Recording(path) as rec:
        current: dict[str, Any] | None = None

        def done(cur: dict[str, Any]) -> Step:
            step = cur["step"]
            if step is None:
                step = cur["time"] // rec.step_ns if rec.step_ns else 0
            return Step(step, cur["time"], cur["robots"], cur["metrics"], tuple(cur["events"]), cur["routes"])

        for _, channel, message in rec.messages(_STEP_TOPICS):
            if current is None or message.log_time != current["time"]:
                if current is not None:
                    yield done(current)
                current = {"time": message.log_time, "step": None, "robots": (), "metrics": {}, "events": [],
                           "routes": {}}
            topic = channel.topic
            if topic == "/fleet/robots":
                current["step"], current["robots"] = decode_robots(message.data)
            elif topic == "/fleet/metrics":
                metrics = json.loads(message.data)
                current["step"] = metrics.pop("step", current["step"])
                current["metrics"] = metrics
            elif topic == "/fleet/events":
                current["events"].append(decode_event(message.data))
            else:
                current["routes"].update(decode_routes(message.data))
        if current is not None:
            yield done(current)
