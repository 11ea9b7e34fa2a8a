"""The recording's vocabulary: value types, the topic table, colours and frames.

Shared by the recorder and the reader, so that both sides of the file agree on
one definition of each topic, schema, colour and coordinate convention.

Frames: ``warehouse`` has its origin at the map's top-left corner, x along the
columns and y against the rows (so that north is up in Foxglove's top-down
view), one metre per cell: cell ``(row, col)`` is the square
``[col, col + 1] x [-row - 1, -row]`` and its centre is ``(col + 0.5, -row - 0.5)``.
``world`` has its origin at the map's centre; ``/tf`` carries the one
translation between them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

from fleet.envs.errors import FleetError
from fleet.envs.maps import Cell, Kind

__all__ = [
    "CHUNK_SIZE",
    "EVENT_KINDS",
    "EVENT_LEVELS",
    "Event",
    "CLOSED_COLOUR",
    "KIND_COLOURS",
    "Metrics",
    "PHASES",
    "PHASE_COLOURS",
    "RecordingError",
    "RobotState",
    "Routes",
    "TOPICS",
]


class RecordingError(FleetError):
    """A recording that cannot be written or read: names the file and the problem."""


class RobotState(NamedTuple):
    """One robot at one step, as the simulation loop hands it to the recorder.

    ``phase`` is one of ``PHASES``; ``goal`` is the ``(row, col)`` it is heading
    for, or ``None``; ``heading``, for robots of the turn model, is where it
    faces: ``"N"``, ``"E"``, ``"S"`` or ``"W"`` (``None`` in the grid model);
    ``errand``, for tasks of several errands (LoRR 2026), is ``(task id, the
    errand it is on counting from 1, errands in the task)``.

    >>> RobotState("robot_0", 3, 9, "to_pick", (0, 5))
    RobotState(id='robot_0', row=3, col=9, phase='to_pick', goal=(0, 5), heading=None, errand=None)
    """

    id: str
    row: int
    col: int
    phase: str
    goal: Cell | None
    heading: str | None = None
    errand: tuple[int, int, int] | None = None


class Event(NamedTuple):
    """Something that happened at a step, for the ``/fleet/events`` log.

    ``level`` is ``info``, ``warning`` or ``error``; ``robot`` the robot's name,
    or ``""`` for the fleet as a whole; ``kind`` a short snake_case tag, one of
    ``EVENT_KINDS`` for the loop's own events.

    >>> Event("info", "robot_2", "task_finished", "delivered at (0, 5)")
    Event(level='info', robot='robot_2', kind='task_finished', message='delivered at (0, 5)')
    """

    level: str  # "info" | "warning" | "error"
    robot: str  # "" for fleet-wide
    kind: str  # one of EVENT_KINDS for the loop's own events
    message: str


#: A step's figures by name, as ``Recorder.step`` takes them.
Metrics = Mapping[str, float | int]
#: Robot name -> its newly planned path, as ``Recorder.step`` takes them.
Routes = Mapping[str, Sequence[Cell]]

#: Phase -> the phase it is drawn as. The env's ``done`` and ``idle`` are
#: drawn as parked, ``collided`` as crashed, ``picking`` and ``dropping`` as
#: working.
PHASES: dict[str, str] = {
    "to_pick": "to_pick",
    "to_station": "to_station",
    "waiting": "waiting",
    "picking": "working",
    "dropping": "working",
    "idle": "parked",
    "parked": "parked",
    "done": "parked",
    "crashed": "crashed",
    "collided": "crashed",
    "delayed": "delayed",
    "stopped": "stopped",
}

#: RGB (0..1) of each drawn phase, for the robots' cubes and routes.
PHASE_COLOURS: dict[str, tuple[float, float, float]] = {
    "to_pick": (0.16, 0.47, 0.96),  # blue
    "to_station": (0.96, 0.55, 0.10),  # orange
    "waiting": (0.98, 0.85, 0.15),  # yellow
    "working": (0.58, 0.30, 0.80),  # purple
    "parked": (0.55, 0.55, 0.60),  # grey
    "crashed": (0.86, 0.10, 0.12),  # red
    "delayed": (0.93, 0.35, 0.75),  # pink: late (fleet.envs.faults), cannot move this step
    "stopped": (0.35, 0.12, 0.12),  # dark red: broken down, blocks its cell
}

#: RGBA (0..255) of each cell kind on ``/map``; inferred pick endpoints are
#: drawn as endpoints.
KIND_COLOURS: dict[Kind, tuple[int, int, int, int]] = {
    Kind.AISLE: (245, 245, 245, 255),
    Kind.SHELF: (60, 60, 70, 255),
    Kind.ENDPOINT: (250, 228, 150, 255),
    Kind.HOME: (190, 215, 250, 255),
    Kind.STATION: (90, 190, 110, 255),
}

#: RGBA of a closed cell on ``/map`` (``fleet.envs.faults``); its "kind" field keeps the map's kind.
CLOSED_COLOUR: tuple[int, int, int, int] = (230, 90, 30, 255)

EVENT_LEVELS = ("info", "warning", "error")
EVENT_KINDS = ("task_assigned", "task_finished", "replan", "deadlock", "collision", "crash", "interrupted",
               "order_arrived", "order_assigned", "order_picked", "order_delivered",
               "delay", "breakdown", "repaired", "closed", "reopened", "unreachable")

#: topic -> (schema name, schema encoding, message encoding)
TOPICS: dict[str, tuple[str, str, str]] = {
    "/map": ("foxglove.Grid", "protobuf", "protobuf"),
    "/tf": ("foxglove.FrameTransforms", "protobuf", "protobuf"),
    "/scene": ("foxglove.SceneUpdate", "protobuf", "protobuf"),
    "/routes": ("foxglove.SceneUpdate", "protobuf", "protobuf"),
    "/fleet/robots": ("fleet.RobotStates", "jsonschema", "json"),
    "/fleet/metrics": ("fleet.Metrics", "jsonschema", "json"),
    "/fleet/events": ("foxglove.Log", "protobuf", "protobuf"),
    "/fleet/congestion": ("foxglove.Grid", "protobuf", "protobuf"),
}

CHUNK_SIZE = 128 * 1024  # uncompressed bytes per chunk, by default: what a killed process can lose
NS = 1_000_000_000  # nanoseconds per second: recordings count time in integer nanoseconds
WORLD_FRAME = "world"
WAREHOUSE_FRAME = "warehouse"
METADATA_NAME = "fleet"
FLEET_WIDE = "fleet"  # the Log name of an event with no robot
METRIC_KEYS = ("tasks_completed", "throughput", "waiting", "collisions")
#: metadata keys the recorder writes itself
RESERVED_METADATA = ("map", "map_hash", "map_shape", "fleet_version", "step_seconds", "step_ns")
