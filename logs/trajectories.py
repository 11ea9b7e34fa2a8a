"""A recording as arrays: every robot's cell, state and heading at every step.

What the viewers read (``fleet view``, ``fleet render``): ``read_trajectories(path)``
goes through ``/fleet/robots`` once and keeps, per recorded step and robot
(in the order of the first step's robots), its ``(row, col)``, its state (one
of ``STATES``) and its heading, with the map, its stations and the congestion
map (``/fleet/congestion``, when the run logged one).

>>> import tempfile, pathlib
>>> from fleet.envs.maps import load_map
>>> from fleet.logs import Recorder, RobotState
>>> path = pathlib.Path(tempfile.mkdtemp()) / "run.mcap"
>>> metrics = {"tasks_completed": 0, "throughput": 0.0, "waiting": 0, "collisions": 0}
>>> with Recorder(path, load_map("seed")) as rec:
...     rec.step(0, [RobotState("robot_0", 3, 9, "to_pick", (0, 5))], metrics)
...     rec.step(1, [RobotState("robot_0", 2, 9, "waiting", (0, 5))], metrics)
>>> run = read_trajectories(path)
>>> run.rows[:, 0].tolist(), run.cols[:, 0].tolist(), [STATES[s] for s in run.states[:, 0]]
([3, 2], [9, 9], ['moving', 'waiting'])
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.Grid_pb2 import Grid

from fleet.envs.maps import Warehouse
from fleet.logs._file import Recording, grid_warehouse
from fleet.logs._types import RecordingError

__all__ = ["HEADINGS", "STATES", "STATE_COLOURS", "Trajectories", "read_trajectories"]

#: What a robot is doing, as the viewers colour it (``state`` codes index this).
STATES = ("moving", "waiting", "working", "idle", "delayed", "broken down", "crashed")

#: Each state's colour (RGB, 0..255), those of the Foxglove layout where it has one.
STATE_COLOURS = {
    "moving": (41, 120, 245),  # blue
    "waiting": (250, 217, 38),  # yellow
    "working": (148, 77, 204),  # purple
    "idle": (140, 140, 153),  # grey
    "delayed": (237, 89, 191),  # pink: late, cannot move this step
    "broken down": (89, 31, 31),  # dark red: stopped, blocks its cell
    "crashed": (219, 26, 31),  # red
}

#: Headings of the turn model; ``NO_HEADING`` for grid robots.
HEADINGS = ("N", "E", "S", "W")
NO_HEADING = 255

# the recorder's phases (fleet.logs.RobotState.phase) as states
_STATE_OF = {"to_pick": 0, "to_station": 0, "waiting": 1, "picking": 2, "dropping": 2, "idle": 3, "parked": 3,
             "done": 3, "delayed": 4, "stopped": 5, "crashed": 6, "collided": 6}


@dataclass(frozen=True)
class Trajectories:
    """A recorded run: ``rows[k, i]``, ``cols[k, i]``, ``states[k, i]`` and
    ``headings[k, i]`` of robot ``i`` (named ``ids[i]``) at recorded step
    ``steps[k]``."""

    warehouse: Warehouse
    ids: tuple[str, ...]
    steps: np.ndarray  # (T,) int64
    rows: np.ndarray  # (T, n) int32
    cols: np.ndarray  # (T, n) int32
    states: np.ndarray  # (T, n) uint8, indices of STATES
    headings: np.ndarray  # (T, n) uint8, indices of HEADINGS or NO_HEADING
    congestion: np.ndarray | None = None  # (height, width) robot-steps waited in each cell
    step_seconds: float = 1.0
    metadata: dict = field(default_factory=dict)

    @property
    def robots(self) -> int:
        return len(self.ids)


def read_trajectories(path: str | Path) -> Trajectories:
    """Every robot's cell, state and heading at every recorded step of ``path``.

    A robot missing from a step keeps its last cell and shows as idle.

    Raises:
        RecordingError: a bad file, one without ``/map`` or without robots,
            or a robot's phase or cell that the map does not have.
    """
    path = Path(path)
    with Recording(path) as rec:
        name = rec.metadata.get("map", "map")
        warehouse = None
        congestion = None
        steps: list[int] = []
        ids: list[str] = []
        index: dict[str, int] = {}
        rows: list[np.ndarray] = []
        cols: list[np.ndarray] = []
        states: list[np.ndarray] = []
        heads: list[np.ndarray] = []
        for _, channel, message in rec.messages(["/map", "/fleet/robots", "/fleet/congestion"]):
            topic = channel.topic
            if topic == "/map":
                if warehouse is None:
                    warehouse = grid_warehouse(Grid.FromString(message.data), name)
                continue
            if topic == "/fleet/congestion":
                congestion = _waits(Grid.FromString(message.data))
                continue
            msg = json.loads(message.data)
            robots = msg["robots"]
            if not ids:
                ids = [r["id"] for r in robots]
                index = {r: i for i, r in enumerate(ids)}
            n = len(ids)
            r_ = rows[-1].copy() if rows else np.zeros(n, np.int32)
            c_ = cols[-1].copy() if cols else np.zeros(n, np.int32)
            s_ = np.full(n, _STATE_OF["idle"], np.uint8)
            h_ = heads[-1].copy() if heads else np.full(n, NO_HEADING, np.uint8)
            try:
                who = np.fromiter((index[r["id"]] for r in robots), np.int64, len(robots))
                s_[who] = np.fromiter((_STATE_OF[r["phase"]] for r in robots), np.uint8, len(robots))
            except KeyError as exc:
                raise RecordingError(f"{path}: step {msg.get('step')}: {exc.args[0]!r} is not a robot of the first "
                                     "step or a phase fleet records") from None
            r_[who] = np.fromiter((r["row"] for r in robots), np.int32, len(robots))
            c_[who] = np.fromiter((r["col"] for r in robots), np.int32, len(robots))
            if robots and robots[0].get("heading") is not None:
                h_[who] = np.fromiter((HEADINGS.index(r["heading"]) for r in robots), np.uint8, len(robots))
            steps.append(int(msg["step"]))
            rows.append(r_)
            cols.append(c_)
            states.append(s_)
            heads.append(h_)
        if warehouse is None:
            raise RecordingError(f"{path}: no /map message")
        if not steps:
            raise RecordingError(f"{path}: no robots recorded (no /fleet/robots message)")
        meta = dict(rec.metadata)
        step_ns = rec.step_ns
    out = Trajectories(warehouse, tuple(ids), np.asarray(steps, np.int64), np.stack(rows), np.stack(cols),
                       np.stack(states), np.stack(heads), congestion,
                       step_ns / 1e9 if step_ns else 1.0, meta)
    bad = (out.rows < 0) | (out.rows >= warehouse.height) | (out.cols < 0) | (out.cols >= warehouse.width)
    if bad.any():
        k, i = (int(v) for v in np.argwhere(bad)[0])
        raise RecordingError(f"{path}: step {int(out.steps[k])}: {ids[i]} at ({int(out.rows[k, i])}, "
                             f"{int(out.cols[k, i])}) is off the {warehouse.height} x {warehouse.width} map")
    return out


def _waits(grid: Grid) -> np.ndarray | None:
    """The ``waits`` field of a ``/fleet/congestion`` grid, row 0 the map's top."""
    f = next((f for f in grid.fields if f.name == "waits"), None)
    if f is None or grid.row_stride <= 0 or grid.cell_stride <= 0:
        return None
    width, height = grid.column_count, len(grid.data) // grid.row_stride
    raw = np.frombuffer(grid.data, np.uint8)[: height * grid.row_stride].reshape(height, grid.row_stride)
    cells = raw[:, : width * grid.cell_stride].reshape(height, width, grid.cell_stride)
    return np.ascontiguousarray(cells[:, :, f.offset : f.offset + 4]).view(np.float32)[:, :, 0][::-1].copy()
