"""Guidance for flow: directed edge costs that steer a dense fleet into lanes.

On a crowded floor, robots that take their shortest routes meet head on in
every aisle, and each meeting costs both of them turns and waits. A guidance
graph (Zhang et al. 2024, "Guidance Graph Optimization for Lifelong
Multi-Agent Path Finding") prices every move by its direction, so that the
planner keeps traffic one way per lane. Its human-designed baseline, used by
the 2023 winner WPPL on random-32-32-20 and Paris, is the *crisscross*
pattern: every row a one-way street, alternately east and west, every column
alternately south and north. Here a move against its lane costs ``cost``
steps more; along it, nothing more. (WPPL prices the same pattern 1 and 3 in
units of half a step.)

The costs are a function of the map's grid only, so they cost nothing to
compute and need not be saved: ``crisscross`` builds them when a scheduler
is made. What the lanes gain at each density is measured by
``bench/anytime.py`` (``--no-lanes-too`` runs each instance both ways).
Below about half the floor the lanes cost more detour than they save;
hence ``DENSE``: schedulers lay lanes by default only where the
robots fill that share of the free cells.
"""

from __future__ import annotations

import numpy as np

from fleet.envs.maps import Warehouse

__all__ = ["DENSE", "LANE_COST", "crisscross"]

#: Robots per free cell from which the anytime planner lays lanes by default
#: (between the 0.49 where they lost and the 0.63 where they gained, in the table above).
DENSE = 0.55
#: What a move against its lane costs by default, in steps.
LANE_COST = 1.0


def crisscross(warehouse: Warehouse, cost: float = LANE_COST) -> np.ndarray:
    """The crisscross guidance: ``(n_cells * 4,)`` float64, the extra cost of a
    move from cell id ``c`` in direction ``d`` (0 N, 1 E, 2 S, 3 W, the grid
    moves' order) at ``c * 4 + d``.

    Rows of even index run east (a move west there costs ``cost``), odd rows
    west; columns of even index run south, odd ones north. Every pair of
    opposite moves between two cells has exactly one of them priced.

    >>> from fleet.envs.maps import load_map
    >>> w = load_map("seed")
    >>> lanes = crisscross(w)
    >>> c = w.cell_id((0, 5))
    >>> [float(x) for x in lanes[c * 4: c * 4 + 4]]  # row 0 runs east, column 5 north
    [0.0, 0.0, 1.0, 1.0]
    """
    if isinstance(cost, bool) or not isinstance(cost, (int, float)) or not 0 <= cost < 1e6:
        raise ValueError(f"a lane's cost must be a number of steps >= 0, got {cost!r}")
    rc = np.asarray(warehouse.cells, dtype=np.int64).reshape(-1, 2)
    even_row, even_col = rc[:, 0] % 2 == 0, rc[:, 1] % 2 == 0
    lanes = np.zeros((len(rc), 4), dtype=np.float64)
    lanes[:, 0] = np.where(even_col, cost, 0.0)  # north: against an even column's southward lane
    lanes[:, 1] = np.where(even_row, 0.0, cost)  # east: against an odd row's westward lane
    lanes[:, 2] = np.where(even_col, 0.0, cost)  # south
    lanes[:, 3] = np.where(even_row, cost, 0.0)  # west
    return lanes.ravel()
