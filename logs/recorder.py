"""The run recorder: one MCAP file per run, for Foxglove and for scripts.

The simulation loop calls ``Recorder.step`` once per step as an observer; the
environment never writes files. The file is written with the ``mcap``
package's writer: zstd-compressed chunks of whole steps, closed once they hold
128 KiB (uncompressed; three or four steps at 100 robots), message indexes,
chunk indexes, statistics and a summary.

======================== ============================ =========================================
topic                    schema (encoding)            when
======================== ============================ =========================================
``/map``                 ``foxglove.Grid`` (protobuf) first step: the map in frame
                                                      ``warehouse``, one cell per metre,
                                                      fields ``red green blue alpha kind``
``/tf``                  ``foxglove.FrameTransforms`` first step: ``world`` -> ``warehouse``
``/scene``               ``foxglove.SceneUpdate``     every step: per robot an entity (id = its
                                                      name) with a cube coloured by phase and
                                                      a text label; deletions for robots that
                                                      left
``/routes``              ``foxglove.SceneUpdate``     on replans: each replanned robot's path
                                                      as a line strip (deleted when the robot
                                                      leaves or its route is empty)
``/fleet/robots``        ``fleet.RobotStates`` (JSON) every step
``/fleet/metrics``       ``fleet.Metrics`` (JSON)     every step
``/fleet/events``        ``foxglove.Log`` (protobuf)  one message per event; ``name`` is the
                                                      robot (``fleet`` for fleet-wide), the
                                                      text is ``"<kind>: <message>"``
``/fleet/congestion``    ``foxglove.Grid`` (protobuf) once, at the end (``write_congestion``):
                                                      where robots waited, per cell, field
                                                      ``waits``
======================== ============================ =========================================

Time is simulation time: the log time, the publish time and every message's
own timestamp (Foxglove's ``timestamp`` fields; ``step`` in the JSON topics)
are ``step * step_ns`` integer nanoseconds, ``step_ns = round(step_seconds * 1e9)``.
A metadata record named ``fleet`` holds the map's name, shape and content hash,
the step length, the project's version and the caller's ``metadata``
(robots, seed, scheduler settings).

Encoding. Foxglove reads its schemas in protobuf or JSON; this recorder uses
protobuf (``foxglove-schemas-protobuf``). ``bench/encoding.py`` writes
``/scene`` plus ``/routes`` for 100 random-walking robots, 1000 steps, both ways
through the same writer settings; on this project's 2-core machine
(2026-12-12): protobuf 0.92-1.00 ms/step and 16.8 bytes per robot-step on disk,
JSON 2.10-2.18 ms/step and 20.8 bytes (both building a fresh message each
step). Protobuf is also what lets the recorder keep one ``SceneUpdate`` and
update it in place (``/scene`` then takes 0.07 ms per step) and merge routes in
from cached encodings. The two project topics stay JSON Schema, as their
contract says.

Cost (``bench/recorder_step.py``, same machine, 2026-12-19): ``Recorder.step``
with 100 robots on ``kiva-33x46``, about ten 32-cell route replans and four
events per step, takes 0.63 ms per step (building the 100 ``RobotState``
values 0.06 ms more), and the file holds 25 bytes per robot-step. In the
lifelong loop (1.8-2.5 ms per step here) that is +29 % wall time
(``bench/record.py --inline``; +49 to +66 % in later runs the same day);
``fleet.sim.simulate`` therefore runs the recorder in a second process
(``fleet.logs.background``): a median of +9.4 % over six runs of the bench.

Faults. On an exception or Ctrl-C inside ``with Recorder(...)`` the recorder
logs an ``interrupted`` event and closes a valid file; a Ctrl-C that lands
while a step is being written waits until that step is whole. Each completed
chunk is flushed to the OS at once, so a killed process loses at most the
chunk in progress (a few steps); ``fleet.logs.reader.recover`` gives back every
complete chunk, that is, every step before it. A write that fails (a full
disk) raises ``RecordingError`` naming the step, and the file is left as the
OS holds it, for ``recover``.

Example::

    from fleet.logs import Event, Recorder, RobotState
    with Recorder("run.mcap", warehouse, metadata={"robots": "2", "seed": "0"}) as rec:
        rec.step(0, [RobotState("robot_0", 3, 9, "to_pick", (1, 4))],
                 {"tasks_completed": 0, "throughput": 0.0, "waiting": 0, "collisions": 0},
                 events=[Event("info", "robot_0", "task_assigned", "pick at (1, 4)")],
                 routes={"robot_0": [(3, 9), (2, 9), (1, 9)]})
"""

from __future__ import annotations

import json
import math
import re
import signal
import threading
from collections.abc import Mapping, Sequence
from importlib.metadata import PackageNotFoundError, version
from operator import index
from pathlib import Path
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Grid_pb2 import Grid
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneEntityDeletion_pb2 import SceneEntityDeletion
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, IndexType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

from fleet.envs.maps import Cell, Kind, Warehouse
from fleet.logs._schemas import METRICS_SCHEMA, ROBOT_STATES_SCHEMA, schema_bytes
from fleet.logs._types import (
    CLOSED_COLOUR,
    EVENT_LEVELS,
    FLEET_WIDE,
    KIND_COLOURS,
    METADATA_NAME,
    METRIC_KEYS,
    PHASE_COLOURS,
    PHASES,
    RESERVED_METADATA,
    TOPICS,
    WAREHOUSE_FRAME,
    WORLD_FRAME,
    Event,
    RecordingError,
    RobotState,
)

__all__ = ["Event", "Recorder", "RecordingError", "RobotState", "fleet_version"]

_NS = 1_000_000_000
_LEVELS = {"info": Log.Level.INFO, "warning": Log.Level.WARNING, "error": Log.Level.ERROR}
_KIND = re.compile(r"[a-z][a-z0-9_]*\Z")
_PROTO = {"/map": Grid, "/tf": FrameTransforms, "/scene": SceneUpdate, "/routes": SceneUpdate, "/fleet/events": Log,
          "/fleet/congestion": Grid}
_JSON = {"/fleet/robots": ROBOT_STATES_SCHEMA, "/fleet/metrics": METRICS_SCHEMA}
_CUBE = (0.8, 0.8, 0.5)  # metres; the cube stands on the floor
_State = tuple[int, int, str, str, "str | None"]  # row, col, phase, phase drawn, heading
_CUBE_TURN = (0.9, 0.55, 0.5)  # a robot of the turn model: longer along where it faces
_YAW = {"E": 0.0, "N": math.pi / 2, "W": math.pi, "S": -math.pi / 2}  # x east, y north
_LABEL_Z = 0.9
_ROUTE_Z = 0.05
_ROUTE_ALPHA = 0.7
_LABEL_RGBA = (0.08, 0.08, 0.1, 1.0)


# A Ctrl-C between two records of a chunk would leave the chunk inconsistent,
# and one while a file is being finished would cut it short: SIGINT waits
# (where Python's own handler would raise it, on the main thread) until the
# writes are done, then surfaces.
def hold_sigint() -> tuple[list[int] | None, Any]:
    """Hold SIGINT; returns what ``release_sigint`` needs."""
    if threading.current_thread() is not threading.main_thread() or (
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        return None, None
    pending: list[int] = []
    return pending, signal.signal(signal.SIGINT, lambda signum, frame: pending.append(signum))


def release_sigint(pending: list[int] | None, previous: Any) -> None:
    """Let SIGINT through again, raising the ``KeyboardInterrupt`` held meanwhile."""
    if pending is None:
        return
    signal.signal(signal.SIGINT, previous)
    if pending:
        raise KeyboardInterrupt


def stop_reason(exc_type: type[BaseException], exc: BaseException | None) -> tuple[bool, str]:
    """``(a Ctrl-C?, "by Name: message")``: why a run stopped, for its ``interrupted`` event."""
    return issubclass(exc_type, KeyboardInterrupt), f"by {exc_type.__name__}" + (f": {exc}" if str(exc) else "")


def fleet_version() -> str:
    """The installed project's version (``0+unknown`` from an uninstalled tree)."""
    try:
        return version("fleet-planner")  # the distribution's name (the import package is fleet)
    except PackageNotFoundError:
        return "0+unknown"


def cell_xy(cell: Cell) -> tuple[float, float]:
    """The centre of a cell in the ``warehouse`` frame.

    >>> cell_xy((0, 0)), cell_xy((3, 9))
    ((0.5, -0.5), (9.5, -3.5))
    """
    return (cell[1] + 0.5, -cell[0] - 0.5)


def _line_head(rgb: tuple[float, float, float]) -> bytes:
    """A route's ``LinePrimitive`` without its points, encoded."""
    line = LinePrimitive(type=LinePrimitive.Type.LINE_STRIP, thickness=0.12)
    line.pose.orientation.w = 1.0
    line.color.r, line.color.g, line.color.b = rgb
    line.color.a = _ROUTE_ALPHA
    return line.SerializeToString()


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


class _Scene:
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

    def departures(self, state: dict[str, _State]) -> list[str]:
        """The robots on the scene that are not in ``state``."""
        slots = self.slots
        if len(state) == len(slots) and all(rid in slots for rid in state):
            return []
        return [rid for rid in slots if rid not in state]

    def update(self, sec: int, nanos: int, state: dict[str, _State], departed: list[str]) -> bytes:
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


class Recorder:
    """Writes one run to an MCAP file for Foxglove; a context manager.

    Args:
        path: the ``.mcap`` file to write (replaced if it exists).
        warehouse: the map of the run.
        step_seconds: simulated seconds per step (the time axis in Foxglove).
        metadata: run settings for the file's ``fleet`` metadata record, such as
            ``robots``, ``seed`` and the scheduler's settings; values that are
            not strings are stored as JSON.
        chunk_size: uncompressed bytes per chunk (what a killed process can lose).

    Raises:
        RecordingError: for a file that cannot be written or a bad argument.

    Use ``step`` once per simulation step, then ``close`` (or leave the
    ``with`` block). See the module docstring for the topics.
    """

    def __init__(
        self,
        path: str | Path,
        warehouse: Warehouse,
        step_seconds: float = 1.0,
        *,
        metadata: Mapping[str, Any] | None = None,
        chunk_size: int = 128 * 1024,
    ) -> None:
        self.path = Path(path)
        if not isinstance(warehouse, Warehouse):
            raise RecordingError(f"{path}: warehouse must be a Warehouse, got {type(warehouse).__name__}")
        try:
            seconds = float(step_seconds)
        except (TypeError, ValueError):
            raise RecordingError(f"{path}: step_seconds must be a number, got {step_seconds!r}") from None
        step_ns = round(seconds * _NS) if math.isfinite(seconds) else 0
        if step_ns < 1:
            raise RecordingError(f"{path}: step_seconds must be positive (at least 1 ns), got {step_seconds!r}")
        if not isinstance(chunk_size, int) or chunk_size < 1024:
            raise RecordingError(f"{path}: chunk_size must be at least 1024 bytes, got {chunk_size!r}")
        self.warehouse = warehouse
        self.step_seconds = seconds
        self.step_ns = step_ns
        self.metadata = self._metadata(metadata or {})
        self._shape = warehouse.shape
        try:
            self._fp = open(self.path, "wb")  # closed by close()
        except OSError as exc:
            raise RecordingError(f"{path}: cannot write the recording ({exc.strerror or exc})") from None
        # The writer never closes a chunk by itself: ``step`` does, between two
        # steps, so that every chunk holds whole steps (and so does a recovery).
        self.chunk_size = int(chunk_size)
        try:
            self._start()
        except OSError as exc:  # a full disk, say: the file is closed and removed (nothing was recorded)
            self._abandon()
            if self.path.is_file():
                self.path.unlink(missing_ok=True)
            raise RecordingError(f"{path}: cannot write the recording ({exc.strerror or exc})") from None
        self._pending = 0  # bytes in the chunk in progress
        self._closed = False
        self._last_step: int | None = None
        self._scene = _Scene()
        self._routes: set[str] = set()  # robots with a route entity on /routes
        self._points: dict[Cell, bytes] = {}
        self._route_heads: dict[str, bytes] = {}
        self._line_heads = {drawn: _line_head(rgb) for drawn, rgb in PHASE_COLOURS.items()}
        self._goals: dict[Cell, str] = {}
        self._ids: dict[str, str] = {}
        self._phases = {p: f',"phase":"{p}","goal":' for p in PHASES}
        self._log = Log()
        self._sequence = dict.fromkeys(self._channels.values(), 0)
        self.steps = 0

    def _start(self) -> None:
        """The file's header, metadata, schemas and channels, handed to the OS."""
        self._writer = Writer(self._fp, chunk_size=1 << 40, compression=CompressionType.ZSTD, index_types=IndexType.ALL)
        self._writer.start(profile="", library=f"fleet/{self.metadata['fleet_version']} {LIBRARY_IDENTIFIER}")
        self._writer.add_metadata(METADATA_NAME, self.metadata)
        self._channels: dict[str, int] = {}
        schema_ids: dict[str, int] = {}
        for topic, (name, schema_encoding, message_encoding) in TOPICS.items():
            if schema_encoding == "protobuf":
                data = build_file_descriptor_set(_PROTO[topic]).SerializeToString()
            else:
                data = schema_bytes(_JSON[topic])
            if name not in schema_ids:  # /scene and /routes share one schema record
                schema_ids[name] = self._writer.register_schema(name, schema_encoding, data)
            self._channels[topic] = self._writer.register_channel(topic, message_encoding, schema_ids[name])
        self._fp.flush()

    # ------------------------------------------------------------ set-up
    def _metadata(self, extra: Mapping[str, Any]) -> dict[str, str]:
        w = self.warehouse
        meta = {
            "map": w.name,
            "map_hash": w.content_hash,
            "map_shape": f"{w.height}x{w.width}",
            "fleet_version": fleet_version(),
            "step_seconds": repr(self.step_seconds),
            "step_ns": str(self.step_ns),
        }
        for key, value in extra.items():
            if not isinstance(key, str):
                raise RecordingError(f"{self.path}: metadata keys must be strings, got {key!r}")
            if key in RESERVED_METADATA:
                raise RecordingError(f"{self.path}: metadata key {key!r} is written by the recorder")
            meta[key] = value if isinstance(value, str) else json.dumps(value, sort_keys=True, default=str)
        return meta

    # ------------------------------------------------------------ context
    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: Any) -> None:
        if exc_type is not None:
            self.stopped(*stop_reason(exc_type, exc))
        self.close()

    def stopped(self, interrupt: bool, why: str) -> None:
        """Log why the run ended (an ``interrupted`` event at the last recorded
        step): ``interrupt`` for Ctrl-C (a warning), else an error; ``why`` ends
        the event's text. Nothing before the first step or after ``close``."""
        if self._closed or self._last_step is None:
            return
        level = "warning" if interrupt else "error"
        t = self._last_step * self.step_ns
        try:
            data = self._event(Event(level, "", "interrupted", f"run stopped after step {self._last_step} {why}"),
                               *divmod(t, _NS), self._last_step)
            self._write(self._channels["/fleet/events"], t, data)
        except Exception:  # the original exception is the one the caller must see
            pass

    def close(self) -> None:
        """Write the indexes and the summary and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        pending, previous = hold_sigint()
        try:
            self._writer.finish()
            self._fp.close()
        except OSError as exc:
            raise RecordingError(f"{self.path}: cannot finish the recording ({exc.strerror or exc})") from None
        finally:
            release_sigint(pending, previous)

    def congestion(self, waits: Any) -> None:
        """Write the congestion map on ``/fleet/congestion`` (a ``foxglove.Grid``
        in frame ``warehouse``, at the last recorded step's time): each cell's
        count of robot-steps spent waiting there, in the field ``waits``, and
        colours from transparent (none) through yellow to red (the most)."""
        if self._closed:
            raise RecordingError(f"{self.path}: the recording is closed")
        if self._last_step is None:
            raise RecordingError(f"{self.path}: record a step before the congestion map")
        grid_in = np.asarray(waits)
        if grid_in.shape != self._shape:
            raise RecordingError(f"{self.path}: the congestion map is {grid_in.shape}, the map {self._shape}")
        counts = np.clip(grid_in, 0, None).astype(np.float32)
        top = float(counts.max()) or 1.0
        share = counts / top
        rgba = np.zeros(self._shape + (4,), dtype=np.uint8)
        rgba[..., 0] = 255
        rgba[..., 1] = (220 * (1.0 - share)).astype(np.uint8)
        rgba[..., 3] = np.where(counts > 0, 80 + 175 * share, 0).astype(np.uint8)
        cells = np.concatenate([rgba, counts[..., None].view(np.uint8).reshape(self._shape + (4,))], axis=2)
        t = self._last_step * self.step_ns
        sec, nanos = divmod(t, _NS)
        h, w = self._shape
        grid = Grid(frame_id=WAREHOUSE_FRAME, column_count=w, row_stride=8 * w, cell_stride=8,
                    data=np.ascontiguousarray(cells[::-1]).tobytes())
        grid.timestamp.seconds, grid.timestamp.nanos = sec, nanos
        grid.pose.position.y = -float(h)
        grid.pose.position.z = 0.01  # just above /map
        grid.pose.orientation.w = 1.0
        grid.cell_size.x = grid.cell_size.y = 1.0
        for offset, name in enumerate(("red", "green", "blue", "alpha")):
            grid.fields.add(name=name, offset=offset, type=PackedElementField.NumericType.UINT8)
        grid.fields.add(name="waits", offset=4, type=PackedElementField.NumericType.FLOAT32)
        pending, previous = hold_sigint()
        try:
            self._write(self._channels["/fleet/congestion"], t, grid.SerializeToString())
        except OSError as exc:
            self._abandon()
            raise RecordingError(f"{self.path}: cannot write the congestion map ({exc.strerror or exc})") from None
        finally:
            release_sigint(pending, previous)

    @property
    def closed(self) -> bool:
        return self._closed

    def _abandon(self) -> None:
        """Close the file without its summary, after a write failed (what the OS
        holds stays as it is: ``fleet.logs.reader.recover`` reads its whole chunks)."""
        self._closed = True
        try:
            self._fp.close()
        except OSError:
            pass

    # ------------------------------------------------------------ per step
    def step(
        self,
        step: int,
        robots: Sequence[RobotState],
        metrics: Mapping[str, float | int],
        events: Sequence[Event] = (),
        routes: Mapping[str, Sequence[Cell]] | None = None,
        closed: Sequence[Cell] | None = None,
    ) -> None:
        """Record one simulation step.

        Args:
            step: the step number; steps must increase from call to call.
            robots: every robot on the map now (a robot missing from a later
                step has left, and its entities are deleted).
            metrics: ``tasks_completed``, ``throughput``, ``waiting`` and
                ``collisions``, plus any other numbers to plot.
            events: what happened at this step.
            routes: robot name -> its newly planned path, for the robots that
                replanned at this step (an empty path removes the route).
            closed: the cells closed from this step on (``fleet.envs.faults``),
                given when they change: ``/map`` is written again with them
                in ``CLOSED_COLOUR`` (an empty list: every cell open again).

        Raises:
            RecordingError: naming the step and the bad value (a robot off the
                map, an unknown phase, a missing metric, ...). Nothing of a
                rejected step is written.
        """
        if self._closed:
            raise RecordingError(f"{self.path}: the recording is closed")
        try:
            step = index(step)
        except TypeError:
            raise RecordingError(f"{self.path}: step must be an integer, got {step!r}") from None
        if step < 0 or (self._last_step is not None and step <= self._last_step):
            after = f" after step {self._last_step}" if self._last_step is not None else ""
            raise RecordingError(f"{self.path}: step {step} cannot be recorded{after} (steps must increase from 0)")
        t = step * self.step_ns
        sec, nanos = divmod(t, _NS)

        # Everything is checked and encoded before anything is written.
        state, robots_json = self._robots(step, robots)
        metrics_json = self._metrics(step, metrics)
        logs = [self._event(e, sec, nanos, step) for e in events] if events else ()
        if routes is not None and not isinstance(routes, Mapping):
            raise RecordingError(f"{self.path}: step {step}: routes must map robot names to paths")
        first = self._last_step is None
        shut = None
        if closed is not None:
            shut = [self._cell(c, step, "a closed cell") for c in closed]
        departed = self._scene.departures(state)
        route_msg = self._route_update(step, sec, nanos, routes, state, departed) if routes or departed else None
        scene = self._scene.update(sec, nanos, state, departed)  # the last encoder: it cannot fail

        ch = self._channels
        pending, previous = hold_sigint()
        try:
            if first or shut is not None:
                self._write(ch["/map"], t, self._grid(sec, nanos, shut or ()))
            if first:
                self._write(ch["/tf"], t, self._tf(sec, nanos))
            self._write(ch["/scene"], t, scene)
            if route_msg is not None:
                self._write(ch["/routes"], t, route_msg)
            self._write(ch["/fleet/robots"], t, robots_json)
            self._write(ch["/fleet/metrics"], t, metrics_json)
            for data in logs:
                self._write(ch["/fleet/events"], t, data)
            self._last_step = step
            self.steps += 1
            if self._pending >= self.chunk_size:  # close the chunk and hand it to the OS
                self._writer.flush()
                self._pending = 0
        except OSError as exc:  # a full disk: every chunk handed over before stays readable
            self._abandon()
            why = exc.strerror or exc
            fix = f"fleet inspect {self.path} --recover FIXED.mcap"
            raise RecordingError(f"{self.path}: step {step}: cannot write the recording ({why}); "
                                 f"to read back what was written: {fix}") from None
        finally:
            release_sigint(pending, previous)

    def _write(self, channel: int, t: int, data: bytes) -> None:
        seq = self._sequence[channel] = self._sequence[channel] + 1
        self._writer.add_message(channel, t, data, t, seq)
        self._pending += len(data) + 31  # the message record's header

    # ------------------------------------------------------------ encoders
    def _robots(self, step: int, robots: Sequence[RobotState]) -> tuple[dict[str, _State], bytes]:
        """Check the robots; their states by name, and the ``/fleet/robots`` message."""
        height, width = self._shape
        ids, phases, goals = self._ids, self._phases, self._goals
        state: dict[str, _State] = {}
        parts = []
        for robot in robots:
            try:
                rid, r, c, phase, goal = robot.id, robot.row, robot.col, robot.phase, robot.goal
            except AttributeError:
                raise RecordingError(f"{self.path}: step {step}: expected RobotState, got {robot!r}") from None
            head = ids.get(rid)
            if head is None:
                if not isinstance(rid, str) or not rid:
                    raise RecordingError(f"{self.path}: step {step}: robot id must be a non-empty string, got {rid!r}")
                head = ids[rid] = '{"id":' + json.dumps(rid) + ',"row":'
            if r.__class__ is not int or c.__class__ is not int:
                r, c = self._cell((r, c), step, f"{rid}'s cell")
            if not (0 <= r < height and 0 <= c < width):
                raise RecordingError(
                    f"{self.path}: step {step}: {rid} at ({r}, {c}) is off the map "
                    f"(rows 0..{height - 1}, columns 0..{width - 1})"
                )
            tail = phases.get(phase)
            if tail is None:
                raise RecordingError(
                    f"{self.path}: step {step}: {rid} has unknown phase {phase!r} (expected one of {', '.join(PHASES)})"
                )
            if goal is None:
                g = "null"
            else:
                try:
                    g = goals.get(goal)
                except TypeError:  # a list
                    g = None
                if g is None:
                    gr, gc = self._cell(goal, step, f"{rid}'s goal")
                    g = f"[{gr},{gc}]"
                    if isinstance(goal, tuple):
                        goals[goal] = g
            if rid in state:
                raise RecordingError(f"{self.path}: step {step}: robot {rid} appears twice")
            heading = getattr(robot, "heading", None)
            if heading is not None and heading not in _YAW:
                raise RecordingError(f"{self.path}: step {step}: {rid} has heading {heading!r} (expected N, E, S or W)")
            state[rid] = (r, c, phase, PHASES[phase], heading)
            extra = "" if heading is None else f',"heading":"{heading}"'
            errand = getattr(robot, "errand", None)
            if errand is not None:
                try:
                    task, k, m = (index(v) for v in errand)
                except (TypeError, ValueError):
                    task = k = m = -1
                if task < 0 or not 1 <= k <= m:
                    raise RecordingError(f"{self.path}: step {step}: {rid} has errand {errand!r} (expected "
                                         "(task id, errand from 1, errands in the task))")
                extra += f',"errand":[{task},{k},{m}]'
            parts.append(f"{head}{r},\"col\":{c}{tail}{g}{extra}}}")
        return state, f'{{"step":{step},"robots":[{",".join(parts)}]}}'.encode()

    def _cell(self, cell: Any, step: int, what: str) -> Cell:
        try:
            r, c = cell
            r, c = index(r), index(c)
        except (TypeError, ValueError):
            raise RecordingError(
                f"{self.path}: step {step}: {what} must be two integers (row, col), got {cell!r}"
            ) from None
        height, width = self._shape
        if not (0 <= r < height and 0 <= c < width):
            raise RecordingError(
                f"{self.path}: step {step}: {what} ({r}, {c}) is off the map "
                f"(rows 0..{height - 1}, columns 0..{width - 1})"
            )
        return r, c

    def _metrics(self, step: int, metrics: Mapping[str, float | int]) -> bytes:
        out: dict[str, float | int] = {"step": step}
        try:
            for key in METRIC_KEYS:
                out[key] = metrics[key]
        except KeyError as exc:
            raise RecordingError(
                f"{self.path}: step {step}: metrics lack {exc.args[0]!r} (expected {', '.join(METRIC_KEYS)})"
            ) from None
        except TypeError:
            raise RecordingError(f"{self.path}: step {step}: metrics must be a mapping, got {metrics!r}") from None
        for key, value in metrics.items():
            if key not in out:
                out[key] = value
        for key, value in out.items():
            if value.__class__ is not int and value.__class__ is not float:
                if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                    raise RecordingError(f"{self.path}: step {step}: metric {key!r} must be a number, got {value!r}")
                out[key] = value.item() if hasattr(value, "item") else value
            if value != value or value in (math.inf, -math.inf):
                raise RecordingError(f"{self.path}: step {step}: metric {key!r} is not finite ({value!r})")
        return json.dumps(out, separators=(",", ":")).encode()

    def _event(self, event: Event, sec: int, nanos: int, step: int) -> bytes:
        try:
            level, robot, kind, text = event.level, event.robot, event.kind, event.message
        except AttributeError:
            raise RecordingError(f"{self.path}: step {step}: expected Event, got {event!r}") from None
        code = _LEVELS.get(level)
        if code is None:
            raise RecordingError(
                f"{self.path}: step {step}: event level {level!r} is not one of {', '.join(EVENT_LEVELS)}"
            )
        if not isinstance(kind, str) or not _KIND.match(kind):
            raise RecordingError(f"{self.path}: step {step}: event kind must be a snake_case word, got {kind!r}")
        if not isinstance(robot, str) or not isinstance(text, str):
            raise RecordingError(f"{self.path}: step {step}: event robot and message must be strings, got {event!r}")
        log = self._log
        log.timestamp.seconds, log.timestamp.nanos = sec, nanos
        log.level = code
        log.name = robot or FLEET_WIDE
        log.message = f"{kind}: {text}"
        return log.SerializeToString()

    def _point(self, cell: Any, step: int, rid: str) -> bytes:
        """A route cell's point, encoded as a one-point ``LinePrimitive``."""
        try:
            data = self._points.get(cell)
        except TypeError:  # a list
            cell = tuple(cell)
            data = self._points.get(cell)
        if data is None:
            r, c = self._cell(cell, step, f"{rid}'s route cell")
            data = LinePrimitive(points=[Point3(x=c + 0.5, y=-r - 0.5, z=_ROUTE_Z)]).SerializeToString()
            self._points[(r, c)] = data
        return data

    def _route_update(
        self,
        step: int,
        sec: int,
        nanos: int,
        routes: Mapping[str, Sequence[Cell]] | None,
        state: dict[str, _State],
        departed: list[str],
    ) -> bytes | None:
        msg = SceneUpdate()
        stamp = SceneEntity(timestamp=Timestamp(seconds=sec, nanos=nanos)).SerializeToString()
        gone = [rid for rid in departed if rid in self._routes]
        drawn: list[str] = []
        for rid, path in (routes or {}).items():
            if not isinstance(rid, str):
                raise RecordingError(f"{self.path}: step {step}: route keys must be robot names, got {rid!r}")
            try:
                empty = len(path) == 0
            except TypeError:
                raise RecordingError(
                    f"{self.path}: step {step}: {rid}'s route must be a list of cells, got {path!r}"
                ) from None
            if empty:
                if rid in self._routes:
                    gone.append(rid)
                continue
            # The entity and its line strip are merged in from cached wire
            # encodings made by the generated classes (the entity's head, the
            # line's head in the robot's colour, one per point): several times
            # faster than setting the fields and copying Point3 messages.
            head = self._route_heads.get(rid)
            if head is None:
                head = SceneEntity(frame_id=WAREHOUSE_FRAME, id=rid, frame_locked=True).SerializeToString()
                self._route_heads[rid] = head
            try:
                points = b"".join([self._points[cell] for cell in path])
            except (KeyError, TypeError):
                points = b"".join([self._point(cell, step, rid) for cell in path])
            robot = state.get(rid)
            e = msg.entities.add()
            e.MergeFromString(head + stamp)
            e.lines.add().MergeFromString(self._line_heads[robot[3] if robot is not None else "parked"] + points)
            drawn.append(rid)
        for rid in gone:
            d = msg.deletions.add(type=SceneEntityDeletion.Type.MATCHING_ID, id=rid)
            d.timestamp.seconds, d.timestamp.nanos = sec, nanos
        if not drawn and not gone:
            return None
        self._routes.difference_update(gone)
        self._routes.update(drawn)
        return msg.SerializeToString()

    def _grid(self, sec: int, nanos: int, closed: Sequence[Cell] = ()) -> bytes:
        w = self.warehouse
        kinds = np.asarray(w.kinds)
        shown = kinds.copy()
        if w.endpoints_inferred:
            cells = w.cells[w.endpoint_ids]
            shown[cells[:, 0], cells[:, 1]] = Kind.ENDPOINT
        palette = np.array([KIND_COLOURS[Kind(k)] for k in range(len(Kind))], dtype=np.uint8)
        cells = np.concatenate([palette[shown], kinds[..., None]], axis=2)  # (H, W, 5)
        for r, c in closed:  # closed now: drawn in their own colour (the kind field keeps the map)
            cells[r, c, :4] = CLOSED_COLOUR
        # Grid rows run along +y from the pose; the map's row 0 is its top (largest y).
        data = np.ascontiguousarray(cells[::-1]).tobytes()
        grid = Grid(frame_id=WAREHOUSE_FRAME, column_count=w.width, row_stride=5 * w.width, cell_stride=5, data=data)
        grid.timestamp.seconds, grid.timestamp.nanos = sec, nanos
        grid.pose.position.y = -float(w.height)
        grid.pose.orientation.w = 1.0
        grid.cell_size.x = grid.cell_size.y = 1.0
        for offset, name in enumerate(("red", "green", "blue", "alpha", "kind")):
            grid.fields.add(name=name, offset=offset, type=PackedElementField.NumericType.UINT8)
        return grid.SerializeToString()

    def _tf(self, sec: int, nanos: int) -> bytes:
        msg = FrameTransforms()
        tf = msg.transforms.add(parent_frame_id=WORLD_FRAME, child_frame_id=WAREHOUSE_FRAME)
        tf.timestamp.seconds, tf.timestamp.nanos = sec, nanos
        tf.translation.x = -self.warehouse.width / 2
        tf.translation.y = self.warehouse.height / 2
        tf.rotation.w = 1.0
        return msg.SerializeToString()
