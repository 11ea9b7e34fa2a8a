"""Reading a League of Robot Runners Start-Kit output file back: each robot's cells and headings, tick by tick.

``decode_paths(output)`` replays an output file's ``actualPaths`` (or its
``plannerPaths``) from its ``start`` positions by the Start-Kit's own rules,
and ``check_output(output, warehouse)`` uses that replay to check the file
against itself and its map. It shares no code with ``fleet.logs.lorr``, which
writes the files: it is the independent reader the LoRR benchmark
(``bench/lorr.py``) checks fleet's ``--lorr-output`` with, and it reads the
Start-Kit's own files as well.

The two editions, as their source has them:

- 2023 (Start-Kit v1.1.5, ``ActionModelWithRotate::result_state``): the
  paths are comma-separated letters, one action a step: ``F`` forward one
  cell, ``R`` a quarter turn clockwise, ``C`` counter-clockwise, ``W`` wait,
  ``T`` the planner timed out (the robot stays). A step the kit refused
  (``is_valid``) is written as ``W`` for every robot, so ``actualPaths``
  replays as it happened.
- 2026 (Start-Kit v3.1.0, ``ActionModelWithRotate::result_state`` and
  ``Simulator::record_actual_movements``): segments of ``outputSegmentSize``
  ticks, ``[(t,row,col,heading,counter):(A d,A d,...)]``, ``A`` a letter as
  above held for ``d`` ticks. A drive or a turn takes ``agentMaxCounter``
  ticks: each tick of it counts the robot's counter up, and the cell or the
  heading changes on the last one (the counter is back to 0). Once an action
  has begun, a ``W`` pauses it and any other letter continues it (whatever
  the letter says) until it is done. Only the first segment's snapshot is
  read: the Start-Kit v3.1.0 writes the first segment's snapshot in every
  segment, fleet the true state; both are returned in ``LoRRPaths.snapshots``.

Headings are the Start-Kit's numbers throughout: 0 east, 1 south, 2 west,
3 north (``HEADINGS[h]`` is the letter). Cells are ``(row, col)``.

Example::

    import json
    from fleet.logs.lorr_output import decode_paths
    paths = decode_paths(json.load(open("out.json")))
    paths.states[7, 100]      # robot 7 after tick 100: (row, col, heading)

Bad input raises ``RecordingError`` naming the key and the robot.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from fleet.envs.maps import Warehouse
from fleet.logs._types import RecordingError

__all__ = ["HEADINGS", "LoRRPaths", "check_output", "decode_paths"]

#: The Start-Kit's heading letters by its numbers: 0 east, 1 south, 2 west, 3 north.
HEADINGS = "ESWN"
_CODES = {"F": 0, "R": 1, "C": 2, "W": 3, "T": 4}  # the Start-Kit's enum Action {FW, CR, CCR, W, NA}
_FW, _CR, _CCR, _W, _NA = range(5)
_MOVES = np.array([(0, 1), (1, 0), (0, -1), (-1, 0)], dtype=np.int64)  # (drow, dcol) facing E, S, W, N
_SEGMENT = re.compile(r"\[\((\d+),(\d+),(\d+),(\d+),(\d+)\):\(([^)]*)\)\]")


@dataclass(frozen=True)
class LoRRPaths:
    """One replay of an output file's paths.

    Attributes:
        states: ``(robots, ticks + 1, 3)`` int64: ``(row, col, heading)`` of
            each robot at the start (index 0) and after each tick.
        counters: ``(robots, ticks + 1)`` int64: ticks done of the action in
            progress (always 0 in the 2023 edition).
        actions: ``(robots, ticks)`` int8: the letters as codes, ``"FRCWT"[a]``.
        ticks_per_action: the file's ``agentMaxCounter`` (1 in the 2023 edition).
        snapshots: ``(robots, segments, 5)`` int64: each segment's header
            ``(tick, row, col, heading, counter)`` as written (2026 edition;
            no segments in the 2023 edition).
        edition: ``"2023"`` or ``"2026"``.
    """

    states: np.ndarray
    counters: np.ndarray
    actions: np.ndarray
    ticks_per_action: int
    snapshots: np.ndarray
    edition: str

    @property
    def ticks(self) -> int:
        """Ticks replayed (steps in the 2023 edition)."""
        return self.actions.shape[1]


def _letters(text: str, where: str) -> list[int]:
    try:
        return [_CODES[a] for a in text.split(",") if a] if text else []
    except KeyError as exc:
        raise RecordingError(f"{where}: unknown action {exc.args[0]!r} (expected one of F R C W T)") from None


def _segments(text: str, where: str) -> tuple[list[int], list[tuple[int, ...]]]:
    """A 2026 path string: its actions, one a tick, and its segment headers."""
    actions: list[int] = []
    heads: list[tuple[int, ...]] = []
    end = 0
    for m in _SEGMENT.finditer(text):
        if m.start() != end:
            break
        end = m.end()
        heads.append(tuple(int(g) for g in m.groups()[:5]))
        for run in m.group(6).split(","):
            letter, _, count = run.strip().partition(" ")
            if letter not in _CODES or not count.isdigit():
                raise RecordingError(f"{where}: segment {len(heads) - 1}: {run!r} is not 'A d' (A one of F R C W T)")
            actions.extend([_CODES[letter]] * int(count))
    if end != len(text):
        raise RecordingError(f"{where}: character {end}: expected a segment '[(t,row,col,heading,counter):(A d,...)]'")
    return actions, heads


def _start(output: Mapping, n: int) -> np.ndarray:
    start = output.get("start")
    if not isinstance(start, list) or len(start) != n:
        raise RecordingError(f"start: expected one [row, col, heading] per robot ({n}), got {str(start)[:60]}")
    out = np.zeros((n, 3), dtype=np.int64)
    for i, s in enumerate(start):
        # the 2023 kit writes a south-facing start as [row, col, "S", "W"] (a case without its break)
        if not isinstance(s, list) or len(s) < 3 or s[2] not in tuple(HEADINGS):
            raise RecordingError(f"start: robot {i}: {s!r} is not [row, col, heading letter]")
        out[i] = (int(s[0]), int(s[1]), HEADINGS.index(s[2]))
    return out


def decode_paths(output: Mapping, key: str = "actualPaths") -> LoRRPaths:
    """Replay ``output[key]`` (``"actualPaths"`` or ``"plannerPaths"``) from
    ``output["start"]`` by the Start-Kit's rules of the file's edition.

    Args:
        output: a Start-Kit output file, parsed (``json.load``), of either
            edition (told apart by its ``version`` key and its paths' form).
        key: which paths to replay.

    Returns:
        ``LoRRPaths``: every robot's ``(row, col, heading)`` at every tick.
        Replaying ``plannerPaths`` gives where the robots would have gone had
        nothing been refused.

    Raises:
        RecordingError: a missing key, a path that is not in the edition's
            form, or robots whose paths have different lengths.
    """
    paths = output.get(key)
    if not isinstance(paths, list) or not all(isinstance(p, str) for p in paths):
        raise RecordingError(f"{key}: expected a list of one path string per robot")
    n = len(paths)
    modern = str(output.get("version", "")).startswith("2026") or any(p.startswith("[") for p in paths)
    k = int(output.get("agentMaxCounter", 1)) if modern else 1
    if k < 1:
        raise RecordingError(f"agentMaxCounter must be at least 1, got {k}")
    if modern:
        decoded = [_segments(p, f"{key}[{i}]") for i, p in enumerate(paths)]
        acts = [a for a, _ in decoded]
        if len({len(h) for _, h in decoded}) > 1:
            raise RecordingError(f"{key}: the robots' paths have different numbers of segments")
        snaps = np.array([h for _, h in decoded], dtype=np.int64).reshape(n, -1, 5)
    else:
        acts = [_letters(p, f"{key}[{i}]") for i, p in enumerate(paths)]
        snaps = np.zeros((n, 0, 5), dtype=np.int64)
    lengths = {len(a) for a in acts}
    if len(lengths) > 1:
        raise RecordingError(f"{key}: the robots' paths have different lengths "
                             f"({min(lengths)} to {max(lengths)} ticks)")
    actions = np.array(acts, dtype=np.int8).reshape(n, -1)
    start = _start(output, n)
    if snaps.shape[1]:
        first = snaps[:, 0, 1:4]
        bad = np.flatnonzero((first != start).any(axis=1) | (snaps[:, 0, 4] != 0) | (snaps[:, 0, 0] != 0))
        if len(bad):
            raise RecordingError(f"{key}[{bad[0]}]: the first segment's header {snaps[bad[0], 0].tolist()} is not "
                                 f"the robot's start {start[bad[0]].tolist()} at tick 0 with counter 0")
    states, counters = _replay(start, actions, k)
    return LoRRPaths(states, counters, actions, k, snaps, "2026" if modern else "2023")


def _replay(start: np.ndarray, actions: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """``result_state`` for every robot, tick by tick, vectorised over robots."""
    n, ticks = actions.shape
    states = np.zeros((n, ticks + 1, 3), dtype=np.int64)
    counters = np.zeros((n, ticks + 1), dtype=np.int64)
    cell, head = start[:, :2].copy(), start[:, 2].copy()
    count = np.zeros(n, dtype=np.int64)
    doing = np.full(n, _NA, dtype=np.int64)  # the action in progress, NA where none
    states[:, 0, :2], states[:, 0, 2] = cell, head
    for t in range(ticks):
        a = actions[:, t].astype(np.int64)
        busy = (count > 0) & (doing != _NA)
        paused = busy & (a == _W)
        act = np.where(busy, doing, a)
        going = ~paused & (act <= _CCR)
        count[going] += 1
        done = going & (count >= k)
        fw = done & (act == _FW)
        cell[fw] += _MOVES[head[fw]]
        head[done & (act == _CR)] = (head[done & (act == _CR)] + 1) % 4
        head[done & (act == _CCR)] = (head[done & (act == _CCR)] + 3) % 4
        count[done] = 0
        doing = np.where(done, _NA, np.where(going, act, np.where(count > 0, doing, _NA)))
        states[:, t + 1, :2], states[:, t + 1, 2] = cell, head
        counters[:, t + 1] = count
    return states, counters


def _listed(kind: str, found: list[str], limit: int = 5) -> list[str]:
    more = f" (and {len(found) - limit} more)" if len(found) > limit else ""
    return [f"{kind}: {line}" for line in found[:limit]] + ([f"{kind}: {len(found)} in all{more}"] if more else [])


def _on_map(cells: np.ndarray, warehouse: Warehouse) -> list[str]:
    h, w = warehouse.index.shape
    r, c = cells[..., 0], cells[..., 1]
    inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
    free = inside.copy()
    free[inside] = warehouse.index[r[inside], c[inside]] >= 0
    return [f"robot {i} after tick {t}: ({cells[i, t, 0]}, {cells[i, t, 1]}) is "
            f"{'off the map' if not inside[i, t] else 'a shelf'}" for i, t in np.argwhere(~free)[:6].tolist()]


def _conflicts(cells: np.ndarray) -> list[str]:
    """Two robots in one cell after a tick, or two that swapped cells in one."""
    n, steps, _ = cells.shape
    width = int(cells[..., 1].max(initial=0)) + 1
    ids = (cells[..., 0] - cells[..., 0].min(initial=0)) * width + cells[..., 1]
    found = []
    order = np.sort(ids, axis=0)
    for t in np.flatnonzero((order[1:] == order[:-1]).any(axis=0))[:6].tolist():
        same = np.flatnonzero(ids[:, t] == order[1:, t][order[1:, t] == order[:-1, t]][0])
        r, c = cells[same[0], t].tolist()
        found.append(f"after tick {t}: robots {same.tolist()} are all on ({r}, {c})")
    moved = np.argwhere(ids[:, 1:] != ids[:, :-1])
    if len(moved):
        i, t = moved[:, 0], moved[:, 1]
        a, b = ids[i, t], ids[i, t + 1]
        span = int(ids.max()) + 1
        key = (t * span + np.minimum(a, b)) * span + np.maximum(a, b)
        _, first, counts = np.unique(key, return_index=True, return_counts=True)
        for j in first[counts > 1][:6].tolist():
            found.append(f"tick {t[j]}: robot {i[j]} swapped cells with another, at ({cells[i[j], t[j], 0]}, "
                         f"{cells[i[j], t[j], 1]})")
    return found


def _events(output: Mapping, cells: np.ndarray, edition: str) -> tuple[list[str], int]:
    """Every event a robot on its task's cell at that tick; the tasks finished."""
    found, finished = [], 0
    ticks = cells.shape[1] - 1
    if edition == "2026":
        errands = {int(t[0]): t[2] for t in output.get("tasks", [])}
        rows = [(int(e[0]), int(e[1]), int(e[2]), int(e[3])) for e in output.get("events", [])]
    else:
        errands = {int(t[0]): [t[1], t[2]] for t in output.get("tasks", [])}
        rows = [(int(e[1]), robot, int(e[0]), 1) for robot, evs in enumerate(output.get("events", []))
                for e in evs if e[2] == "finished"]
    for tick, robot, task, done in rows:
        cell = errands.get(task)
        if cell is None or not 1 <= done <= len(cell) // 2 or not 0 <= robot < len(cells) or not 0 <= tick <= ticks:
            found.append(f"[{tick}, {robot}, {task}, {done}] names no errand of a listed task, robot or tick")
            continue
        want = (cell[2 * done - 2], cell[2 * done - 1])
        if tuple(cells[robot, tick].tolist()) != want:
            found.append(f"robot {robot} after tick {tick} is on {tuple(cells[robot, tick].tolist())}, not on errand "
                         f"{done} of task {task} {want}")
        finished += done == len(cell) // 2
    return found, finished


def check_output(output: Mapping, warehouse: Warehouse | None = None) -> list[str]:
    """What is wrong with a Start-Kit output file, by the Start-Kit's rules:
    one line per problem, none for a sound file.

    It replays ``actualPaths`` (``decode_paths``) and checks that, with the
    map given, every robot stays on free cells of it; that no two robots are
    ever on one cell or swap cells; that every action done is the one planned
    or a wait (``plannerPaths``); that every event is its robot on its
    task's errand at that tick and ``numTaskFinished`` counts the finished
    ones; and, in the 2026 edition, that a delayed robot waits every tick of
    its ``delayIntervals`` and that ``makespan`` is the ticks replayed.

    Raises:
        RecordingError: a file whose paths cannot be decoded.
    """
    paths = decode_paths(output)
    cells = paths.states[..., :2]
    problems = []
    if warehouse is not None:
        problems += _listed("off the free cells", _on_map(cells, warehouse))
    problems += _listed("collision", _conflicts(cells))
    if "plannerPaths" in output:
        planned = decode_paths(output, "plannerPaths").actions
        if planned.shape != paths.actions.shape:
            problems.append(f"plannerPaths: {planned.shape[1]} ticks, actualPaths {paths.actions.shape[1]}")
        else:
            odd = np.argwhere((paths.actions != planned) & (paths.actions != _W))
            problems += _listed("not as planned", [f"robot {i}, tick {t}: did {'FRCWT'[paths.actions[i, t]]}, planned "
                                                   f"{'FRCWT'[planned[i, t]]}" for i, t in odd[:6].tolist()])
    wrong, finished = _events(output, cells, paths.edition)
    problems += _listed("event", wrong)
    if finished != output.get("numTaskFinished"):
        problems.append(f"numTaskFinished is {output.get('numTaskFinished')}, the events finish {finished}")
    if paths.edition == "2026":
        moving = [f"robot {i}, tick {t}: {'FRCWT'[paths.actions[i, t]]} while delayed ({s}..{e - 1})"
                  for i, spans in enumerate(output.get("delayIntervals", [])) for s, e in spans
                  for t in range(max(0, s), min(e, paths.ticks)) if paths.actions[i, t] != _W]
        problems += _listed("delay", moving)
        if output.get("makespan") != paths.ticks:
            problems.append(f"makespan is {output.get('makespan')}, the paths have {paths.ticks} ticks")
    return problems
