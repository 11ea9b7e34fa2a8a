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

>>> from envs.maps import parse_map
>>> validate_paths(parse_map("...."), [[(0, 0), (0, 1)], [(0, 1), (0, 0)]])
Traceback (most recent call last):
...
planners.validate.PlanError: robots 0 and 1 swap cells (0, 0) and (0, 1) between t=0 and t=1
"""

from __future__ import annotations

from collections.abc import Sequence

from envs.errors import FleetError
from envs.maps import Cell, Kind, Warehouse

__all__ = ["PlanError", "validate_paths"]


class PlanError(FleetError):
    """A plan that breaks a rule: names the robot(s), the time step and the cells."""


def validate_paths(warehouse: Warehouse, paths: Sequence[Sequence[Cell]], names: Sequence[str] | None = None) -> int:
    """Check a plan; returns its makespan (the longest path's last time step).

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
    height, width = warehouse.shape
    kinds = warehouse.kinds

    def who(*idx: int) -> str:
        if names is not None:
            return " and ".join(names[i] for i in idx)
        return ("robots " if len(idx) > 1 else "robot ") + " and ".join(str(i) for i in idx)

    clean: list[list[Cell]] = []
    for i, path in enumerate(paths):
        if len(path) == 0:
            raise PlanError(f"{who(i)} has an empty path")
        cells = []
        for t, cell in enumerate(path):
            r, c = int(cell[0]), int(cell[1])
            if not (0 <= r < height and 0 <= c < width):
                raise PlanError(f"{who(i)} is off the map at t={t}: {(r, c)}")
            if kinds[r, c] == Kind.SHELF:
                raise PlanError(f"{who(i)} is on a shelf at t={t}: {(r, c)}")
            if t and abs(r - cells[-1][0]) + abs(c - cells[-1][1]) > 1:
                raise PlanError(f"{who(i)} jumps from {cells[-1]} to {(r, c)} between t={t - 1} and t={t}")
            cells.append((r, c))
        clean.append(cells)
    makespan = max(len(p) for p in clean) - 1

    def at(i: int, t: int) -> Cell:
        p = clean[i]
        return p[t] if t < len(p) else p[-1]

    for t in range(makespan + 1):
        seen: dict[Cell, int] = {}
        for i in range(len(clean)):
            cell = at(i, t)
            if cell in seen:
                raise PlanError(f"{who(seen[cell], i)} are both at {cell} at t={t}")
            seen[cell] = i
        if t == 0:
            continue
        before: dict[Cell, int] = {at(i, t - 1): i for i in range(len(clean))}
        for i in range(len(clean)):
            a, b = at(i, t - 1), at(i, t)
            j = before.get(b)
            if a != b and j is not None and j != i and at(j, t) == a:
                first, second = sorted((i, j))
                x, y = (a, b) if first == i else (b, a)
                raise PlanError(f"{who(first, second)} swap cells {x} and {y} between t={t - 1} and t={t}")
    return makespan
