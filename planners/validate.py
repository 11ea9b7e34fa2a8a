"""An independent plan validator: shares no code with the scheduler.

Given a map and paths (one list of ``(row, col)`` cells per robot, one cell per
time step from t = 0), it checks that every step is a move to a 4-neighbour or
a wait, that every cell is on the map and free (not a shelf), that no two
robots are in one cell at one time (a vertex conflict) and that no two robots
exchange cells between two time steps (a swap). A robot whose path is shorter
than the others stays at its last cell (parked) for the rest of the plan.
Errors name the robot(s), the time step and the cells.

It reads the map's letters through ``Warehouse.kinds`` only, and works on
plain tuples, so that a bug in the scheduler's id arithmetic cannot hide.

>>> from fleet.envs.maps import parse_map
>>> validate_paths(parse_map("...."), [[(0, 0), (0, 1)], [(0, 1), (0, 0)]])
Traceback (most recent call last):
...
fleet.planners.validate.PlanError: robots 0 and 1 swap cells (0, 0) and (0, 1) between t=0 and t=1
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fleet.envs.errors import FleetError
from fleet.envs.maps import Cell, Kind, Warehouse

__all__ = ["PlanError", "StepValidator", "validate_paths"]


class PlanError(FleetError):
    """A plan that breaks a rule: names the robot(s), the time step and the cells."""


class _Rules:
    """The rules, worded once: a robot's own (on the map, not on a shelf, one
    step at a time) and between robots (one cell each, no swaps)."""

    def __init__(self, warehouse: Warehouse, names: Sequence[str] | None) -> None:
        self.height, self.width = warehouse.shape
        self.kinds = warehouse.kinds
        self.names = names

    def who(self, *idx: int) -> str:
        if self.names is not None:
            return " and ".join(self.names[i] for i in idx)
        return ("robots " if len(idx) > 1 else "robot ") + " and ".join(str(i) for i in idx)

    def own(self, i: int, t: int, cell: Cell, prev: Cell | None) -> Cell:
        r, c = int(cell[0]), int(cell[1])
        if not (0 <= r < self.height and 0 <= c < self.width):
            raise PlanError(f"{self.who(i)} is off the map at t={t}: {(r, c)}")
        if self.kinds[r, c] == Kind.SHELF:
            raise PlanError(f"{self.who(i)} is on a shelf at t={t}: {(r, c)}")
        if prev is not None and abs(r - prev[0]) + abs(c - prev[1]) > 1:
            raise PlanError(f"{self.who(i)} jumps from {prev} to {(r, c)} between t={t - 1} and t={t}")
        return (r, c)

    def between(self, t: int, before: Sequence[Cell] | None, now: Sequence[Cell]) -> None:
        seen: dict[Cell, int] = {}
        for i, cell in enumerate(now):
            j = seen.setdefault(cell, i)
            if j != i:
                raise PlanError(f"{self.who(j, i)} are both at {cell} at t={t}")
        if before is None:
            return
        was = {cell: i for i, cell in enumerate(before)}
        for i, (a, b) in enumerate(zip(before, now, strict=True)):
            j = was.get(b)
            if a != b and j is not None and j != i and now[j] == a:
                first, second = sorted((i, j))
                x, y = (a, b) if first == i else (b, a)
                raise PlanError(f"{self.who(first, second)} swap cells {x} and {y} between t={t - 1} and t={t}")


def validate_paths(warehouse: Warehouse, paths: Sequence[Sequence[Cell]], names: Sequence[str] | None = None) -> int:
    """Check a plan; returns its makespan (the longest path's last time step).

    The rules are checked with numpy over the whole plan (10,000 robots over
    hundreds of steps in well under a second); the step where one breaks is
    then worded by the same plain-tuple rules as ``StepValidator``.

    Args:
        warehouse: the map.
        paths: one list of ``(row, col)`` cells per robot, index = time step.
        names: how to call each robot in errors (default ``robot N`` / ``robots N and M``).

    Raises:
        PlanError: on the first broken rule found: each robot's own rules
            first (continuity, cells on the map and free), then conflicts
            between robots in time order.
    """
    if len(paths) == 0:
        raise PlanError("the plan has no paths")
    rules = _Rules(warehouse, names)
    height, width = warehouse.shape
    shelf = warehouse.kinds == Kind.SHELF
    arrays = []
    for i, path in enumerate(paths):
        if len(path) == 0:
            raise PlanError(f"{rules.who(i)} has an empty path")
        a = np.asarray(path, dtype=np.int64).reshape(len(path), 2)
        bad = (a[:, 0] < 0) | (a[:, 0] >= height) | (a[:, 1] < 0) | (a[:, 1] >= width)
        bad[~bad] = shelf[a[~bad, 0], a[~bad, 1]]
        bad[1:] |= np.abs(np.diff(a, axis=0)).sum(axis=1) > 1
        if bad.any():  # word it: the robot's own rules up to the first bad step
            prev = None
            for t, cell in enumerate(path[: int(np.argmax(bad)) + 1]):
                prev = rules.own(i, t, cell, prev)
        arrays.append(a[:, 0] * width + a[:, 1])
    makespan = max(len(p) for p in arrays) - 1
    codes = np.empty((len(arrays), makespan + 1), dtype=np.int64)  # robot x time, parked at its last cell
    for i, a in enumerate(arrays):
        codes[i, : len(a)] = a
        codes[i, len(a):] = a[-1]
    first = makespan + 1
    ordered = np.sort(codes, axis=0)
    vertex = np.flatnonzero((ordered[1:] == ordered[:-1]).any(axis=0))
    if vertex.size:
        first = int(vertex[0])
    if makespan:
        cells = height * width
        a, b = codes[:, :-1], codes[:, 1:]
        moved = a != b
        t = np.broadcast_to(np.arange(1, makespan + 1), a.shape)[moved]
        # Two moves over one edge at one step: a swap (or, the same way, two robots in one cell).
        edge = np.sort((t * cells + np.minimum(a[moved], b[moved])) * cells + np.maximum(a[moved], b[moved]))
        twice = np.flatnonzero(edge[1:] == edge[:-1])
        if twice.size:
            first = min(first, int(edge[twice[0]] // (cells * cells)))
    if first <= makespan:  # word it: the rules between robots at that step
        def at(t: int) -> list[Cell]:
            return [(int(c) // width, int(c) % width) for c in codes[:, t]]

        rules.between(first, at(first - 1) if first else None, at(first))
        raise AssertionError(f"a conflict was found at t={first} but not worded")  # pragma: no cover
    return makespan


class StepValidator:
    """The same rules, checked one step at a time as a run goes on (a
    lifelong run of thousands of robots need not keep its trajectory).

    ``StepValidator(warehouse, names)`` then ``check(t, cells)`` with every
    robot's ``(row, col)`` at step ``t = 0, 1, 2, ...``; a ``PlanError`` on
    the first broken rule, worded as ``validate_paths`` words it.

    >>> from fleet.envs.maps import parse_map
    >>> v = StepValidator(parse_map("...."), ["a", "b"])
    >>> v.check(0, [(0, 0), (0, 2)])
    >>> v.check(1, [(0, 1), (0, 1)])
    Traceback (most recent call last):
    ...
    fleet.planners.validate.PlanError: a and b are both at (0, 1) at t=1
    """

    def __init__(self, warehouse: Warehouse, names: Sequence[str] | None = None) -> None:
        self._rules = _Rules(warehouse, names)
        self._shelf = warehouse.kinds == Kind.SHELF
        self._before: np.ndarray | None = None  # (n, 2) cells of the last step checked

    def check(self, t: int, cells: Sequence[Cell]) -> None:
        now = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        before = self._before
        h, w = self._shelf.shape
        bad = (now[:, 0] < 0) | (now[:, 0] >= h) | (now[:, 1] < 0) | (now[:, 1] >= w)
        bad[~bad] = self._shelf[now[~bad, 0], now[~bad, 1]]
        if before is not None:
            bad |= np.abs(now - before).sum(axis=1) > 1
        code = now[:, 0] * w + now[:, 1]
        broken = bad.any() or np.unique(code).size != code.size
        if not broken and before is not None:
            was = before[:, 0] * w + before[:, 1]
            moved = was != code
            edge = np.sort(np.minimum(was, code)[moved] * (h * w) + np.maximum(was, code)[moved])
            broken = bool((edge[1:] == edge[:-1]).any())  # two moves over one edge: a swap
        if broken:  # word it with the plain rules (they raise)
            old = None if before is None else [tuple(map(int, c)) for c in before]
            own = self._rules.own
            plain = [own(i, t, cell, old[i] if old is not None else None) for i, cell in enumerate(cells)]
            self._rules.between(t, old, plain)
            raise AssertionError(f"a broken rule was found at t={t} but not worded")  # pragma: no cover
        self._before = now
