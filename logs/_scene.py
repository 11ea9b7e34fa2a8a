"""What Foxglove draws: the robots on ``/scene``, their routes on ``/routes``,
the map on ``/map``, the frames on ``/tf`` and the congestion map.

``/scene`` is one ``SceneUpdate`` kept across steps and updated in place;
``/routes`` is merged from cached wire encodings. Frames and colours are
defined in ``_types``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Grid_pb2 import Grid
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneEntityDeletion_pb2 import SceneEntityDeletion
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf.timestamp_pb2 import Timestamp

from fleet.envs.maps import Cell, Kind, Warehouse
from fleet.logs._types import (
    CLOSED_COLOUR,
    KIND_COLOURS,
    PHASE_COLOURS,
    WAREHOUSE_FRAME,
    WORLD_FRAME,
    RecordingError,
    Routes,
)

__all__ = ["HEADINGS", "RouteLines", "Scene", "SceneState", "cell_xy", "congestion_grid", "map_grid", "world_tf"]

#: One robot as drawn: row, col, phase, the phase it is drawn as, heading.
SceneState = tuple[int, int, str, str, "str | None"]
#: ``check(cell, step, what)``: the cell as ``(row, col)``, or a ``RecordingError``.
CellCheck = Callable[[Any, int, str], Cell]

_CUBE = (0.8, 0.8, 0.5)  # metres; the cube stands on the floor
_CUBE_TURN = (0.9, 0.55, 0.5)  # a robot of the turn model: longer along where it faces
_YAW = {"E": 0.0, "N": math.pi / 2, "W": math.pi, "S": -math.pi / 2}  # x east, y north
HEADINGS = frozenset(_YAW)
_LABEL_Z = 0.9
_ROUTE_Z = 0.05
_ROUTE_ALPHA = 0.7
_LABEL_RGBA = (0.08, 0.08, 0.1, 1.0)


def cell_xy(cell: Cell) -> tuple[float, float]:
    """The centre of a cell in the ``warehouse`` frame.

    >>> cell_xy((0, 0)), cell_xy((3, 9))
    ((0.5, -0.5), (9.5, -3.5))
    """
    return (cell[1] + 0.5, -cell[0] - 0.5)


# ---------------------------------------------------------------- /scene
class _Slot:
    """The parts of one robot's persistent scene entity that change per step."""

    __slots__ = ("cell", "cube", "cube_colour", "cube_pos", "drawn", "heading", "phase", "phase_value", "stamp",
                 "text_pos")

    def __init__(self, entity: Any) -> None:
        self.stamp = entity.timestamp
        cube = entity.cubes[0]
        self.cube = cube
        self.heading: str | None = None
        self.cube_pos = cube.pose.position
        self.cube_colour = cube.color
        self.text_pos = entity.texts[0].pose.position
        self.phase_value = entity.metadata[0]
        self.cell: Cell | None = None
        self.drawn = self.phase = ""


class Scene:
    """``/scene``: one ``SceneUpdate`` kept across steps and updated in place.

    Foxglove needs the whole scene in every message (so that scrubbing shows
    every robot), but between two steps most of it stays the same: only
    timestamps, moved cubes and changed colours are written.
    """

    def __init__(self) -> None:
        self.msg = SceneUpdate()
        self.slots: dict[str, _Slot] = {}

    def _add(self, rid: str) -> _Slot:
        # frame_locked: drawn in ``warehouse`` as it is now, whatever the entity's time
        e = self.msg.entities.add(frame_id=WAREHOUSE_FRAME, id=rid, frame_locked=True)
        cube = e.cubes.add()
        cube.pose.orientation.w = 1.0
        cube.pose.position.z = _CUBE[2] / 2
        cube.size.x, cube.size.y, cube.size.z = _CUBE
        cube.color.a = 1.0
        text = e.texts.add(billboard=True, font_size=14.0, scale_invariant=True, text=rid)
        text.pose.orientation.w = 1.0
        text.pose.position.z = _LABEL_Z
        text.color.r, text.color.g, text.color.b, text.color.a = _LABEL_RGBA
        e.metadata.add(key="phase")
        slot = _Slot(e)
        self.slots[rid] = slot
        return slot

    def departures(self, state: dict[str, SceneState]) -> list[str]:
        """The robots on the scene that are not in ``state``."""
        slots = self.slots
        if len(state) == len(slots) and all(rid in slots for rid in state):
            return []
        return [rid for rid in slots if rid not in state]

    def update(self, sec: int, nanos: int, state: dict[str, SceneState], departed: list[str]) -> bytes:
        """The serialized ``SceneUpdate`` for this step (``departed``: from ``departures``)."""
        slots = self.slots
        if len(state) != len(slots) or departed:
            if departed:  # rebuild without them (rare: robots leave at most once)
                self.msg = SceneUpdate()
                self.slots = slots = {}
                for rid in departed:
                    d = self.msg.deletions.add(type=SceneEntityDeletion.Type.MATCHING_ID, id=rid)
                    d.timestamp.seconds, d.timestamp.nanos = sec, nanos
            for rid in state:
                if rid not in slots:
                    self._add(rid)
        for rid, (r, c, phase, drawn, heading) in state.items():
            s = slots[rid]
            if s.heading != heading:  # the turn model: a long side along the heading, turned about z
                s.heading = heading
                yaw = _YAW[heading]
                s.cube.size.x, s.cube.size.y = _CUBE_TURN[0], _CUBE_TURN[1]
                s.cube.pose.orientation.w, s.cube.pose.orientation.z = math.cos(yaw / 2), math.sin(yaw / 2)
            s.stamp.seconds = sec
            s.stamp.nanos = nanos
            if s.cell != (r, c):
                s.cell = (r, c)
                x, y = c + 0.5, -r - 0.5
                s.cube_pos.x = s.text_pos.x = x
                s.cube_pos.y = s.text_pos.y = y
            if s.phase != phase:
                s.phase = s.phase_value.value = phase
                if s.drawn != drawn:
                    s.drawn = drawn
                    s.cube_colour.r, s.cube_colour.g, s.cube_colour.b = PHASE_COLOURS[drawn]
        data = self.msg.SerializeToString()
        if departed:
            del self.msg.deletions[:]
        return data


# ---------------------------------------------------------------- /routes
def _line_head(rgb: tuple[float, float, float]) -> bytes:
    """A route's ``LinePrimitive`` without its points, encoded."""
    line = LinePrimitive(type=LinePrimitive.Type.LINE_STRIP, thickness=0.12)
    line.pose.orientation.w = 1.0
    line.color.r, line.color.g, line.color.b = rgb
    line.color.a = _ROUTE_ALPHA
    return line.SerializeToString()


class RouteLines:
    """``/routes``: each replanned robot's path as a line strip in its phase's colour.

    ``check`` turns a route cell into ``(row, col)`` or raises the recorder's
    ``RecordingError``. The entity and its line strip are merged in from cached
    wire encodings made by the generated classes (the entity's head, the line's
    head in the robot's colour, one per point), which is much cheaper than
    setting the fields and copying ``Point3`` messages.
    """

    def __init__(self, path: Any, check: CellCheck) -> None:
        self.path = path
        self.check = check
        self.drawn: set[str] = set()  # robots with a route entity on /routes
        self.points: dict[Cell, bytes] = {}
        self.heads: dict[str, bytes] = {}
        self.line_heads = {drawn: _line_head(rgb) for drawn, rgb in PHASE_COLOURS.items()}

    def _point(self, cell: Any, step: int, rid: str) -> bytes:
        """A route cell's point, encoded as a one-point ``LinePrimitive``."""
        try:
            data = self.points.get(cell)
        except TypeError:  # a list
            cell = tuple(cell)
            data = self.points.get(cell)
        if data is None:
            r, c = self.check(cell, step, f"{rid}'s route cell")
            data = LinePrimitive(points=[Point3(x=c + 0.5, y=-r - 0.5, z=_ROUTE_Z)]).SerializeToString()
            self.points[(r, c)] = data
        return data

    def _path(self, path: Any, step: int, rid: Any) -> bool:
        """Whether the route ``path`` is empty; a ``RecordingError`` for a bad key or path."""
        if not isinstance(rid, str):
            raise RecordingError(f"{self.path}: step {step}: route keys must be robot names, got {rid!r}")
        try:
            return len(path) == 0
        except TypeError:
            raise RecordingError(f"{self.path}: step {step}: {rid}'s route must be a list of cells, got {path!r}") \
                from None

    def update(self, step: int, sec: int, nanos: int, routes: Routes | None, state: dict[str, SceneState],
               departed: list[str]) -> bytes | None:
        """The serialized ``SceneUpdate`` for this step's new routes and the
        routes of robots that left, or ``None`` where nothing changed."""
        msg = SceneUpdate()
        stamp = SceneEntity(timestamp=Timestamp(seconds=sec, nanos=nanos)).SerializeToString()
        gone = [rid for rid in departed if rid in self.drawn]
        drawn: list[str] = []
        for rid, path in (routes or {}).items():
            if self._path(path, step, rid):
                if rid in self.drawn:
                    gone.append(rid)
                continue
            head = self.heads.get(rid)
            if head is None:
                head = SceneEntity(frame_id=WAREHOUSE_FRAME, id=rid, frame_locked=True).SerializeToString()
                self.heads[rid] = head
            try:
                points = b"".join([self.points[cell] for cell in path])
            except (KeyError, TypeError):
                points = b"".join([self._point(cell, step, rid) for cell in path])
            robot = state.get(rid)
            e = msg.entities.add()
            e.MergeFromString(head + stamp)
            e.lines.add().MergeFromString(self.line_heads[robot[3] if robot is not None else "parked"] + points)
            drawn.append(rid)
        for rid in gone:
            d = msg.deletions.add(type=SceneEntityDeletion.Type.MATCHING_ID, id=rid)
            d.timestamp.seconds, d.timestamp.nanos = sec, nanos
        if not drawn and not gone:
            return None
        self.drawn.difference_update(gone)
        self.drawn.update(drawn)
        return msg.SerializeToString()


# ---------------------------------------------------------------- /map, /tf, /fleet/congestion
def _grid(shape: tuple[int, int], cells: np.ndarray, sec: int, nanos: int) -> Grid:
    """A ``Grid`` in frame ``warehouse`` of ``cells`` (H, W, bytes per cell), one cell per metre."""
    h, w = shape
    # Grid rows run along +y from the pose; the map's row 0 is its top (largest y).
    stride = cells.shape[2]
    grid = Grid(frame_id=WAREHOUSE_FRAME, column_count=w, row_stride=stride * w, cell_stride=stride,
                data=np.ascontiguousarray(cells[::-1]).tobytes())
    grid.timestamp.seconds, grid.timestamp.nanos = sec, nanos
    grid.pose.position.y = -float(h)
    grid.pose.orientation.w = 1.0
    grid.cell_size.x = grid.cell_size.y = 1.0
    return grid


def _fields(grid: Grid, names: Sequence[str]) -> None:
    for offset, name in enumerate(names):
        grid.fields.add(name=name, offset=offset, type=PackedElementField.NumericType.UINT8)


def map_grid(warehouse: Warehouse, sec: int, nanos: int, closed: Sequence[Cell] = ()) -> bytes:
    """``/map``: each cell's colour and kind, closed cells in ``CLOSED_COLOUR``."""
    w = warehouse
    kinds = np.asarray(w.kinds)
    shown = kinds.copy()
    if w.endpoints_inferred:
        cells = w.cells[w.endpoint_ids]
        shown[cells[:, 0], cells[:, 1]] = Kind.ENDPOINT
    palette = np.array([KIND_COLOURS[Kind(k)] for k in range(len(Kind))], dtype=np.uint8)
    cells = np.concatenate([palette[shown], kinds[..., None]], axis=2)  # (H, W, 5)
    for r, c in closed:  # closed now: drawn in their own colour (the kind field keeps the map)
        cells[r, c, :4] = CLOSED_COLOUR
    grid = _grid(w.shape, cells, sec, nanos)
    _fields(grid, ("red", "green", "blue", "alpha", "kind"))
    return grid.SerializeToString()


def congestion_grid(waits: np.ndarray, sec: int, nanos: int) -> bytes:
    """``/fleet/congestion``: each cell's count of waiting robot-steps (field
    ``waits``), coloured from transparent (none) through yellow to red (the most)."""
    shape = waits.shape
    counts = np.clip(waits, 0, None).astype(np.float32)
    top = float(counts.max()) or 1.0
    share = counts / top
    rgba = np.zeros(shape + (4,), dtype=np.uint8)
    rgba[..., 0] = 255
    rgba[..., 1] = (220 * (1.0 - share)).astype(np.uint8)
    rgba[..., 3] = np.where(counts > 0, 80 + 175 * share, 0).astype(np.uint8)
    cells = np.concatenate([rgba, counts[..., None].view(np.uint8).reshape(shape + (4,))], axis=2)
    grid = _grid(shape, cells, sec, nanos)
    grid.pose.position.z = 0.01  # just above /map
    _fields(grid, ("red", "green", "blue", "alpha"))
    grid.fields.add(name="waits", offset=4, type=PackedElementField.NumericType.FLOAT32)
    return grid.SerializeToString()


def world_tf(warehouse: Warehouse, sec: int, nanos: int) -> bytes:
    """``/tf``: the one translation from ``world`` (the map's centre) to ``warehouse``."""
    msg = FrameTransforms()
    tf = msg.transforms.add(parent_frame_id=WORLD_FRAME, child_frame_id=WAREHOUSE_FRAME)
    tf.timestamp.seconds, tf.timestamp.nanos = sec, nanos
    tf.translation.x = -warehouse.width / 2
    tf.translation.y = warehouse.height / 2
    tf.rotation.w = 1.0
    return msg.SerializeToString()
