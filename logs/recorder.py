"""The run recorder: one MCAP file per run, for Foxglove and for scripts.

The simulation loop calls ``Recorder.step`` once per step as an observer; the
environment never writes files. The file is written with the ``mcap``
package's writer: zstd-compressed chunks of whole steps, closed once they hold
128 KiB (uncompressed: a few steps of a hundred robots), message indexes,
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
``/fleet/congestion``    ``foxglove.Grid`` (protobuf) once, at the end (``congestion``):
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
protobuf (``foxglove-schemas-protobuf``): it encodes faster and is smaller on
disk than JSON (``bench/encoding.py`` writes the same scenes both ways and
prints both), and it lets the recorder keep one ``SceneUpdate`` and update it
in place and merge routes in from cached encodings (``fleet.logs._scene``).
The two project topics stay JSON Schema, as their contract says.

Cost. ``bench/recorder_step.py`` measures ``Recorder.step`` per step and the
bytes on disk per robot-step; ``bench/record.py`` the whole simulation loop
with and without a recording. Recording in the loop's own thread
(``--inline``) adds a large share to a lifelong step, so
``fleet.sim.simulate`` runs the recorder in a second process
(``fleet.logs.background``).

The rooms: this module holds the file (its chunks, the order of the steps,
what a fault leaves behind); ``fleet.logs._channels`` opens it (metadata,
schemas, channels), ``fleet.logs._encode`` checks and encodes the loop's
values, ``fleet.logs._scene`` draws them.

Faults. On an exception or Ctrl-C inside ``with Recorder(...)`` the recorder
logs an ``interrupted`` event and closes a valid file; a Ctrl-C that lands
while a step is being written waits until that step is whole. Each completed
chunk is flushed to the OS at once, so a killed process loses at most the
chunk in progress (a few steps); ``fleet.logs.recovery.recover`` gives back every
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

import math
import signal
import threading
from collections.abc import Mapping, Sequence
from operator import index
from pathlib import Path
from typing import Any

import numpy as np

from fleet.envs.maps import Cell, Warehouse
from fleet.logs._channels import fleet_version, run_metadata, start_file
from fleet.logs._encode import StepEncoder
from fleet.logs._scene import RouteLines, Scene, congestion_grid, map_grid, world_tf
from fleet.logs._types import CHUNK_SIZE, NS, Event, Metrics, RecordingError, RobotState, Routes

__all__ = ["Event", "Recorder", "RecordingError", "RobotState", "fleet_version"]

_RECORD_HEAD = 31  # bytes of a message record's header in the chunk, beside its data


# A Ctrl-C between two records of a chunk would leave the chunk inconsistent,
# and one while a file is being finished would cut it short: SIGINT waits
# (where Python's own handler would raise it, on the main thread) until the
# writes are done, then surfaces.
class HeldSignals:
    """Ctrl-C and SIGTERM held while a file is written whole (in the main thread,
    where Python handles them with a handler of its own: the default
    ``KeyboardInterrupt`` or the command line's); ``release`` lets them
    through again and hands the first one held to its handler."""

    def __init__(self) -> None:
        self.pending: list[int] = []
        self._saved: dict[int, Any] = {}
        self._restored = False
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                handler = signal.getsignal(signum)
                if callable(handler):
                    self._saved[signum] = signal.signal(signum, self._hold)

    def _hold(self, signum: int, frame: Any) -> None:
        self.pending.append(signum)

    def restore(self) -> None:
        """The handlers back in place (idempotent); what was held stays in ``pending``."""
        if not self._restored:
            self._restored = True
            for signum, handler in self._saved.items():
                signal.signal(signum, handler)

    def deliver(self) -> None:
        """The first signal held, to its handler (which raises ``KeyboardInterrupt`` for a Ctrl-C)."""
        if self.pending:
            signum = self.pending[0]
            self._saved[signum](signum, None)

    def release(self) -> None:
        self.restore()
        self.deliver()


def stop_reason(exc_type: type[BaseException], exc: BaseException | None) -> tuple[bool, str]:
    """``(a Ctrl-C?, "by Name: message")``: why a run stopped, for its ``interrupted`` event."""
    return issubclass(exc_type, KeyboardInterrupt), f"by {exc_type.__name__}" + (f": {exc}" if str(exc) else "")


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

    def __init__(self, path: str | Path, warehouse: Warehouse, step_seconds: float = 1.0, *,
                 metadata: Mapping[str, Any] | None = None, chunk_size: int = CHUNK_SIZE) -> None:
        self.path = Path(path)
        if not isinstance(warehouse, Warehouse):
            raise RecordingError(f"{path}: warehouse must be a Warehouse, got {type(warehouse).__name__}")
        try:
            seconds = float(step_seconds)
        except (TypeError, ValueError):
            raise RecordingError(f"{path}: step_seconds must be a number, got {step_seconds!r}") from None
        step_ns = round(seconds * NS) if math.isfinite(seconds) else 0
        if step_ns < 1:
            raise RecordingError(f"{path}: step_seconds must be positive (at least 1 ns), got {step_seconds!r}")
        if not isinstance(chunk_size, int) or chunk_size < 1024:
            raise RecordingError(f"{path}: chunk_size must be at least 1024 bytes, got {chunk_size!r}")
        self.warehouse = warehouse
        self.step_seconds = seconds
        self.step_ns = step_ns
        self.metadata = run_metadata(self.path, warehouse, seconds, step_ns, metadata or {})
        self._shape = warehouse.shape
        try:
            self._fp = open(self.path, "wb")  # closed by close()
        except OSError as exc:
            raise RecordingError(f"{path}: cannot write the recording ({exc.strerror or exc})") from None
        # ``step`` closes each chunk, between two steps, so that every chunk
        # holds whole steps (and so does a recovery).
        self.chunk_size = int(chunk_size)
        try:
            self._writer, self._channels = start_file(self._fp, self.metadata)
        except OSError as exc:  # a full disk, say: the file is closed and removed (nothing was recorded)
            self._abandon()
            if self.path.is_file():
                self.path.unlink(missing_ok=True)
            raise RecordingError(f"{path}: cannot write the recording ({exc.strerror or exc})") from None
        self._pending = 0  # bytes in the chunk in progress
        self._closed = False
        self._last_step: int | None = None
        self._encode = StepEncoder(self.path, self._shape)
        self._scene = Scene()
        self._routes = RouteLines(self.path, self._encode.cell)
        self._sequence = dict.fromkeys(self._channels.values(), 0)
        self.steps = 0

    # ------------------------------------------------------------ context
    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: Any) -> None:
        if exc_type is not None:
            self.stopped(*stop_reason(exc_type, exc))
        self.close()

    @property
    def closed(self) -> bool:
        """True once the file is closed (by ``close``, or after a write failed)."""
        return self._closed

    def stopped(self, interrupt: bool, why: str) -> None:
        """Log why the run ended (an ``interrupted`` event at the last recorded
        step): ``interrupt`` for Ctrl-C (a warning), else an error; ``why`` ends
        the event's text. Nothing before the first step or after ``close``."""
        if self._closed or self._last_step is None:
            return
        level = "warning" if interrupt else "error"
        t = self._last_step * self.step_ns
        try:
            event = Event(level, "", "interrupted", f"run stopped after step {self._last_step} {why}")
            data = self._encode.event(event, *divmod(t, NS), self._last_step)
            self._write(self._channels["/fleet/events"], t, data)
        except Exception:  # the original exception is the one the caller must see
            pass

    def close(self) -> None:
        """Write the indexes and the summary and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        held = HeldSignals()
        try:
            self._writer.finish()
            self._fp.close()
        except OSError as exc:
            raise RecordingError(f"{self.path}: cannot finish the recording ({exc.strerror or exc})") from None
        finally:
            held.release()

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
        t = self._last_step * self.step_ns
        data = congestion_grid(grid_in, *divmod(t, NS))
        held = HeldSignals()
        try:
            self._write(self._channels["/fleet/congestion"], t, data)
        except OSError as exc:
            self._abandon()
            raise RecordingError(f"{self.path}: cannot write the congestion map ({exc.strerror or exc})") from None
        finally:
            held.release()

    def _abandon(self) -> None:
        """Close the file without its summary, after a write failed (what the OS
        holds stays as it is: ``fleet.logs.recovery.recover`` reads its whole chunks)."""
        self._closed = True
        try:
            self._fp.close()
        except OSError:
            pass

    # ------------------------------------------------------------ per step
    def step(self, step: int, robots: Sequence[RobotState], metrics: Metrics, events: Sequence[Event] = (),
             routes: Routes | None = None, closed: Sequence[Cell] | None = None) -> None:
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
        step = self._next(step)
        t = step * self.step_ns
        sec, nanos = divmod(t, NS)
        # Everything is checked and encoded before anything is written.
        enc = self._encode
        state, robots_json = enc.robots(step, robots)
        metrics_json = enc.metrics(step, metrics)
        logs = [enc.event(e, sec, nanos, step) for e in events] if events else ()
        if routes is not None and not isinstance(routes, Mapping):
            raise RecordingError(f"{self.path}: step {step}: routes must map robot names to paths")
        first = self._last_step is None
        shut = None if closed is None else [enc.cell(c, step, "a closed cell") for c in closed]
        departed = self._scene.departures(state)
        route_msg = self._routes.update(step, sec, nanos, routes, state, departed) if routes or departed else None
        scene = self._scene.update(sec, nanos, state, departed)  # the last encoder: it cannot fail
        ch = self._channels
        messages = []
        if first or shut is not None:
            messages.append((ch["/map"], map_grid(self.warehouse, sec, nanos, shut or ())))
        if first:
            messages.append((ch["/tf"], world_tf(self.warehouse, sec, nanos)))
        messages.append((ch["/scene"], scene))
        if route_msg is not None:
            messages.append((ch["/routes"], route_msg))
        messages += [(ch["/fleet/robots"], robots_json), (ch["/fleet/metrics"], metrics_json)]
        events_ch = ch["/fleet/events"]
        messages += [(events_ch, data) for data in logs]
        self._write_step(step, t, messages)

    def _next(self, step: Any) -> int:
        """``step`` as an integer, after the last one recorded."""
        if self._closed:
            raise RecordingError(f"{self.path}: the recording is closed")
        try:
            step = index(step)
        except TypeError:
            raise RecordingError(f"{self.path}: step must be an integer, got {step!r}") from None
        if step < 0 or (self._last_step is not None and step <= self._last_step):
            after = f" after step {self._last_step}" if self._last_step is not None else ""
            raise RecordingError(f"{self.path}: step {step} cannot be recorded{after} (steps must increase from 0)")
        return step

    def _write_step(self, step: int, t: int, messages: list[tuple[int, bytes]]) -> None:
        """Write one step's messages whole (a Ctrl-C waits), and close the chunk once it is full."""
        held = HeldSignals()
        try:
            for channel, data in messages:
                self._write(channel, t, data)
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
            held.release()

    def _write(self, channel: int, t: int, data: bytes) -> None:
        seq = self._sequence[channel] = self._sequence[channel] + 1
        self._writer.add_message(channel, t, data, t, seq)
        self._pending += len(data) + _RECORD_HEAD
