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
cost-to-go rows); the recursion of the paper runs on an explicit stack. Its
core (``pibt_for``) is the one LaCAM's successors come from too
(``fleet.planners.lacam_pibt``): each hands it its own rule for a robot's
candidates.

>>> import numpy as np
>>> nbr = np.array([[0, 1, 0, 0], [1, 2, 1, 0], [2, 2, 2, 1]])  # a corridor 0 - 1 - 2
>>> pool = np.array([[2, 1, 0]])  # the cost-to-go to cell 2
>>> pibt_step(nbr, cells=[0, 1], pool=pool, rows=[0, 0], order=[0, 1]).tolist()  # robot 0 pushes robot 1 on
[1, 2]
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Sequence

import numba
import numpy as np

from fleet.planners import kernel_cache

__all__ = ["PibtSpace", "no_settle", "pibt_for", "pibt_kernel", "pibt_step"]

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


#: The work space of one PIBT step over ``n`` robots: ``q_to[i]`` robot ``i``'s
#: cell next (-1: not chosen yet), ``occ_now[c]`` / ``occ_next[c]`` the robot
#: on cell ``c`` now / next (-1: none), ``cand[i, :ncand[i]]`` its candidates
#: best first and ``kpos[i]`` the one it is on, ``stack`` the recursion's robots.
PibtSpace = namedtuple("PibtSpace", ["q_to", "occ_now", "occ_next", "cand", "ncand", "kpos", "stack"])


def pibt_for(candidates, settle):
    """PIBT for one robot under a rule of candidates: ``pibt_robot(i0,
    q_from, space, rule)``, a numba function, for robot ``i0`` (not chosen
    yet) from the configuration ``q_from``: it takes its best free
    candidate; a robot standing there that has not chosen inherits its
    priority and must move first, or the next candidate is tried; a robot
    that finds nowhere to go stays. It returns True if ``i0`` got a cell
    other than by being forced to stay.

    What differs between PIBT's users is ``rule``'s, read by two numba
    functions: ``candidates(i, q_from, space, rule)`` writes robot ``i``'s
    cells to try into ``space.cand[i]``, best first, and their count into
    ``space.ncand[i]``; ``settle(i, q_from, space, rule)`` runs when ``i``
    has its cell (the swap technique pulls a partner along there;
    ``no_settle`` does nothing). The recursion of the paper runs on an
    explicit stack, each robot resuming at its ``kpos``.

    The function is inlined into each kernel that calls it, whose own cache
    holds it (a function made here has no cache of its own: numba would key
    it on this file alone and could load a stale copy of ``candidates``);
    ``candidates`` and ``settle`` are best inlined too (``inline="always"``),
    so that the rule's arrays are not passed robot by robot."""

    @numba.njit(inline="always")
    def pibt_robot(i0, q_from, space, rule):
        q_to, occ_now, occ_next, cand, ncand, kpos, stack = space
        sp = 0
        stack[0] = i0
        candidates(i0, q_from, space, rule)
        kpos[i0] = 0
        result = False
        resuming = False
        while True:
            i = stack[sp]
            if resuming:
                resuming = False
                if result:
                    settle(i, q_from, space, rule)
                    if sp == 0:
                        return True
                    sp -= 1
                    resuming = True
                    continue
                kpos[i] += 1  # the robot in the way could not move: try the next cell
            called = False
            done = False
            while kpos[i] < ncand[i]:
                u = cand[i, kpos[i]]
                if occ_next[u] >= 0:
                    kpos[i] += 1
                    continue
                j = occ_now[u]
                if j >= 0 and q_to[j] == q_from[i]:  # would swap with j
                    kpos[i] += 1
                    continue
                occ_next[u] = i
                q_to[i] = u
                if j >= 0 and j != i and q_to[j] < 0:  # priority inheritance
                    sp += 1
                    stack[sp] = j
                    candidates(j, q_from, space, rule)
                    kpos[j] = 0
                    called = True
                    break
                done = True
                break
            if called:
                continue
            if done:
                settle(i, q_from, space, rule)
                result = True
            else:
                occ_next[q_from[i]] = i  # nowhere to go: stay (the caller tries elsewhere)
                q_to[i] = q_from[i]
                result = False
            if sp == 0:
                return result
            sp -= 1
            resuming = True

    return pibt_robot


@numba.njit(cache=True, inline="always")
def no_settle(i, q_from, space, rule):
    """Nothing to do once a robot has its cell (a ``settle`` for ``pibt_for``)."""


@numba.njit(cache=True, inline="always")
def _candidates(i, cells, space, rule):
    """Robot ``i``'s candidates into ``space.cand[i]``: the preferred cell
    first, then the others by cost-to-go plus ``tie``. With ``heads`` (the
    turn model) the cost-to-go counts the turns (``_turn_cost``)."""
    nbr, pool, rows, free_cost, big, preferred, tie, heads, tpool, trows, tbig = rule
    out = space.cand[i]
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
    space.ncand[i] = m


_pibt = pibt_for(_candidates, no_settle)


@numba.njit(cache=True)
def pibt_kernel(cells, nbr, pool, rows, free_cost, big, order, preferred, fixed, tie, heads, tpool, trows, tbig):
    """Every robot's next cell by PIBT, robots in ``order``, each one's first
    choice ``preferred`` (``pibt_step`` says what the arguments hold; ``heads``,
    ``tpool``, ``trows``, ``tbig``: the turn model's headings and costs over
    them, ``heads`` empty for grid moves)."""
    n_cells = nbr.shape[0]
    n = cells.shape[0]
    space = PibtSpace(np.full(n, _NIL, dtype=np.int64), np.full(n_cells, _NIL, dtype=np.int64),
                      np.full(n_cells, _NIL, dtype=np.int64), np.empty((n, 5), dtype=np.int64),
                      np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64), np.empty(n + 1, dtype=np.int64))
    to, occupant, claimed = space.q_to, space.occ_now, space.occ_next
    for i in range(n):
        occupant[cells[i]] = i
    for i in range(n):
        if fixed[i]:
            to[i] = cells[i]
            claimed[cells[i]] = i
    rule = (nbr, pool, rows, free_cost, big, preferred, tie, heads, tpool, trows, tbig)
    for i0 in order:
        if to[i0] == _NIL:
            _pibt(i0, cells, space, rule)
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
