"""PIBT as LaCAM runs it: the swap technique, the spread routes, and one successor.

LaCAM (``fleet.planners.lacam``) asks PIBT for the configuration that follows
a node's under its low-level constraints (``successor``). PIBT's core is
``fleet.planners.pibt.pibt_for``; what LaCAM hands it is its own rule for a
robot's candidates (``SwapRule``), after lacam3 (Okumura, AAMAS 2024):

* every neighbour and the robot's own cell by cost-to-go, ties at random;
* from a cell of the robot's spread route (``fleet.planners.route_spreading``),
  that route's next cell first (space-utilisation optimisation);
* the swap technique (LaCAM*, Okumura, IJCAI 2023): two robots that must
  pass each other in a corridor first back up to the nearest branching cell
  and swap there, instead of pushing each other back and forth. The robot
  that makes way tries its candidates in reverse order, and once it has its
  cell, pulls its partner into the one it leaves (``settle``).
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np

from fleet.planners import kernel_cache, pibt, route_spreading, xorshift
from fleet.planners.pibt import pibt_for
from fleet.planners.route_spreading import guided
from fleet.planners.xorshift import uniform

__all__ = ["SwapRule", "settle", "successor", "swap_candidates"]

#: What LaCAM's PIBT reads besides its work space: ``partner[i]`` the robot
#: ``i`` makes way for (-1: none), the map's compact neighbours ``nb[c,
#: :deg[c]]``, the goals, the cost-to-go ``pool[rows[i], c]``, the random
#: state ``rng``, scratch ``key`` (five floats) and the spread routes
#: ``guide`` (``fleet.planners.route_spreading.scatter``'s table; empty: none).
SwapRule = namedtuple("SwapRule", ["partner", "nb", "deg", "goals", "pool", "rows", "rng", "key", "guide"])


@numba.njit(cache=True)
def _free_ways(v, prev, nb, deg, occ_now, goals):
    """Neighbours of ``v`` a robot arriving from ``prev`` could step to: not
    ``prev``, and not a dead end where a robot rests at its goal. Returns the
    count and one of them (the way on, when the count is 1)."""
    n = 0
    way = -1
    for k in range(deg[v]):
        u = nb[v, k]
        m = occ_now[u]
        if u == prev or (deg[u] == 1 and m >= 0 and goals[m] == u):
            continue
        n += 1
        way = u
    return n, way


@numba.njit(cache=True)
def _swap_required(pusher, puller, v_pusher, v_puller, nb, deg, occ_now, goals, pool, rows):
    """Must ``pusher`` (at ``v_pusher``, heading for ``v_puller``) and
    ``puller`` exchange places? Walk the corridor ahead while it brings the
    pusher closer to its goal: a branching cell means the puller can step
    aside there (no swap needed); a dead end or the corridor's end means
    they must swap if each wants the other's side."""
    rp, rq = rows[pusher], rows[puller]
    while pool[rp, v_puller] < pool[rp, v_pusher]:
        n, way = _free_ways(v_puller, v_pusher, nb, deg, occ_now, goals)
        if n >= 2:
            return False
        if n <= 0:
            break
        v_pusher, v_puller = v_puller, way
    return pool[rq, v_pusher] < pool[rq, v_puller] and (
        pool[rp, v_pusher] == 0 or pool[rp, v_puller] < pool[rp, v_pusher]
    )


@numba.njit(cache=True)
def _swap_possible(v_pusher, v_puller, nb, deg, occ_now, goals):
    """Is there a branching cell down the corridor from ``v_puller`` (away from
    ``v_pusher``) where the two robots could swap? Stops at a dead end, and
    after one lap of a ring corridor."""
    origin = v_pusher
    for _ in range(nb.shape[0] + 1):
        if v_puller == origin:
            return False
        n, way = _free_ways(v_puller, v_pusher, nb, deg, occ_now, goals)
        if n >= 2:
            return True
        if n <= 0:
            return False
        v_pusher, v_puller = v_puller, way
    return False


@numba.njit(cache=True)
def _swap_partner(i, q_from, q_to, cand, nb, deg, occ_now, goals, pool, rows):
    """The robot ``i`` should swap with (-1: none), after lacam3's PIBT: the
    robot in the cell ``i`` wants, or a neighbour that ``i``, once moved,
    would have to let through ("clear" in push-and-swap's sense)."""
    # ids as int64 throughout, so that numba compiles one version of each helper
    i = np.int64(i)
    v = np.int64(q_from[i])
    best = np.int64(cand[i, 0])
    j = np.int64(occ_now[best])
    if (
        j >= 0
        and j != i
        and q_to[j] < 0
        and _swap_required(i, j, v, np.int64(q_from[j]), nb, deg, occ_now, goals, pool, rows)
        and _swap_possible(np.int64(q_from[j]), v, nb, deg, occ_now, goals)
    ):
        return j
    if best != v:
        for k in range(deg[v]):
            m = np.int64(occ_now[nb[v, k]])
            if (
                m >= 0
                and best != q_from[m]
                and _swap_required(m, i, v, best, nb, deg, occ_now, goals, pool, rows)
                and _swap_possible(best, v, nb, deg, occ_now, goals)
            ):
                return m
    return -1


@numba.njit(cache=True, inline="always")
def swap_candidates(i, q_from, space, rule):
    """Robot ``i``'s cells to try, best first: its neighbours and its own cell
    by cost-to-go, ties broken at random; reversed when it must make way for a
    swap (it backs off first, then pulls its partner along)."""
    q_to, occ_now, _, cand, ncand, _, _ = space
    partner, nb, deg, goals, pool, rows, rng, key, guide = rule
    v = q_from[i]
    r = rows[i]
    k_n = deg[v] + 1
    for k in range(k_n):
        u = nb[v, k] if k < deg[v] else v
        cand[i, k] = u
        key[k] = float(pool[r, u]) + uniform(rng)
    if guide[0].size:  # the robot's spread route from here goes first
        w = guided(guide[0], guide[1], np.int64(i) * nb.shape[0] + v)
        for k in range(k_n):
            if cand[i, k] == w:
                key[k] = -1.0
    for a in range(1, k_n):  # insertion sort of at most five
        u, x = cand[i, a], key[a]
        b = a - 1
        while b >= 0 and key[b] > x:
            cand[i, b + 1], key[b + 1] = cand[i, b], key[b]
            b -= 1
        cand[i, b + 1], key[b + 1] = u, x
    ncand[i] = k_n
    partner[i] = _swap_partner(i, q_from, q_to, cand, nb, deg, occ_now, goals, pool, rows)
    if partner[i] >= 0:
        for a in range(k_n // 2):
            cand[i, a], cand[i, k_n - 1 - a] = cand[i, k_n - 1 - a], cand[i, a]


@numba.njit(cache=True, inline="always")
def settle(i, q_from, space, rule):
    """``i`` got its first choice: if it was making way for a swap, pull the
    partner into the cell it leaves."""
    q_to, occ_next, kpos = space.q_to, space.occ_next, space.kpos
    s = rule.partner[i]
    if kpos[i] == 0 and s >= 0 and q_to[s] < 0 and occ_next[q_from[i]] < 0:
        occ_next[q_from[i]] = s
        q_to[s] = q_from[i]


_pibt = pibt_for(swap_candidates, settle)


@numba.njit(cache=True)
def _swaps(i, v, q_from, q_to, occ_now):
    """Robot ``i`` going to ``v`` would exchange cells with the robot there."""
    j = occ_now[v]
    return j >= 0 and j != i and q_to[j] == q_from[i]


@numba.njit(cache=True)
def successor(q_from, order, tree, low, space, rule):
    """PIBT's successor of the configuration ``q_from`` (robots in priority
    ``order``) under the constraints of low-level node ``low`` of ``tree``
    (``(parent, who, where)``: "robot ``who[x]`` goes to cell ``where[x]``",
    chained to the parent's), into ``space.q_to``; False if the constraints
    clash or PIBT fails."""
    l_parent, l_who, l_where = tree
    q_to, occ_now, occ_next = space.q_to, space.occ_now, space.occ_next
    n = q_from.size
    for i in range(n):
        occ_now[q_from[i]] = i
        q_to[i] = -1
    ok = True
    x = low
    while x >= 0 and l_who[x] >= 0:
        i, v = l_who[x], l_where[x]
        if occ_next[v] >= 0 or _swaps(i, v, q_from, q_to, occ_now):
            ok = False
            break
        occ_next[v] = i
        q_to[i] = v
        x = l_parent[x]
    if ok:
        for k in range(n):
            i = order[k]
            if q_to[i] < 0 and not _pibt(i, q_from, space, rule):
                ok = False
                break
    if ok:
        # PIBT cannot produce a conflict; checked anyway, for O(n), so that a
        # configuration with one is never returned. Every cell taken has one
        # owner in occ_next, so two robots with one cell show as a mismatch.
        for i in range(n):
            v = q_to[i]
            if v < 0 or occ_next[v] != i or _swaps(i, v, q_from, q_to, occ_now):
                ok = False
                break
    for i in range(n):
        occ_now[q_from[i]] = -1
        if q_to[i] >= 0:
            occ_next[q_to[i]] = -1
    return ok


# The kernels above carry compiled copies of PIBT's core and the helpers they call (numba issue 6845).
kernel_cache.refresh(__name__, globals(), [pibt, route_spreading, xorshift])
