"""One robot's path against soft constraints: collisions cost, they do not forbid (MAPF-LNS2, Li et al. 2022).

When prioritised planning finds a robot no path against the robots planned
before it, MAPF-LNS2 does not give up on the plan: it plans that robot again
with the others' paths as *soft* constraints, a collision costing instead of
being forbidden, and repairs the collisions that are left. This module is
that search: space-time A* over ``(cell, time step)`` (MAPF-LNS2's
``SpaceTimeAStar`` with a constraint table that counts conflicts), compiled
with numba, against the reservation table of ``fleet.planners.intervals``.

* A step that enters a cell another robot ``j`` holds at that time, or
  swaps with ``j`` on an edge, costs ``penalty * weight[j]`` on top of the
  step itself; parking at the goal costs ``penalty * weight[j]`` for every
  robot ``j`` that holds the goal at some time after the arrival.
* ``f = g + inflate * h`` with ``g`` the arrival time plus the penalties:
  a detour of fewer than ``penalty`` steps is preferred to a collision, so
  the search stays about as cheap as a plain one, and a robot that others
  have often had to make way for (a larger ``weight``) is hit last.
* ``victims`` lists the robots a path collides with: lift them off the
  table, and the path is free against what is left.

Scratch arrays live in a ``SoftSpace`` stamped with a search number, so
nothing is cleared between searches; the kernel asks for more room (status
``GROW``) rather than overflow.
"""

from __future__ import annotations

import numba
import numpy as np

from fleet.planners import heap, intervals, kernel_cache, sipp
from fleet.planners.intervals import occupant, swap_free
from fleet.planners.sipp import Scratch, hash_shift, hash_slot

__all__ = ["FOUND", "GROW", "NO_PATH", "SoftSpace", "soft_path", "victims"]

FOUND, NO_PATH, GROW = 0, 1, 2


class SoftSpace(Scratch):
    """The search's scratch arrays (``fleet.planners.sipp.Scratch``); the hash
    key of a state is ``t * n_cells + cell``."""

    def __init__(self, nodes: int = 1 << 15) -> None:
        super().__init__(nodes)

    def _nodes(self, nodes: int) -> tuple[np.ndarray, ...]:
        return (
            np.zeros(nodes, dtype=np.int32),  # node cell
            np.zeros(nodes, dtype=np.int32),  # node time step
            np.zeros(nodes, dtype=np.float64),  # node penalty so far
            np.zeros(nodes, dtype=np.int32),  # node parent
            np.zeros(nodes, dtype=np.uint8),  # node closed
            np.zeros(nodes, dtype=np.uint8),  # node is an end: parked at the goal, its penalty counted
            np.zeros((4 * nodes, 3), dtype=np.float64),  # entry key: f, later time first, tie
            np.zeros(4 * nodes, dtype=np.float64),  # entry penalty
            np.zeros(4 * nodes, dtype=np.int32),  # entry node
            np.zeros(4 * nodes, dtype=np.int32),  # heap of entries
            np.zeros(1, dtype=np.int64),  # tally over all searches: expansions
        )

    @property
    def expansions(self) -> int:
        """States expanded by every search so far."""
        return int(self.work[-1][0])


@numba.njit(cache=True)
def _park_cost(view, goal, t, weight, penalty):
    """The penalty of staying at ``goal`` for ever from ``t``: every robot that holds it later."""
    off, cnt, hi, who = view[0][goal], view[1][goal], view[4], view[5]
    cost = 0.0
    for k in range(cnt):
        if hi[off + k] > t:
            cost += penalty * weight[who[off + k]]
    return cost


@numba.njit(cache=True)
def _step_cost(view, u, v, t, weight, penalty):
    """The penalty of the move ``u -> v`` from ``t`` to ``t + 1`` (a wait when ``u == v``)."""
    cost = 0.0
    j = occupant(view, v, t + 1)
    if j >= 0:
        cost += penalty * weight[j]
    if u != v and not swap_free(view, u, v, t):
        cost += penalty * weight[occupant(view, v, t)]
    return cost


@numba.njit(cache=True)
def _push(key_row, pen, node, work, counts):
    """Add an entry for ``node``; False when the entries are full."""
    ekey, epen, enode, frontier = work[10], work[11], work[12], work[13]
    e = counts[1]
    if e >= epen.shape[0]:
        return False
    counts[1] += 1
    ekey[e, 0], ekey[e, 1], ekey[e, 2] = key_row[0], key_row[1], key_row[2]
    epen[e], enode[e] = pen, node
    counts[2] = heap.push(frontier, counts[2], e, ekey)
    return True


@numba.njit(cache=True)
def soft_path(view, nb, deg, start, goal, h_pool, h_row, weight, penalty, inflate, tie, horizon, max_expansions,
              work):
    """The cheapest path found from ``start`` (time 0) to ``goal`` (held from
    arrival on), collisions with the robots of ``view`` allowed at a cost
    (see the module docstring).

    Args:
        view: a ``fleet.planners.intervals.IntervalTable`` view.
        nb, deg: ``nb[c, :deg[c]]`` the cells one move from ``c``.
        h_pool, h_row: ``h_pool[h_row, c]`` the steps from ``c`` to ``goal``
            (the dtype's maximum where there is none).
        weight: per robot of the table, what a collision with it costs, in
            units of ``penalty``.
        penalty: time steps one collision is worth.
        inflate: weight of the heuristic (1.0: exact).
        tie: one random number per cell for tie-breaking.
        horizon: no step later than this (the path ends at the goal by then).
        max_expansions: states expanded before giving up.
        work: ``SoftSpace.work``.

    Returns:
        ``(status, path)``: ``FOUND`` and the cell ids from time 0 to the
        arrival; ``NO_PATH`` (none within ``horizon`` and ``max_expansions``);
        ``GROW`` (the scratch arrays are too small: grow and search again).
    """
    hkey, hval, hstamp, stamps, ncell, nt, npen, npar, nclosed, nend, ekey, epen, enode, frontier, tally = work
    empty = np.zeros(0, dtype=np.int32)
    n_cells = nb.shape[0]
    none = np.iinfo(h_pool.dtype).max
    if h_pool[h_row, start] == none:
        return NO_PATH, empty
    stamps[0] += 1
    mask = hkey.shape[0] - 1
    shift = hash_shift(hkey.shape[0])
    row = np.zeros(3, dtype=np.float64)
    ncell[0], nt[0], npen[0], npar[0], nclosed[0], nend[0] = start, 0, 0.0, -1, 0, 0
    s = hash_slot(np.int64(start), shift, mask)
    hkey[s], hval[s], hstamp[s] = start, 0, stamps[0]
    counts = np.array([1, 0, 0], dtype=np.int64)  # nodes, entries, heap size
    row[0], row[1], row[2] = inflate * h_pool[h_row, start], 0.0, tie[start]
    _push(row, 0.0, 0, work, counts)
    expansions = 0
    while counts[2] > 0:
        e = heap.pop(frontier, counts[2], ekey)
        counts[2] -= 1
        node = enode[e]
        if nclosed[node] or epen[e] != npen[node]:
            continue  # a stale entry
        u, t = ncell[node], nt[node]
        if nend[node]:
            path = np.empty(t + 1, dtype=np.int32)
            cur = npar[node]
            while cur >= 0:
                path[nt[cur]] = ncell[cur]
                cur = npar[cur]
            return FOUND, path
        nclosed[node] = 1
        expansions += 1
        tally[0] += 1
        if expansions > max_expansions:
            return NO_PATH, empty
        if u == goal:  # an end node: parked here for ever from t
            if counts[0] >= ncell.shape[0]:
                return GROW, empty
            m = counts[0]
            counts[0] += 1
            pen = npen[node] + _park_cost(view, goal, t, weight, penalty)
            ncell[m], nt[m], npen[m], npar[m], nclosed[m], nend[m] = u, t, pen, node, 0, 1
            row[0], row[1], row[2] = t + pen, -t, tie[u]
            if not _push(row, pen, m, work, counts):
                return GROW, empty
        if t >= horizon:
            continue
        for k in range(-1, deg[u]):
            v = u if k < 0 else nb[u, k]
            hv = h_pool[h_row, v]
            if hv == none:
                continue
            pen = npen[node] + _step_cost(view, u, v, t, weight, penalty)
            key = np.int64(t + 1) * n_cells + v
            s = hash_slot(key, shift, mask)
            while hstamp[s] == stamps[0] and hkey[s] != key:
                s = (s + 1) & mask
            if hstamp[s] == stamps[0]:
                m = hval[s]
                if nclosed[m] or pen >= npen[m]:
                    continue
            else:
                if counts[0] >= ncell.shape[0]:
                    return GROW, empty
                m = counts[0]
                counts[0] += 1
                hkey[s], hval[s], hstamp[s] = key, m, stamps[0]
                ncell[m], nt[m], nclosed[m], nend[m] = v, t + 1, 0, 0
            npen[m], npar[m] = pen, node
            row[0], row[1], row[2] = t + 1 + pen + inflate * hv, -(t + 1), tie[v]
            if not _push(row, pen, m, work, counts):
                return GROW, empty
    return NO_PATH, empty


@numba.njit(cache=True)
def _add_once(out, m, j):
    """Append robot ``j`` to ``out[:m]`` unless it is there (or -1); returns the new count."""
    if j < 0:
        return m
    for q in range(m):
        if out[q] == j:
            return m
    out[m] = j
    return m + 1


@numba.njit(cache=True)
def victims(view, path):
    """The robots of ``view`` that ``path`` (from time 0, parked at its last
    cell for ever) collides with, each once, in the order met."""
    goal, end = path[-1], path.shape[0] - 1
    off, cnt, hi, who = view[0][goal], view[1][goal], view[4], view[5]
    out = np.empty(2 * path.shape[0] + cnt, dtype=np.int64)
    m = 0
    for t in range(end):
        u, v = path[t], path[t + 1]
        m = _add_once(out, m, occupant(view, v, t + 1))
        if u != v and not swap_free(view, u, v, t):
            m = _add_once(out, m, occupant(view, v, t))
    for k in range(cnt):
        if hi[off + k] > end:
            m = _add_once(out, m, who[off + k])
    return out[:m]


# The kernels above carry compiled copies of the accessors, the heap and SIPP's hashing (numba issue 6845).
kernel_cache.refresh(__name__, globals(), [heap, intervals, sipp])
