"""BFS distance tables over a warehouse, for diagnostics and tests.

The router never uses these: routes come from the learned Q-table. They answer
"how short could this route be?" for ``fleet train --json``'s
``optimal_fraction`` (with ``--bfs-check``) and for checks against BFS. The
scheduler's lower bound is not BFS's: it is the sum of the route table's trip
lengths, shortest because every slice is certified.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from envs.maps import Warehouse

__all__ = ["distance_table", "optimal_fraction"]


def distance_table(warehouse: Warehouse, goal_ids: Sequence[int]) -> np.ndarray:
    """``(G, n_cells)`` int32 BFS distance from every passable cell to each goal
    (``-1`` where unreachable); moves are symmetric, so this is one
    breadth-first flood per goal.

    >>> from envs.maps import parse_map
    >>> w = parse_map("P..")
    >>> distance_table(w, [0]).tolist()
    [[0, 1, 2]]
    """
    goal_ids = np.asarray(goal_ids, dtype=np.int64)
    out = np.empty((len(goal_ids), warehouse.n_cells), dtype=np.int32)
    for i, g in enumerate(goal_ids):
        out[i] = warehouse.reach([int(g)])
    return out


def optimal_fraction(steps: np.ndarray, distances: np.ndarray) -> float:
    """Share of cells whose routes to every goal are as short as BFS says:
    ``steps`` and ``distances`` are ``(G, n_cells)`` tables (``-1`` = no route).
    Goals themselves count as optimal for their own row."""
    ok = (steps == distances) & (distances >= 0)
    return float(ok.all(axis=0).mean())
