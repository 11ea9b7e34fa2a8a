"""Windowed LNS over EPIBT's operations (MAPF-LNS, Li et al. 2021; WPPL, Jiang et al. 2024).

For as long as a step's budget lasts (a wall-clock budget, or a count of
neighbourhoods for reproducible runs), windowed LNS improves the plan
EPIBT made (``fleet.planners.epibt``): take a neighbourhood of robots (a
robot behind its best operation and the robots round it), drop their
operations, choose again for them one at a time in a random order against
everybody else (prioritised planning over the window, exact for each robot:
every operation is tried), and keep the change if the fleet's windowed cost
went down.

The LNS works in bands of rows at once, a thread each (numba's ``prange``),
the bands ``depth`` rows clear of the lines between them, so no thread
reads what another writes and the plan does not depend on their timing
(``python bench/anytime.py --lns-rate`` measures what the threads gain).
Each band draws from its own generator (``fleet.planners.xorshift``).
"""

from __future__ import annotations

import numba
import numpy as np

from fleet.planners import epibt, kernel_cache, xorshift
from fleet.planners.epibt import BIG, candidates, free, lift, op_cost, place, trace
from fleet.planners.xorshift import next_state

__all__ = ["best_costs", "lns", "lns_bands"]


@numba.njit(cache=True)
def lns(iterations, seed, size, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count,
         free_cost, guide, penalty, fixed, occ, op_of, plan, cost_of, best_of, stats, lo, hi):
    """``iterations`` neighbourhoods of windowed LNS over the robots whose
    cell ids are in ``[lo, hi)`` (a band of rows: ids run row by row), each
    of at most ``size`` robots: a seed robot whose operation costs more than
    its best one (``best_of``) and the robots nearest to it. ``stats`` +=
    [neighbourhoods tried, kept, cost saved]. Returns the generator's state."""
    n = cells.shape[0]
    n_cells = nbr.shape[0]
    depth = dirs.shape[2]
    m_max = dirs.shape[1]
    s = np.uint64(seed) | np.uint64(1)
    members = np.empty(size, dtype=np.int64)
    old_ops = np.empty(size, dtype=np.int64)
    old_cost = np.empty(size, dtype=np.float64)
    old_plan = np.empty((size, depth + 1), dtype=np.int64)
    new_ops = np.empty(size, dtype=np.int64)
    new_cost = np.empty(size, dtype=np.float64)
    new_plan = np.empty((size, depth + 1), dtype=np.int64)
    decided = np.ones(n, dtype=np.bool_)
    ops = np.empty(m_max, dtype=np.int64)
    costs = np.empty(m_max, dtype=np.float64)
    paths = np.empty((m_max, depth + 1), dtype=np.int64)
    no_tie = np.zeros(n_cells + 1, dtype=np.float64)
    no_prefer = np.full(n, -1, dtype=np.int64)
    queue = np.empty(n_cells, dtype=np.int64)
    seen = np.zeros(n_cells, dtype=np.int64)  # BFS marks, by iteration
    for it in range(iterations):
        # A seed robot behind its best operation, in this band (an iteration
        # that draws none in 32 tries makes no neighbourhood).
        a = -1
        for _ in range(32):
            s = next_state(s)
            r = np.int64(s % np.uint64(n))
            if not fixed[r] and lo <= cells[r] < hi and cost_of[r] > best_of[r]:
                a = r
                break
        if a < 0:
            continue
        stats[0] += 1
        # The neighbourhood: robots nearest to it (a breadth-first search over
        # the map from its cell), up to ``size``, all in the band.
        m = 0
        head, tail = 0, 1
        queue[0] = cells[a]
        seen[cells[a]] = it + 1
        while head < tail and m < size and head < 8 * size:
            c = queue[head]
            head += 1
            j = occ[0, c]
            if j >= 0 and not fixed[j] and lo <= cells[j] < hi:
                members[m] = j
                m += 1
            for d in range(4):
                v = nbr[c, d]
                if v < n_cells and seen[v] != it + 1:
                    seen[v] = it + 1
                    queue[tail] = v
                    tail += 1
        before = 0.0
        for q in range(m):
            j = members[q]
            old_ops[q] = op_of[j]
            old_cost[q] = cost_of[j]
            old_plan[q] = plan[j]
            before += cost_of[j]
            lift(j, plan[j], occ)
            decided[j] = False
        # Prioritised planning over the window, in a random order.
        for q in range(m - 1, 0, -1):
            s = next_state(s)
            r = np.int64(s % np.uint64(q + 1))
            members[q], members[r] = members[r], members[q]
            old_ops[q], old_ops[r] = old_ops[r], old_ops[q]
            old_cost[q], old_cost[r] = old_cost[r], old_cost[q]
            for k in range(depth + 1):
                old_plan[q, k], old_plan[r, k] = old_plan[r, k], old_plan[q, k]
        after = 0.0
        ok = True
        for q in range(m):
            j = members[q]
            k_ops = candidates(j, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count,
                                free_cost, guide, penalty, no_tie, no_prefer, ops, costs, paths)
            got = -1
            for p in range(k_ops):
                if free(j, paths[p], occ, decided):
                    got = p
                    break
            if got < 0:
                ok = False
                for p in range(q):
                    lift(members[p], new_plan[p], occ)
                break
            new_ops[q] = ops[got]
            new_cost[q] = costs[got]
            new_plan[q] = paths[got]
            place(j, paths[got], occ)
            decided[j] = True
            after += costs[got]
        if ok and after < before - 1e-9:
            stats[1] += 1
            stats[2] += before - after
            for q in range(m):
                j = members[q]
                op_of[j] = new_ops[q]
                cost_of[j] = new_cost[q]
                plan[j] = new_plan[q]
        else:
            if ok:
                for q in range(m):
                    lift(members[q], new_plan[q], occ)
            for q in range(m):
                j = members[q]
                place(j, old_plan[q], occ)
                op_of[j] = old_ops[q]
                cost_of[j] = old_cost[q]
                plan[j] = old_plan[q]
        for q in range(m):
            j = members[q]
            decided[j] = True
    return s


@numba.njit(cache=True, parallel=True)
def lns_bands(iterations, seeds, size, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count,
               free_cost, guide, penalty, fixed, occ, op_of, plan, cost_of, best_of, stats, los, his):
    """``lns`` in every band ``[los[b], his[b])`` at once, one thread a band,
    ``iterations`` neighbourhoods each, generator ``seeds[b]`` and
    ``stats[b]`` its own. The bands must be far enough apart that no
    operation of a robot in one reaches a cell an operation of a robot in
    another can (``fleet.planners.operations.OperationScheduler``'s bands): then no thread reads what
    another writes, and the result does not depend on their timing."""
    for b in numba.prange(los.shape[0]):
        seeds[b] = lns(iterations, seeds[b], size, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads,
                        count, free_cost, guide, penalty, fixed, occ, op_of, plan, cost_of, best_of, stats[b],
                        los[b], his[b])


@numba.njit(cache=True)
def best_costs(cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count, free_cost, guide, penalty,
                fixed, out):
    """Each robot's cheapest operation's cost, as if it were alone."""
    depth = dirs.shape[2]
    path = np.empty(depth + 1, dtype=np.int64)
    for i in range(cells.shape[0]):
        best = float(BIG)
        if not fixed[i]:
            for o in range(count[heads[i]]):
                if trace(i, o, cells, heads, nbr, dirs, opheads, path):
                    best = min(best, op_cost(i, o, path, goals, rows, pool, big, n_heads, heads, opheads, dirs,
                                              free_cost, guide, penalty))
        out[i] = best


# The kernels above carry compiled copies of EPIBT's and the generator's (numba issue 6845).
kernel_cache.refresh(__name__, globals(), [epibt, xorshift])
