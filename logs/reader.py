"""Reading recordings back: steps as plain objects, a health report, recovery.

``iter_steps(path)`` gives one ``Step`` per simulation step (the robots'
states, the metrics, the events and any routes planned at that step), as the
recorder was handed them. ``read_metadata`` and ``read_warehouse`` give the
run's settings and its map. ``inspect(path)`` reports what a file holds and
checks it (schemas, time order, timestamps, one message per step, the map, and
that no two robots ever collide); ``recover(path, out)`` copies every complete
message of a file cut off mid-write into a new, valid file.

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

import io
import json
import os
import re
import struct
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import zstandard
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Grid_pb2 import Grid
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

from fleet.envs.errors import FleetError
from fleet.envs.maps import Cell, Kind, Warehouse
from fleet.logs._types import FLEET_WIDE, METADATA_NAME, TOPICS, Event, RecordingError, RobotState

__all__ = [
    "Check",
    "Report",
    "Step",
    "TopicInfo",
    "inspect",
    "iter_steps",
    "read_metadata",
    "read_warehouse",
    "recover",
]

_MAGIC = b"\x89MCAP0\r\n"
_NS = 1_000_000_000
_LEVELS = {Log.Level.INFO: "info", Log.Level.WARNING: "warning", Log.Level.ERROR: "error"}
_STEP_TOPICS = ("/fleet/robots", "/fleet/metrics", "/fleet/events", "/routes")
_EVERY_STEP = ("/scene", "/fleet/robots", "/fleet/metrics")
# what mcap's reader raises on damaged bytes (CRC mismatches are ValueErrors)
_CORRUPT = (McapError, struct.error, ValueError, KeyError, EOFError, zstandard.ZstdError)

#: ``validate(warehouse, paths, names)``, as ``fleet.planners.validate.validate_paths``:
#: raises a ``FleetError`` naming the robots and ``t`` (from 0) of the first conflict.
Validator = Callable[[Warehouse, Sequence[Sequence[Cell]], Sequence[str]], Any]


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


@dataclass(frozen=True)
class TopicInfo:
    """One channel of a recording."""

    topic: str
    schema: str
    schema_encoding: str
    message_encoding: str
    messages: int


@dataclass(frozen=True)
class Check:
    """One named check of ``inspect``; ``reason`` says why it failed."""

    name: str
    ok: bool
    reason: str = ""


@dataclass(frozen=True)
class Report:
    """What ``inspect`` found in a recording, and its checks."""

    path: str
    metadata: dict[str, str]
    topics: tuple[TopicInfo, ...]
    messages: int
    start_ns: int | None
    end_ns: int | None
    steps: int
    first_step: int | None
    last_step: int | None
    robots: tuple[str, ...]
    last_metrics: dict[str, float | int]
    checks: tuple[Check, ...]

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def failed(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if not c.ok)

    def to_dict(self) -> dict:
        out = asdict(self)
        out["ok"] = self.ok
        return out

    def __str__(self) -> str:
        lines = [f"{self.path}: {self.messages} messages, {self.steps} steps"]
        if self.first_step is not None:
            lines[0] += f" ({self.first_step}..{self.last_step})"
        if self.start_ns is not None:
            lines[0] += f", {self.start_ns / _NS:g} s to {self.end_ns / _NS:g} s"
        meta = ", ".join(f"{k}={v}" for k, v in self.metadata.items())
        lines.append(f"metadata: {meta}")
        span = f" ({self.robots[0]} .. {self.robots[-1]})" if self.robots else ""
        lines.append(f"robots: {len(self.robots)}{span}")
        if self.last_metrics:
            lines.append("last metrics: " + ", ".join(f"{k}={v:g}" for k, v in self.last_metrics.items()))
        width = max([len(t.topic) for t in self.topics] + [5])
        for t in self.topics:
            lines.append(f"  {t.topic:<{width}}  {t.schema} ({t.message_encoding})  {t.messages} messages")
        for c in self.checks:
            lines.append(f"  [{'ok' if c.ok else 'FAILED'}] {c.name}" + (f": {c.reason}" if c.reason else ""))
        return "\n".join(lines)


# ---------------------------------------------------------------- opening
def _check_file(path: str | Path) -> int:
    """Size of an MCAP file that has its magic at both ends; a ``RecordingError`` otherwise."""
    try:
        size = os.path.getsize(path)
        with open(path, "rb") as fp:
            head = fp.read(len(_MAGIC))
            if size >= 2 * len(_MAGIC):
                fp.seek(-len(_MAGIC), io.SEEK_END)
            tail = fp.read(len(_MAGIC))
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RecordingError(f"{path}: is a directory, not an MCAP file") from None
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    if size == 0:
        raise RecordingError(f"{path}: not an MCAP file (it is empty)")
    if head != _MAGIC[: len(head)]:
        raise RecordingError(f"{path}: not an MCAP file")
    if len(head) < len(_MAGIC) or size < 2 * len(_MAGIC) or tail != _MAGIC:
        raise RecordingError(f"{path}: truncated at byte {size}; run fleet inspect --recover")
    return size


class _Open:
    """An open, complete recording: the mcap reader, its summary and metadata."""

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        _check_file(path)
        self.fp: IO[bytes] = open(path, "rb")  # closed by close()
        try:
            self.reader = make_reader(self.fp, validate_crcs=True)
            self.summary = self.reader.get_summary()
            if self.summary is None:
                raise RecordingError(f"{path}: the file has no summary; run fleet inspect --recover")
            self.metadata: dict[str, str] = {}
            for record in self.reader.iter_metadata():
                if record.name == METADATA_NAME:
                    self.metadata.update(record.metadata)
        except RecordingError:
            self.fp.close()
            raise
        except _CORRUPT as exc:
            self.fp.close()
            raise RecordingError(f"{path}: corrupt MCAP file ({exc}); run fleet inspect --recover") from None
        self.step_ns = _int_or_none(self.metadata.get("step_ns"))

    def close(self) -> None:
        self.fp.close()

    def __enter__(self) -> _Open:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def messages(self, topics: Sequence[str] | None = None, log_time_order: bool = True):
        try:
            yield from self.reader.iter_messages(topics=topics, log_time_order=log_time_order)
        except _CORRUPT as exc:
            raise RecordingError(f"{self.path}: corrupt MCAP file ({exc}); run fleet inspect --recover") from None


def _int_or_none(text: str | None) -> int | None:
    try:
        return int(text) if text is not None else None
    except ValueError:
        return None


def _stamp(ts: Any) -> int:
    return ts.seconds * _NS + ts.nanos


def _cell_of(x: float, y: float) -> Cell:
    """Inverse of the recorder's ``cell_xy``."""
    return (int(round(-y - 0.5)), int(round(x - 0.5)))


def read_metadata(path: str | Path) -> dict[str, str]:
    """The run's ``fleet`` metadata record: map name and hash, robots, seed, ...

    Raises:
        RecordingError: for a missing, truncated or non-MCAP file.
    """
    with _Open(path) as rec:
        return dict(rec.metadata)


def _grid_warehouse(grid: Grid, name: str) -> Warehouse:
    """The map held in a ``/map`` grid's ``kind`` field."""
    field_ = next((f for f in grid.fields if f.name == "kind"), None)
    if field_ is None or grid.cell_stride <= 0 or grid.column_count <= 0 or grid.row_stride <= 0:
        raise RecordingError(f"{name}: the /map grid has no kind field")
    width, rows = grid.column_count, len(grid.data) // grid.row_stride
    raw = np.frombuffer(grid.data, dtype=np.uint8)[: rows * grid.row_stride].reshape(rows, grid.row_stride)
    kinds = raw[:, field_.offset : field_.offset + width * grid.cell_stride : grid.cell_stride][::-1]
    return Warehouse(np.ascontiguousarray(kinds), name=name)


def read_warehouse(path: str | Path) -> Warehouse:
    """The run's map, rebuilt from ``/map`` (its ``content_hash`` equals the
    metadata's ``map_hash``).

    Raises:
        RecordingError: for a bad file, or one with no ``/map`` message.
    """
    with _Open(path) as rec:
        name = rec.metadata.get("map", "map")
        for _, _, message in rec.messages(["/map"]):
            return _grid_warehouse(Grid.FromString(message.data), name)
    raise RecordingError(f"{path}: no /map message")


# ---------------------------------------------------------------- steps
def _robot_states(data: bytes) -> tuple[int, tuple[RobotState, ...]]:
    msg = json.loads(data)
    robots = tuple(
        RobotState(r["id"], r["row"], r["col"], r["phase"], tuple(r["goal"]) if r["goal"] is not None else None,
                   r.get("heading"), tuple(r["errand"]) if "errand" in r else None)
        for r in msg["robots"]
    )
    return msg["step"], robots


def _event(data: bytes) -> Event:
    log = Log.FromString(data)
    kind, _, text = log.message.partition(": ")
    return Event(_LEVELS.get(log.level, "info"), "" if log.name == FLEET_WIDE else log.name, kind, text)


def _routes(data: bytes) -> dict[str, tuple[Cell, ...]]:
    msg = SceneUpdate.FromString(data)
    out: dict[str, tuple[Cell, ...]] = {d.id: () for d in msg.deletions}
    for e in msg.entities:
        out[e.id] = tuple(_cell_of(p.x, p.y) for line in e.lines for p in line.points)
    return out


def iter_steps(path: str | Path) -> Iterator[Step]:
    """The recording's steps in order, as plain Python objects.

    Raises:
        RecordingError: for a missing, truncated or non-MCAP file.

    Example::

        waiting = [s.metrics["waiting"] for s in iter_steps("run.mcap")]
    """
    with _Open(path) as rec:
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
                current["step"], current["robots"] = _robot_states(message.data)
            elif topic == "/fleet/metrics":
                metrics = json.loads(message.data)
                current["step"] = metrics.pop("step", current["step"])
                current["metrics"] = metrics
            elif topic == "/fleet/events":
                current["events"].append(_event(message.data))
            else:
                current["routes"].update(_routes(message.data))
        if current is not None:
            yield done(current)


# ---------------------------------------------------------------- inspect
def _timestamps(topic: str, data: bytes, step_ns: int | None) -> list[int]:
    """The message's own timestamps (one per stamped part), by topic."""
    if topic in ("/scene", "/routes"):
        msg = SceneUpdate.FromString(data)
        return [_stamp(e.timestamp) for e in msg.entities] + [_stamp(d.timestamp) for d in msg.deletions]
    if topic in ("/map", "/fleet/congestion"):
        return [_stamp(Grid.FromString(data).timestamp)]
    if topic == "/tf":
        return [_stamp(tf.timestamp) for tf in FrameTransforms.FromString(data).transforms]
    if topic == "/fleet/events":
        return [_stamp(Log.FromString(data).timestamp)]
    if topic in ("/fleet/robots", "/fleet/metrics") and step_ns is not None:
        return [json.loads(data)["step"] * step_ns]
    return []


def _natural(name: str) -> tuple:
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name))


def _builtin_conflicts(warehouse: Warehouse | None, frames: list[tuple[int, dict[str, Cell]]]) -> str:
    """The first conflict in the trajectory, or ``""``: robots on one cell, robots
    swapping cells, a move of more than one cell, a robot off the map or on a shelf."""
    prev_step: int | None = None
    prev: dict[str, Cell] = {}
    for step, cells in frames:
        seen: dict[Cell, str] = {}
        for rid, (r, c) in cells.items():
            if warehouse is not None:
                if not (0 <= r < warehouse.height and 0 <= c < warehouse.width):
                    return f"{rid} is off the map at step {step}: {(r, c)}"
                if warehouse.kinds[r, c] == Kind.SHELF:
                    return f"{rid} is on a shelf at step {step}: {(r, c)}"
            other = seen.get((r, c))
            if other is not None:
                return f"{other} and {rid} are both at {(r, c)} at step {step}"
            seen[(r, c)] = rid
        if prev_step is not None and step == prev_step + 1:
            was = {cell: rid for rid, cell in prev.items()}
            for rid, cell in cells.items():
                before = prev.get(rid)
                if before is None or before == cell:
                    continue
                if abs(before[0] - cell[0]) + abs(before[1] - cell[1]) > 1:
                    return f"{rid} jumps from {before} to {cell} between step {prev_step} and step {step}"
                other = was.get(cell)
                if other is not None and other != rid and cells.get(other) == before:
                    a, b = sorted((rid, other), key=_natural)
                    return f"{a} and {b} swap cells {before} and {cell} between step {prev_step} and step {step}"
        prev_step, prev = step, cells
    return ""


def _validator_conflicts(validate: Validator, warehouse: Warehouse, frames: list[tuple[int, dict[str, Cell]]]) -> str:
    """Run ``validate`` over the trajectory: once per run of consecutive steps
    with the same robots, and once per boundary between runs (for the robots
    on both sides), so that robots joining or leaving are never taken as parked."""
    pieces: list[tuple[int, list[dict[str, Cell]]]] = []
    for i, (step, cells) in enumerate(frames):
        if i and step == frames[i - 1][0] + 1 and cells.keys() == frames[i - 1][1].keys():
            pieces[-1][1].append(cells)
            continue
        if i and step == frames[i - 1][0] + 1:  # the robots changed: check the move across
            before = frames[i - 1][1]
            common = [rid for rid in cells if rid in before]
            pieces.append((step - 1, [{rid: before[rid] for rid in common}, {rid: cells[rid] for rid in common}]))
        pieces.append((step, [cells]))
    for start, run in pieces:
        names = list(run[0])
        if not names:
            continue
        paths = [[frame[rid] for frame in run] for rid in names]
        try:
            validate(warehouse, paths, names)
        except FleetError as exc:
            return re.sub(r"\bt=(\d+)", lambda m, s=start: f"step {s + int(m.group(1))}", str(exc))
    return ""


def inspect(path: str | Path, validate: Validator | None = None) -> Report:
    """Report on a recording and check it.

    Args:
        path: the ``.mcap`` file.
        validate: a plan validator, ``validate(warehouse, paths, names)``,
            raising a ``FleetError`` on a conflict (the CLI passes
            ``fleet.planners.validate.validate_paths``); without one a built-in check
            looks for robots on one cell, swaps, jumps and robots on shelves.

    Returns:
        A ``Report``: channels, message counts, time range, steps, robots, the
        last metrics and the checks ``schemas``, ``time order``,
        ``timestamps``, ``one message per step``, ``map`` and ``conflicts``.

    Raises:
        RecordingError: for a missing, truncated or non-MCAP file.
    """
    with _Open(path) as rec:
        summary = rec.summary
        step_ns = rec.step_ns
        counts: dict[int, int] = dict.fromkeys(summary.channels, 0)
        last_time: dict[str, int] = {}
        backwards: list[str] = []
        stamp_errors: list[str] = []
        per_step: dict[str, dict[int, int]] = {t: {} for t in _EVERY_STEP}
        frames: list[tuple[int, dict[str, Cell]]] = []
        robots: set[str] = set()
        last_metrics: dict[str, float | int] = {}
        grids: list[Grid] = []
        start = end = None
        total = 0
        for _, channel, message in rec.messages(log_time_order=False):
            topic, t = channel.topic, message.log_time
            counts[channel.id] += 1
            total += 1
            start = t if start is None else min(start, t)
            end = t if end is None else max(end, t)
            if topic in last_time and t < last_time[topic] and len(backwards) < 3:
                backwards.append(f"{topic} goes back from {last_time[topic]} ns to {t} ns")
            last_time[topic] = max(t, last_time.get(topic, t))
            try:
                stamps = _timestamps(topic, message.data, step_ns)
            except Exception as exc:  # a message that does not decode is a failed check, not a crash
                stamp_errors.append(f"{topic} message at {t} ns does not decode ({type(exc).__name__})")
                continue
            if message.publish_time != t and len(stamp_errors) < 3:
                stamp_errors.append(f"{topic} message at {t} ns has publish time {message.publish_time} ns")
            bad = next((s for s in stamps if s != t), None)
            if bad is not None and len(stamp_errors) < 3:
                stamp_errors.append(f"{topic} message at log time {t} ns is stamped {bad} ns")
            if topic in per_step:
                per_step[topic][t] = per_step[topic].get(t, 0) + 1
            if topic == "/fleet/robots":
                step, states = _robot_states(message.data)
                frames.append((step, {r.id: (r.row, r.col) for r in states}))
                robots.update(r.id for r in states)
            elif topic == "/fleet/metrics":
                last_metrics = {k: v for k, v in json.loads(message.data).items() if k != "step"}
            elif topic == "/map":
                grids.append(Grid.FromString(message.data))

        checks = [_check_schemas(summary)]
        checks.append(Check("time order", not backwards, "; ".join(backwards)))
        checks.append(Check("timestamps", not stamp_errors, "; ".join(stamp_errors)))
        checks.append(_check_per_step(per_step))
        warehouse, map_check = _check_map(grids, rec.metadata, rec.path)
        checks.append(map_check)
        frames.sort(key=lambda f: f[0])
        if validate is not None and warehouse is not None:
            reason = _validator_conflicts(validate, warehouse, frames)
        elif validate is not None:
            reason = "no readable /map to validate the robots' paths against"
        else:
            reason = _builtin_conflicts(warehouse, frames)
        checks.append(Check("conflicts", not reason, reason))

        topics = tuple(
            TopicInfo(
                ch.topic,
                summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else "",
                summary.schemas[ch.schema_id].encoding if ch.schema_id in summary.schemas else "",
                ch.message_encoding,
                counts[cid],
            )
            for cid, ch in sorted(summary.channels.items())
        )
        steps = sorted(f[0] for f in frames)
        return Report(
            path=rec.path,
            metadata=dict(rec.metadata),
            topics=topics,
            messages=total,
            start_ns=start,
            end_ns=end,
            steps=len(steps),
            first_step=steps[0] if steps else None,
            last_step=steps[-1] if steps else None,
            robots=tuple(sorted(robots, key=_natural)),
            last_metrics=last_metrics,
            checks=tuple(checks),
        )


def _check_schemas(summary: Any) -> Check:
    problems = []
    found = {}
    for ch in summary.channels.values():
        found[ch.topic] = ch
    for topic, (name, schema_encoding, message_encoding) in TOPICS.items():
        ch = found.get(topic)
        if ch is None:
            problems.append(f"{topic} is missing")
            continue
        schema = summary.schemas.get(ch.schema_id)
        got = (schema.name, schema.encoding, ch.message_encoding) if schema else ("", "", ch.message_encoding)
        if got != (name, schema_encoding, message_encoding):
            problems.append(f"{topic} has schema {got[0] or 'none'!r} ({got[1] or 'no'} schema, {got[2]} messages), "
                            f"expected {name!r} ({schema_encoding} schema, {message_encoding} messages)")
    return Check("schemas", not problems, "; ".join(problems))


def _check_per_step(per_step: dict[str, dict[int, int]]) -> Check:
    times = set().union(*(set(v) for v in per_step.values()))
    for topic, seen in per_step.items():
        missing = sorted(times - set(seen))
        if missing:
            return Check("one message per step", False, f"{topic} has no message at {missing[0]} ns "
                                                        f"({len(missing)} step(s) without one)")
        twice = sorted(t for t, n in seen.items() if n > 1)
        if twice:
            return Check("one message per step", False, f"{topic} has {seen[twice[0]]} messages at {twice[0]} ns")
    return Check("one message per step", True)


def _check_map(grids: list[Grid], metadata: dict[str, str], path: str) -> tuple[Warehouse | None, Check]:
    if not grids:
        return None, Check("map", False, "no /map message")
    try:
        warehouse = _grid_warehouse(grids[0], metadata.get("map", "map"))
    except FleetError as exc:
        return None, Check("map", False, str(exc))
    want = metadata.get("map_hash")
    if want is not None and warehouse.content_hash != want:
        return warehouse, Check("map", False, f"the /map grid's hash {warehouse.content_hash[:12]}... differs from "
                                              f"the metadata's map_hash {want[:12]}...")
    shape = f"{warehouse.height}x{warehouse.width}"
    if metadata.get("map_shape", shape) != shape:
        return warehouse, Check("map", False, f"the /map grid is {shape}, the metadata says {metadata['map_shape']}")
    return warehouse, Check("map", True)


# ---------------------------------------------------------------- recover
_CHUNK, _DATA_END = 0x06, 0x0F  # MCAP opcodes
_CHUNK_OP = bytes([_CHUNK])
_RECORD = struct.Struct("<BQ")  # opcode, body length


def _records(data: Any) -> Iterator[tuple[int, bytes | None]]:
    """The top-level records of an MCAP file's bytes, by their framing:
    ``(opcode, record bytes)``; a record whose length runs past the end ends
    the walk. Where the framing itself is broken (an opcode that cannot be),
    the next chunk whose length fits in the file is searched for, and
    ``(-1, None)`` marks the bytes skipped."""
    pos, n = len(_MAGIC), len(data)

    def fits(at: int) -> bool:
        return at + _RECORD.size <= n and at + _RECORD.size + _RECORD.unpack_from(data, at)[1] <= n

    while pos + _RECORD.size <= n:
        op, length = _RECORD.unpack_from(data, pos)
        end = pos + _RECORD.size + length
        if 0x01 <= op <= 0x10:
            if end > n:
                return  # cut off mid-record: the end of what was written
            yield op, bytes(data[pos:end])
            pos = end
            continue
        found = data.find(_CHUNK_OP, pos + 1)  # broken framing: the next plausible chunk
        while found >= 0 and not fits(found):
            found = data.find(_CHUNK_OP, found + 1)
        yield -1, None
        if found < 0:
            return
        pos = found


def recover(path: str | Path, out_path: str | Path, stats: dict | None = None) -> int:
    """Copy every complete message of a damaged recording into a new file.

    A file cut off mid-write (the process was killed) has no summary, and
    ``mcap``'s seeking reader fails on it. This walks the file's records by
    their framing and keeps what each one holds: a chunk that is damaged (its
    checksum or its compression fails) costs only its own messages, and the
    chunks after it are read on. Each complete message, with its schema,
    channel and the metadata, goes to ``out_path`` as a valid, indexed file. A
    complete file is copied whole. ``stats``, if given, receives
    ``damaged_chunks`` (chunks skipped) and ``cut_off`` (the file ends
    mid-record).

    Returns:
        The number of messages kept.

    Raises:
        RecordingError: for a missing or non-MCAP input, or an ``out_path``
            that is the input or cannot be written (a full disk: the partial
            output is removed).
    """
    import mmap

    src = Path(path)
    try:
        with open(src, "rb") as fp:
            head = fp.read(len(_MAGIC))
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RecordingError(f"{path}: is a directory, not an MCAP file") from None
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    if head != _MAGIC:
        raise RecordingError(f"{path}: not an MCAP file")
    out = Path(out_path)
    if out.exists() and out.resolve() == src.resolve():
        raise RecordingError(f"{out_path}: would overwrite the file being recovered; choose another output")
    existed = out.exists()
    try:
        dst = open(out, "wb")  # closed below
    except OSError as exc:
        raise RecordingError(f"{out_path}: cannot write the recovered file ({exc.strerror or exc})") from None
    kept = damaged = 0
    cut_off = False
    try:
        with open(src, "rb") as fp, dst, mmap.mmap(fp.fileno(), 0, access=mmap.ACCESS_READ) as data:
            writer = Writer(dst, chunk_size=128 * 1024, compression=CompressionType.ZSTD, index_types=IndexType.ALL)
            started = False
            schemas: dict[int, int] = {}
            channels: dict[int, int] = {}
            for op, record_bytes in _records(data):
                if op == _DATA_END:
                    break  # the summary after it repeats what the data section holds
                if record_bytes is None:
                    damaged += 1
                    continue
                inner = []
                try:
                    for record in StreamReader(io.BytesIO(_MAGIC + record_bytes), validate_crcs=True).records:
                        inner.append(record)
                except EndOfFile:  # the one record read whole: the stream ends where a file would go on
                    pass
                except Exception:  # a damaged record (a chunk's checksum or compression): only its own steps
                    damaged += op == _CHUNK
                    continue
                for record in inner:
                    if isinstance(record, Header):
                        writer.start(profile=record.profile, library=record.library)
                        started = True
                        continue
                    if not started:
                        writer.start()
                        started = True
                    if isinstance(record, Schema) and record.id not in schemas:
                        schemas[record.id] = writer.register_schema(record.name, record.encoding, record.data)
                    elif isinstance(record, Channel) and record.id not in channels:
                        if record.schema_id != 0 and record.schema_id not in schemas:
                            continue  # its schema was lost: its messages cannot be decoded
                        channels[record.id] = writer.register_channel(
                            record.topic, record.message_encoding, schemas.get(record.schema_id, 0),
                            dict(record.metadata)
                        )
                    elif isinstance(record, Message) and record.channel_id in channels:
                        writer.add_message(channels[record.channel_id], record.log_time, record.data,
                                           record.publish_time, record.sequence)
                        kept += 1
                    elif isinstance(record, Metadata):
                        writer.add_metadata(record.name, dict(record.metadata))
                    elif isinstance(record, Attachment):
                        writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type,
                                              record.data)
            else:
                cut_off = True
            if not started:
                writer.start()
            writer.finish()
    except OSError as exc:  # the output's disk is full: no half file is left where there was none
        if not existed:
            out.unlink(missing_ok=True)
        raise RecordingError(f"{out_path}: cannot write the recovered file ({exc.strerror or exc})") from None
    if stats is not None:
        stats.update(damaged_chunks=damaged, cut_off=cut_off)
    return kept
