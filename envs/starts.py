"""Where the robots of a run start: checked once when a world is built, drawn at every reset.

``starts`` is ``random`` (distinct random passable cells of the map's largest
connected part, not stations), ``homes`` (random distinct ``r`` cells; robots
beyond the number of homes start on random free cells) or a list of
``(row, col)``, one per robot.

>>> from fleet.envs.maps import parse_map
>>> w = parse_map("r.r\\n...\\n")
>>> check_starts(w, 2, [(0, 1), (1, 1)]).tolist()
[1, 4]
>>> sorted(draw_starts(w, 2, "homes", np.random.default_rng(0)).tolist())
[0, 2]
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fleet.envs.errors import EnvError, FleetError
from fleet.envs.maps import Cell, Warehouse

__all__ = ["check_starts", "draw_starts"]


def check_starts(warehouse: Warehouse, n: int, starts: str | Sequence[Cell]) -> str | np.ndarray:
    """``starts`` checked for ``n`` robots: the name, or the given cells as cell ids.

    Raises:
        EnvError: an unknown name, more robots than free cells or no homes, a
            list of the wrong length, a cell that is not passable, or two robots on one cell.
    """
    w = warehouse
    if not isinstance(starts, str):
        return _given_starts(w, n, list(starts))
    if starts == "random":
        free = len(np.setdiff1d(w.largest_component(), w.station_ids))
        if n > free:
            where = "" if free == w.n_cells - len(w.station_ids) else " in its largest connected part"
            raise EnvError(f"n_robots={n} is more than the {free} free cells of {w.name}{where} (stations excluded)")
    elif starts == "homes":
        if len(w.home_ids) == 0:
            raise EnvError(f"starts='homes' but {w.name} has no robot homes ('r' cells)")
        free = w.n_cells - len(w.station_ids)
        if n > free:
            raise EnvError(f"n_robots={n} is more than the {free} free cells of {w.name} (stations excluded)")
    else:
        raise EnvError(f"starts must be 'random', 'homes' or a list of (row, col), got {starts!r}")
    return starts


def _given_starts(w: Warehouse, n: int, cells: list) -> np.ndarray:
    if len(cells) != n:
        raise EnvError(f"starts lists {len(cells)} cells for n_robots={n}")
    ids = []
    for i, cell in enumerate(cells):
        try:
            ids.append(w.cell_id(tuple(cell), what=f"start of robot_{i}"))
        except FleetError as exc:
            raise EnvError(str(exc)) from None
    first: dict[int, int] = {}
    for i, cid in enumerate(ids):
        if cid in first:
            raise EnvError(f"starts: robot_{i} and robot_{first[cid]} both start on {w.cell(cid)}")
        first[cid] = i
    return np.array(ids, dtype=np.intp)


def draw_starts(warehouse: Warehouse, n: int, starts: str | np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``(n,)`` the start cell ids of a run, drawn from ``rng`` (``starts`` as ``check_starts`` returned it)."""
    w = warehouse
    if isinstance(starts, np.ndarray):
        return starts.copy()
    if starts == "homes":
        k = min(n, len(w.home_ids))
        pos = rng.choice(w.home_ids, size=k, replace=False).astype(np.intp)
        if k < n:  # more robots than homes: the rest start on random free cells
            free = np.setdiff1d(np.arange(w.n_cells), np.concatenate([w.station_ids, w.home_ids]))
            pos = np.concatenate([pos, rng.choice(free, size=n - k, replace=False)]).astype(np.intp)
        return pos
    # in the largest part of the map: closed-off pockets are not where the fleet works
    free = np.setdiff1d(w.largest_component(), w.station_ids)
    return rng.choice(free, size=n, replace=False).astype(np.intp)
