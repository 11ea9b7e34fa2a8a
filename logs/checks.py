"""``inspect``: what a recording holds, and the checks it must pass.

The checks: ``schemas`` (every topic with its well-known schema and
encodings), ``time order`` (no topic goes back in log time), ``timestamps``
(each message's publish time and own stamps equal its log time), ``one
message per step`` (``/scene``, ``/fleet/robots`` and ``/fleet/metrics``),
``map`` (``/map`` agrees with the metadata's hash and shape) and
``conflicts`` (no two robots on one cell, no swaps, no jumps, no robot on a
shelf, or what a plan validator handed in finds).

Example::

    from fleet.logs.checks import inspect
    report = inspect("run.mcap")
    print(report)            # a text summary; report.ok, report.failed
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Grid_pb2 import Grid
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from fleet.envs.errors import FleetError
from fleet.envs.maps import Cell, Kind, Warehouse
from fleet.logs._file import Recording, decode_robots, grid_warehouse, stamp
from fleet.logs._types import NS, TOPICS

__all__ = ["Check", "Report", "TopicInfo", "Validator", "inspect"]

_EVERY_STEP = ("/scene", "/fleet/robots", "/fleet/metrics")
_SHOWN = 3  # problems of one kind named in a check's reason, at the most

#: ``validate(warehouse, paths, names)``, as ``fleet.planners.validate.validate_paths``:
#: raises a ``FleetError`` naming the robots and ``t`` (from 0) of the first conflict.
Validator = Callable[[Warehouse, Sequence[Sequence[Cell]], Sequence[str]], Any]
Frames = list[tuple[int, dict[str, Cell]]]  # (step, robot -> cell), one per /fleet/robots message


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
            lines[0] += f", {self.start_ns / NS:g} s to {self.end_ns / NS:g} s"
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
    with Recording(path) as rec:
        scan = _Scan(rec.summary.channels, rec.step_ns)
        for _, channel, message in rec.messages(log_time_order=False):
            scan.add(channel.id, channel.topic, message)
        warehouse, map_check = _check_map(scan.grids, rec.metadata)
        scan.frames.sort(key=lambda f: f[0])
        checks = (
            _check_schemas(rec.summary),
            Check("time order", not scan.backwards, "; ".join(scan.backwards)),
            Check("timestamps", not scan.stamp_errors, "; ".join(scan.stamp_errors)),
            _check_per_step(scan.per_step),
            map_check,
            _check_conflicts(validate, warehouse, scan.frames),
        )
        return scan.report(rec, checks)


class _Scan:
    """What one pass over a recording's messages gathers for the report and its checks."""

    def __init__(self, channels: dict[int, Any], step_ns: int | None) -> None:
        self.step_ns = step_ns
        self.counts: dict[int, int] = dict.fromkeys(channels, 0)
        self.last_time: dict[str, int] = {}
        self.backwards: list[str] = []
        self.stamp_errors: list[str] = []
        self.per_step: dict[str, dict[int, int]] = {t: {} for t in _EVERY_STEP}
        self.frames: Frames = []
        self.robots: set[str] = set()
        self.last_metrics: dict[str, float | int] = {}
        self.grids: list[Grid] = []
        self.start: int | None = None
        self.end: int | None = None
        self.total = 0

    def add(self, channel_id: int, topic: str, message: Any) -> None:
        """One message, in the file's order."""
        t = message.log_time
        self.counts[channel_id] += 1
        self.total += 1
        self.start = t if self.start is None else min(self.start, t)
        self.end = t if self.end is None else max(self.end, t)
        last = self.last_time
        if topic in last and t < last[topic] and len(self.backwards) < _SHOWN:
            self.backwards.append(f"{topic} goes back from {last[topic]} ns to {t} ns")
        last[topic] = max(t, last.get(topic, t))
        errors = self.stamp_errors
        try:
            stamps = _timestamps(topic, message.data, self.step_ns)
        except Exception as exc:  # a message that does not decode is a failed check, not a crash
            errors.append(f"{topic} message at {t} ns does not decode ({type(exc).__name__})")
            return
        if message.publish_time != t and len(errors) < _SHOWN:
            errors.append(f"{topic} message at {t} ns has publish time {message.publish_time} ns")
        bad = next((s for s in stamps if s != t), None)
        if bad is not None and len(errors) < _SHOWN:
            errors.append(f"{topic} message at log time {t} ns is stamped {bad} ns")
        if topic in self.per_step:
            self.per_step[topic][t] = self.per_step[topic].get(t, 0) + 1
        if topic == "/fleet/robots":
            step, states = decode_robots(message.data)
            self.frames.append((step, {r.id: (r.row, r.col) for r in states}))
            self.robots.update(r.id for r in states)
        elif topic == "/fleet/metrics":
            self.last_metrics = {k: v for k, v in json.loads(message.data).items() if k != "step"}
        elif topic == "/map":
            self.grids.append(Grid.FromString(message.data))

    def report(self, rec: Recording, checks: Sequence[Check]) -> Report:
        """The ``Report`` of what was scanned, with its ``checks``."""
        summary = rec.summary
        topics = tuple(
            TopicInfo(
                ch.topic,
                summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else "",
                summary.schemas[ch.schema_id].encoding if ch.schema_id in summary.schemas else "",
                ch.message_encoding,
                self.counts[cid],
            )
            for cid, ch in sorted(summary.channels.items())
        )
        steps = sorted(f[0] for f in self.frames)
        return Report(
            path=rec.path,
            metadata=dict(rec.metadata),
            topics=topics,
            messages=self.total,
            start_ns=self.start,
            end_ns=self.end,
            steps=len(steps),
            first_step=steps[0] if steps else None,
            last_step=steps[-1] if steps else None,
            robots=tuple(sorted(self.robots, key=_natural)),
            last_metrics=self.last_metrics,
            checks=tuple(checks),
        )


def _timestamps(topic: str, data: bytes, step_ns: int | None) -> list[int]:
    """The message's own timestamps (one per stamped part), by topic."""
    if topic in ("/scene", "/routes"):
        msg = SceneUpdate.FromString(data)
        return [stamp(e.timestamp) for e in msg.entities] + [stamp(d.timestamp) for d in msg.deletions]
    if topic in ("/map", "/fleet/congestion"):
        return [stamp(Grid.FromString(data).timestamp)]
    if topic == "/tf":
        return [stamp(tf.timestamp) for tf in FrameTransforms.FromString(data).transforms]
    if topic == "/fleet/events":
        return [stamp(Log.FromString(data).timestamp)]
    if topic in ("/fleet/robots", "/fleet/metrics") and step_ns is not None:
        return [json.loads(data)["step"] * step_ns]
    return []


def _natural(name: str) -> tuple:
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name))


# ---------------------------------------------------------------- the checks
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


def _check_map(grids: list[Grid], metadata: dict[str, str]) -> tuple[Warehouse | None, Check]:
    if not grids:
        return None, Check("map", False, "no /map message")
    try:
        warehouse = grid_warehouse(grids[0], metadata.get("map", "map"))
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


def _check_conflicts(validate: Validator | None, warehouse: Warehouse | None, frames: Frames) -> Check:
    if validate is not None and warehouse is not None:
        reason = _validator_conflicts(validate, warehouse, frames)
    elif validate is not None:
        reason = "no readable /map to validate the robots' paths against"
    else:
        reason = _builtin_conflicts(warehouse, frames)
    return Check("conflicts", not reason, reason)


def _builtin_conflicts(warehouse: Warehouse | None, frames: Frames) -> str:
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


def _validator_conflicts(validate: Validator, warehouse: Warehouse, frames: Frames) -> str:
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
