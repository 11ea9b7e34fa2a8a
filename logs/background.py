"""A ``Recorder`` in a second process, so that recording costs the loop little.

``Recorder.step`` checks and encodes every robot, route and event in the
caller's thread, at a cost that is a large share of a lifelong step's own
(``bench/record.py`` measures both ways). ``BackgroundRecorder`` has the
same methods, but its ``step`` only hands the step's values over a pipe to a
process that runs a ``Recorder``; the encoding then runs on another core while
the loop plans the next step. ``step_raw`` goes further: the caller hands over
its own raw values (``fleet.sim`` gives the env's arrays), and a ``builder``
turns them into the step in the writing process, so the loop builds nothing
per robot. The file is byte for byte the one a ``Recorder`` in the loop's own
thread writes (``tests/test_background.py`` compares them).

What changes for the caller:

- A bad value, or a file that cannot be written (a full disk), is found by
  the writing process: the ``RecordingError`` surfaces at the next call
  (``step``, ``congestion`` or ``close``), naming the step as ``Recorder``
  does. After it the process writes nothing more and closes the file, so every
  step before the bad one stays readable.
- ``close`` waits until the file is whole. If the loop's process dies
  without closing (SIGKILL, a crash), the writing process sees the pipe close,
  logs an ``interrupted`` event and finishes the file itself: the recording
  stays complete up to the last step handed over.
- The writing process ignores Ctrl-C (the terminal sends it to both); the
  loop's ``close`` then ends the recording, with the ``interrupted`` event when
  it leaves a ``with`` block on an exception, as ``Recorder`` does.

Where no second process can be started (a daemonic worker, or a platform that
refuses), ``BackgroundRecorder`` records in the caller's thread instead;
``in_process`` then says so.

Example::

    from fleet.logs.background import BackgroundRecorder
    with BackgroundRecorder("run.mcap", warehouse) as rec:
        rec.step(0, [RobotState("robot_0", 3, 9, "to_pick", (1, 4))], metrics)
"""

from __future__ import annotations

import atexit
import gc
import multiprocessing
import pickle
import signal
import sys
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from fleet.envs.maps import Cell, Warehouse
from fleet.logs._types import CHUNK_SIZE, Event, Metrics, RecordingError, RobotState, Routes
from fleet.logs.recorder import HeldSignals, Recorder, stop_reason

__all__ = ["BackgroundRecorder"]

_JOIN_SECONDS = 60.0  # how long close waits for the writing process to finish the file
_PROTOCOL = pickle.HIGHEST_PROTOCOL
_BATCH = 8  # steps handed over at once: one pickle, one write and one wake-up of the process for eight steps


def _record(rec: Recorder, step: int, robots: Sequence[tuple], metrics: Metrics, events: Sequence[tuple],
            routes: Routes | None, closed: Sequence[Cell] | None) -> None:
    """``rec.step`` of a step handed over as plain tuples (robots and events)."""
    rec.step(step, [RobotState._make(r) for r in robots], metrics, [Event._make(e) for e in events], routes, closed)


def _serve(steps_in: Any, conn: Any, others: Any, failed_flag: Any, args: tuple, kwargs: dict,
           builder: Any = None) -> None:
    """The writing process: a ``Recorder`` fed from the pipe ``steps_in`` until "close" or the
    pipe's end, answering on ``conn``; ``failed_flag`` (shared memory) is set before an
    error is sent, for the loop to see at no cost; ``builder`` turns what ``step_raw``
    hands over into ``Recorder.step``'s arguments."""
    for other in others:
        other.close()  # the loop's ends, inherited by a fork: the pipe must close when the loop dies
    gc.freeze()  # what a fork inherited stays out of the collector's way
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a group's SIGTERM is the loop's: it closes this file
    try:
        rec = Recorder(*args, **kwargs)
    except RecordingError as exc:
        conn.send(("error", str(exc)))
        return
    except Exception as exc:  # reported to the loop, which raises it
        conn.send(("error", f"{args[0]}: cannot start the recording ({type(exc).__name__}: {exc})"))
        return
    conn.send(("ready", None))
    failed = False
    while True:
        try:
            kind, payload = pickle.loads(steps_in.recv_bytes())
        except (EOFError, OSError):  # the loop's process ended without closing: finish the file
            rec.stopped(False, "because the run's process ended without closing the recording")
            rec.close()
            return
        if kind == "close":
            error = None
            try:
                if payload is not None and not failed:
                    rec.stopped(*payload)
                rec.close()
            except RecordingError as exc:
                error = str(exc)
            conn.send(("closed", error))
            return
        if failed:
            continue
        try:
            if kind == "steps":
                for data in payload:
                    item = pickle.loads(data)
                    # the loop's raw values are turned into the step by its builder
                    _record(rec, *(builder(item[1]) if item[0] == "raw" else item))
            else:  # congestion
                rec.congestion(payload)
        except Exception as exc:  # any failure ends the recording; the loop raises it
            failed = True
            failed_flag.value = 1
            text = str(exc) if isinstance(exc, RecordingError) else f"{rec.path}: {type(exc).__name__}: {exc}"
            conn.send(("error", text))
            try:
                rec.close()  # every step before the failure stays readable
            except RecordingError:
                pass


def _widen(conn: Any) -> None:
    """Give a pipe a 1 MiB buffer (Linux; elsewhere, or where refused, it keeps its own)."""
    try:
        import fcntl

        fcntl.fcntl(conn.fileno(), getattr(fcntl, "F_SETPIPE_SZ", 1031), 1 << 20)
    except (ImportError, OSError, ValueError):
        pass


def _context() -> Any:
    """fork where the platform has it (instant, nothing to import again), else spawn."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods and sys.platform != "darwin" else "spawn")


class BackgroundRecorder:
    """``Recorder``'s methods, with the writing done in a second process.

    Args: as ``Recorder`` (``path``, ``warehouse``, ``step_seconds``,
    ``metadata``, ``chunk_size``); ``builder``: a callable (picklable where
    processes are spawned) from what ``step_raw`` is given to ``Recorder.step``'s
    arguments ``(step, robots, metrics, events, routes, closed)``, run in the
    writing process.

    Raises:
        RecordingError: at once for a file that cannot be created or a bad
            argument; for anything the writing process finds later, at the
            next call (see the module docstring).
    """

    def __init__(self, path: str | Path, warehouse: Warehouse, step_seconds: float = 1.0, *,
                 metadata: Mapping[str, Any] | None = None, chunk_size: int = CHUNK_SIZE, builder: Any = None) -> None:
        self.path = Path(path)
        self.steps = 0
        self._builder = builder
        self._batch: list[tuple] = []
        self._closed = False
        self._inline: Recorder | None = None
        args = (path, warehouse, step_seconds)
        kwargs = {"metadata": dict(metadata or {}), "chunk_size": chunk_size}
        if multiprocessing.current_process().daemon:  # a daemonic process may not start one
            self._inline = Recorder(*args, **kwargs)
            return
        ctx = _context()
        # Two one-way pipes: the steps go down one with a large buffer (a writer
        # that falls behind for a moment does not stop the loop), answers come up the other.
        data_in, data_out = ctx.Pipe(duplex=False)
        answers_in, answers_out = ctx.Pipe(duplex=False)
        _widen(data_out)
        fork = ctx.get_start_method() == "fork"
        self._failed = ctx.RawValue("b", 0)
        proc = ctx.Process(target=_serve, args=(data_in, answers_out, (data_out, answers_in) if fork else (),
                                                self._failed, args, kwargs, builder),
                           name="fleet-recorder", daemon=False)
        # The child must not see a Ctrl-C or SIGTERM meant for the loop (the terminal
        # or a supervisor signals the whole group): both are ignored while it starts,
        # and it inherits that.
        main = threading.current_thread() is threading.main_thread()
        previous = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
        try:
            proc.start()
        except OSError:  # no second process here: record in this thread
            self._inline = Recorder(*args, **kwargs)
            return
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
            data_in.close()
            answers_out.close()
        self._data, self._conn, self._proc = data_out, answers_in, proc
        # If the program ends without closing (a second Ctrl-C in the wrong place),
        # the pipe is closed before multiprocessing waits for the process at exit,
        # and the process finishes the file: atexit runs last-registered first.
        atexit.register(self._data.close)
        kind, text = self._receive()
        if kind != "ready":
            self._proc.join()
            self._closed = True
            raise RecordingError(text)

    @property
    def in_process(self) -> bool:
        """True when the recording is written in the caller's own thread."""
        return self._inline is not None

    @property
    def closed(self) -> bool:
        return self._inline.closed if self._inline is not None else self._closed

    def __enter__(self) -> BackgroundRecorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: Any) -> None:
        self._finish(stop_reason(exc_type, exc) if exc_type is not None else None)

    # ------------------------------------------------------------ the pipe
    def _receive(self) -> tuple[str, Any]:
        """The writing process's next message: ("ready" | "error" | "closed", text), or ("gone", text)."""
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            self._proc.join(_JOIN_SECONDS)
            return "gone", f"{self.path}: the recording process ended unexpectedly (exit status {self._proc.exitcode})"

    def _send(self, message: tuple) -> None:
        if self._closed:
            raise RecordingError(f"{self.path}: the recording is closed")
        if self._failed.value:  # the writing process failed on an earlier step (cheaper than a poll)
            self._fail(self._receive()[1])
        try:
            self._data.send_bytes(pickle.dumps(message, protocol=_PROTOCOL))
        except (BrokenPipeError, EOFError, OSError):
            self._fail(self._receive()[1])

    def _fail(self, text: str) -> None:
        self._closed = True
        self._data.close()
        self._conn.close()
        atexit.unregister(self._data.close)
        self._proc.join(_JOIN_SECONDS)
        raise RecordingError(text)

    # ------------------------------------------------------------ Recorder's methods
    def step(self, step: int, robots: Sequence[RobotState], metrics: Metrics, events: Sequence[Event] = (),
             routes: Routes | None = None, closed: Sequence[Cell] | None = None) -> None:
        """Hand one step to the writing process (``Recorder.step``'s arguments)."""
        if self._inline is not None:
            self._inline.step(step, robots, metrics, events, routes, closed)
            self.steps = self._inline.steps
            return
        # Plain tuples: a NamedTuple pickles much slower (through its class).
        self._queue((step, [r if r.__class__ is tuple else tuple(r) for r in robots], metrics,
                     [tuple(e) for e in events], routes, closed))

    def step_raw(self, payload: Any) -> None:
        """Hand a step over as the caller's own raw values (numpy arrays, ids),
        for the ``builder`` given at the start to turn into ``Recorder.step``'s
        arguments in the writing process: the loop then pickles a few arrays
        and builds nothing per robot. Needs a ``builder``."""
        if self._builder is None:
            raise RecordingError(f"{self.path}: step_raw needs the builder given to BackgroundRecorder")
        if self._inline is not None:
            _record(self._inline, *self._builder(payload))
            self.steps = self._inline.steps
            return
        self._queue(("raw", payload))

    def _queue(self, item: tuple) -> None:
        """One step into the batch, pickled now (so that the caller may change what
        it passed); a full batch goes to the writing process."""
        if self._closed:
            raise RecordingError(f"{self.path}: the recording is closed")
        self._batch.append(pickle.dumps(item, protocol=_PROTOCOL))
        self.steps += 1
        if len(self._batch) >= _BATCH:
            self._flush()

    def _flush(self) -> None:
        if self._batch:
            held = HeldSignals()  # a batch goes whole into the pipe, or not at all
            try:
                batch, self._batch = self._batch, []
                self._send(("steps", batch))
            finally:
                held.release()

    def congestion(self, waits: Any) -> None:
        """Hand the congestion map over (``Recorder.congestion``)."""
        if self._inline is not None:
            self._inline.congestion(waits)
            return
        self._flush()
        self._send(("congestion", waits))

    def close(self) -> None:
        """Finish the file and wait for it (idempotent); raises the writing process's error, if any."""
        self._finish(None)

    def _finish(self, why: tuple[bool, str] | None) -> None:
        """``close``, first logging ``why`` the run stopped (``Recorder.stopped``'s arguments), if given."""
        if self._inline is not None:
            if why is not None:
                self._inline.stopped(*why)
            self._inline.close()
            return
        if self._closed:
            return
        error = None
        try:
            self._flush()
        except RecordingError as exc:  # the process failed: _send has closed the pipe
            self._closed = True
            raise exc from None
        self._closed = True
        held = HeldSignals()  # a Ctrl-C or SIGTERM now waits until the file is whole (then surfaces)
        try:
            try:
                self._data.send_bytes(pickle.dumps(("close", why)))
            except (BrokenPipeError, OSError):
                pass
            while True:  # the reply to "close", after any error the process reported first
                kind, text = self._receive()
                if error is None:
                    error = text
                if kind != "error":
                    break
            self._data.close()
            self._conn.close()
            atexit.unregister(self._data.close)
            self._proc.join(_JOIN_SECONDS)
        finally:
            held.restore()
        if error is not None:
            raise RecordingError(error)
        held.deliver()
