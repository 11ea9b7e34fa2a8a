"""PIBT: one step of priority inheritance with backtracking (Okumura et al. 2022).

Moves for every robot at once, never two robots in one cell and never two
exchanging cells, whatever the robots want. Robots choose in priority order;
each takes its first choice (its plan's next cell) if it can, else the
candidate (neighbours and its own cell) with the least cost-to-go to its
goal, ties at random. A robot that wants a cell where a robot stands that has
not chosen yet lends it its priority: that robot chooses next, and must not
choose to come the other way; if it finds nowhere to go (backtracking), the
first robot tries its next candidate. A robot that finds nowhere at all stays.
Robots marked fixed (at work where they stand) do not move.

The step is a numba kernel over flat arrays (cells as ids, a neighbour table,
cost-to-go rows); the recursion of the paper runs on an explicit stack.

>>> import numpy as np
>>> nbr = np.array([[0, 1, 0, 0], [1, 2, 1, 0], [2, 2, 2, 1]])  # a corridor 0 - 1 - 2
>>> pool = np.array([[2, 1, 0]])  # the cost-to-go to cell 2
>>> pibt_step(nbr, cells=[0, 1], pool=pool, rows=[0, 0], order=[0, 1]).tolist()  # robot 0 pushes robot 1 on
[1, 2]
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from fleet.planners import kernel_cache

__all__ = ["pibt_step"]

_NIL = -1


@numba.njit(cache=True)
def _cost(pool, rows, free_cost, big, i, cell):
    """Robot ``i``'s cost-to-go from ``cell`` (``free_cost`` for a robot with no goal)."""
    r = rows[i]
    if r < 0:
        return float(free_cost[cell])
    h = np.int64(pool[r, cell])
    return float(h if h < big else 1 << 30)


@numba.njit(cache=True)
def _turn_cost(tpool, trows, free_cost, big, heads, i, v, d, here):
    """The turn model's cost of robot ``i`` going for cell ``v`` the way ``d``
    (``d`` = -1: staying): the cost-to-go over headings from ``v`` facing
    ``d``, plus the turns it takes to face ``d`` first (a robot that must turn
    stays this step, so a move straight ahead is worth the most)."""
    h = heads[i]
    if d < 0:
        d, turns = h, 0
    else:
        turns = (d - h) % 4
        turns = 1 if turns == 3 else turns
    r = trows[i]
    if r < 0:
        return float(free_cost[v] + turns)
    c = np.int64(tpool[r, v * 4 + d])
    return float(c + turns if c < big else 1 << 30)


@numba.njit(cache=True)
def _candidates(i, cells, nbr, pool, rows, free_cost, big, preferred, tie, out, heads, tpool, trows, tbig):
    """Robot ``i``'s candidates into ``out``: the preferred cell first, then the
    others by cost-to-go plus ``tie``; returns how many. With ``heads`` (the
    turn model) the cost-to-go counts the turns (``_turn_cost``)."""
    n_cells = nbr.shape[0]
    here = cells[i]
    keys = np.empty(5, dtype=np.float64)
    turn = heads.shape[0] > 0
    m = 0
    for a in range(5):
        v = nbr[here, a] if a < 4 else here
        if a < 4 and (v == n_cells or v == here):
            continue
        if turn:
            k = _turn_cost(tpool, trows, free_cost, tbig, heads, i, v, a if a < 4 else -1, here) + tie[v]
        else:
            k = _cost(pool, rows, free_cost, big, i, v) + tie[v]
        j = m  # insertion sort, stable like list.sort
        while j > 0 and keys[j - 1] > k:
            keys[j] = keys[j - 1]
            out[j] = out[j - 1]
            j -= 1
        keys[j] = k
        out[j] = v
        m += 1
    first = preferred[i]
    if first >= 0:
        for j in range(m):
            if out[j] == first:
                for q in range(j, 0, -1):
                    out[q] = out[q - 1]
                out[0] = first
                break
    return m


@numba.njit(cache=True)
def pibt_kernel(cells, nbr, pool, rows, free_cost, big, order, preferred, fixed, tie, heads, tpool, trows, tbig):
    n_cells = nbr.shape[0]
    n = cells.shape[0]
    to = np.full(n, _NIL, dtype=np.int64)
    occupant = np.full(n_cells, _NIL, dtype=np.int64)  # robot standing on a cell now
    claimed = np.full(n_cells, _NIL, dtype=np.int64)  # robot that goes to a cell next
    for i in range(n):
        occupant[cells[i]] = i
    for i in range(n):
        if fixed[i]:
            to[i] = cells[i]
            claimed[cells[i]] = i
    # The recursion's frames: robot, candidates, how many, the next to try.
    f_robot = np.empty(n, dtype=np.int64)
    f_cand = np.empty((n, 5), dtype=np.int64)
    f_count = np.empty(n, dtype=np.int64)
    f_next = np.empty(n, dtype=np.int64)
    for i0 in order:
        if to[i0] != _NIL:
            continue
        sp = 0
        f_robot[0] = i0
        f_count[0] = _candidates(i0, cells, nbr, pool, rows, free_cost, big, preferred, tie, f_cand[0], heads,
                                 tpool, trows, tbig)
        f_next[0] = 0
        result = _NIL  # the answer of the frame just left: 1 found a move, 0 did not
        while sp >= 0:
            i = f_robot[sp]
            here = cells[i]
            if result == 1:  # the robot pushed aside found a move, so this one has its cell
                sp -= 1
                continue
            result = _NIL
            pushed = False
            while f_next[sp] < f_count[sp]:
                v = f_cand[sp, f_next[sp]]
                f_next[sp] += 1
                if claimed[v] != _NIL:
                    continue
                j = occupant[v]
                if j != _NIL and j != i and to[j] == here:
                    continue  # a swap with the robot there
                to[i] = v
                claimed[v] = i
                if j != _NIL and j != i and to[j] == _NIL:  # it inherits the priority
                    sp += 1
                    f_robot[sp] = j
                    f_count[sp] = _candidates(j, cells, nbr, pool, rows, free_cost, big, preferred, tie, f_cand[sp],
                                              heads, tpool, trows, tbig)
                    f_next[sp] = 0
                    pushed = True
                else:
                    result = 1
                break
            if pushed:
                continue
            if result == 1:
                sp -= 1
                continue
            to[i] = here  # nowhere to go: stays, and the robot that pushed it tries on
            claimed[here] = i
            result = 0
            sp -= 1
    return to


def pibt_step(
    neighbors: np.ndarray,
    cells: Sequence[int] | np.ndarray,
    pool: np.ndarray,
    rows: Sequence[int] | np.ndarray,
    order: Sequence[int] | np.ndarray,
    preferred: Sequence[int] | np.ndarray | None = None,
    fixed: Sequence[bool] | np.ndarray | None = None,
    tie: np.ndarray | None = None,
    free_cost: np.ndarray | None = None,
) -> np.ndarray:
    """One PIBT step: every robot's next cell, no vertex conflict, no swap.

    Args:
        neighbors: ``(n_cells, 4)`` the cell each action leads to (``n_cells``
            into a shelf, the cell itself off the map's edge): ``Warehouse.neighbors``.
        cells: each robot's cell, all distinct.
        pool, rows: cost-to-go, ``pool[rows[i], c]`` robot ``i``'s from cell
            ``c``, ``np.iinfo(pool.dtype).max`` where there is no route (a
            route table's ``rows``); ``rows[i] = -1`` for a robot with no goal,
            which uses ``free_cost`` (default 0 everywhere).
        order: every robot, highest priority first.
        preferred: each robot's first choice, -1 for none.
        fixed: robots that stay where they are.
        tie: ``(n_cells,)`` random numbers in [0, 1) that break ties between
            equal costs (default: none, the lower action first).

    Returns:
        ``(n,)`` int64 next cell of every robot.
    """
    nbr = np.ascontiguousarray(neighbors, dtype=np.int32)
    n_cells = nbr.shape[0]
    cells = np.ascontiguousarray(cells, dtype=np.int64)
    n = cells.shape[0]
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    order = np.ascontiguousarray(order, dtype=np.int64)
    preferred = np.full(n, _NIL, dtype=np.int64) if preferred is None else np.ascontiguousarray(preferred, np.int64)
    fixed = np.zeros(n, dtype=np.bool_) if fixed is None else np.ascontiguousarray(fixed, dtype=np.bool_)
    tie = np.zeros(n_cells + 1) if tie is None else np.ascontiguousarray(tie, dtype=np.float64)
    free_cost = np.zeros(n_cells, dtype=np.int64) if free_cost is None else np.ascontiguousarray(free_cost, np.int64)
    if not (rows.shape == preferred.shape == fixed.shape == (n,)) or sorted(order.tolist()) != list(range(n)):
        raise ValueError(f"cells, rows, preferred and fixed need one entry per robot ({n}) and order every robot once")
    if n and (cells.min() < 0 or cells.max() >= n_cells or np.unique(cells).size != n):
        raise ValueError("cells must be distinct cell ids of the map")
    big = int(np.iinfo(pool.dtype).max) if np.issubdtype(pool.dtype, np.integer) else 1 << 62
    none = np.zeros(0, dtype=np.int64)
    return pibt_kernel(cells, nbr, pool, rows, free_cost, big, order, preferred, fixed, tie, none, pool[:0], rows, big)

kernel_cache.refresh(__name__, globals(), [])
