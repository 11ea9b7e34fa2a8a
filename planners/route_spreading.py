"""Space-utilisation optimisation: spread the robots' routes before PIBT runs.

PIBT sends every robot down its own shortest route, and at high density the
routes pile into the same aisles: robots queue, push each other back and
forth, and the sum of costs of LaCAM's first plan doubles. lacam3 (Okumura,
"Engineering LaCAM*", AAMAS 2024) fixes this with a cheap pass before the
search ("scatter"): each robot in turn gets a route that is at most
``margin`` steps longer than its shortest and meets as few of the other
robots' routes as it can, counting a meeting wherever two routes would take
one cell at one time step, swap two cells, or pass a robot already resting
at its goal. The pass repeats, in a new random order each time, while the
count of meetings drops (twice at least). PIBT then prefers, from a cell of
a robot's spread route, that route's next cell (``fleet.planners.lacam``'s
``guide``).

Each robot's search is an A* over cells, not over time (time is the depth:
routes never wait), with the meetings as the first key and the route's
length as the second, closed per cell: one pass costs about one sweep of the
ellipse of cells within ``margin`` of the shortest routes per robot.

The meeting counts live in flat arrays indexed by ``(t, cell)``: a count of
routes and the last robot enrolled there (an exact count of swaps would need
every robot, one is enough to steer by).

>>> from fleet.envs.maps import parse_map
>>> from fleet.planners.bfs import distance_table
>>> w = parse_map("....\\n....\\n")
>>> a, b = w.cell_id((0, 0)), w.cell_id((0, 3))
>>> keys, nxt = scatter(w.neighbors, [a, b], [b, a], distance_table(w, [b, a]), [0, 1])
>>> for i, (s, g) in enumerate([(a, b), (b, a)]):
...     print([w.cell(c) for c in spread_route(keys, nxt, w.n_cells, i, s, g)])
[(0, 0), (0, 1), (0, 2), (0, 3)]
[(0, 3), (0, 2), (1, 2), (1, 1), (0, 1), (0, 0)]

The second robot's route dips into the other row where the first one's
passes: two steps longer, and the two never meet.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numba
import numpy as np

from fleet.planners import heap, kernel_cache, xorshift
from fleet.planners.xorshift import draw, seeded

__all__ = ["guide_slot", "guided", "scatter", "spread_route"]

_NO = np.int64(-1)

#: The meeting counts take ``8 * (longest route + margin) * (cells + 2 robots)``
#: bytes; above this many entries (512 MB) ``scatter`` spreads nothing.
MAX_ENTRIES = 1 << 26


def scatter(
    neighbors: np.ndarray,
    starts: Sequence[int] | np.ndarray,
    goals: Sequence[int] | np.ndarray,
    dist_pool: np.ndarray,
    dist_rows: Sequence[int] | np.ndarray,
    margin: int = 10,
    deadline: float | None = None,
    seed: int = 0,
    max_passes: int = 8,
    weight: int = 3,
) -> tuple[np.ndarray, np.ndarray]:
    """Spread routes for every robot, as a hash table ``(keys, next_cells)``.

    Args:
        neighbors: ``(n_cells, 4)`` cell ids reached by each move, as
            ``Warehouse.neighbors`` (``n_cells``: a shelf; the cell itself:
            off the edge).
        starts, goals: one cell id per robot.
        dist_pool, dist_rows: ``dist_pool[dist_rows[i], c]`` robot ``i``'s
            steps from ``c`` to its goal (the dtype's maximum where none).
        margin: steps a spread route may add to the robot's shortest.
        deadline: a ``time.perf_counter()`` value; passes stop there (the
            last full pass is kept). ``None``: no limit.
        seed: the random order of the robots in each pass.
        max_passes: passes at most.
        weight: how many steps of detour one meeting is worth; 0 ranks
            routes by meetings first and length second, as lacam3 does.
            The default 3 gives as good a first plan as 0 in less time on
            ``bench/oneshot.py``'s largest instances.

    Returns:
        ``keys`` (int64, ``robot * n_cells + cell``, -1 for an empty slot)
        and ``next_cells`` (int32) of an open-addressing table whose size is
        a power of two: the spread route of ``robot`` goes from ``cell`` to
        ``next_cells[slot]``. Read it with ``spread_route`` or in
        ``fleet.planners.lacam``. Empty (every key -1) when the counts would take
        more than ``MAX_ENTRIES``.
    """
    nbrs = np.ascontiguousarray(neighbors, dtype=np.int32)
    s = np.ascontiguousarray(starts, dtype=np.int32)
    g = np.ascontiguousarray(goals, dtype=np.int32)
    pool = np.ascontiguousarray(dist_pool).view()
    pool.flags.writeable = False
    rows = np.ascontiguousarray(dist_rows, dtype=np.int32)
    stop = -1.0 if deadline is None else float(deadline)
    d = pool[rows, s]
    d = d[d != np.iinfo(pool.dtype).max]
    horizon = int(d.max(initial=0)) + int(margin) + 1
    if horizon * (nbrs.shape[0] + 2 * s.size) > MAX_ENTRIES:  # long routes on a big map: no spreading
        return np.full(16, -1, np.int64), np.full(16, -1, np.int32)
    return _scatter(nbrs, s, g, pool, rows, int(margin), stop, int(seed) & (2**63 - 1), int(max_passes), int(weight))


def spread_route(
    keys: np.ndarray, next_cells: np.ndarray, n_cells: int, robot: int, start: int, goal: int
) -> list[int]:
    """Robot ``robot``'s spread route from ``start`` to ``goal`` read back from ``scatter``'s table."""
    route = [int(start)]
    while route[-1] != goal:
        nxt = guided(keys, next_cells, np.int64(robot) * n_cells + route[-1])
        if nxt < 0:
            break
        route.append(int(nxt))
    return route


@numba.njit(cache=True)
def guide_slot(key, mask):
    """Home slot of ``key`` in a guide table (``scatter`` writes it, ``guided`` reads it)."""
    return (np.uint64(key) * np.uint64(0x9E3779B97F4A7C15) >> np.uint64(17)) & np.uint64(mask)


@numba.njit(cache=True)
def guided(keys, vals, key):
    """The spread route's next cell stored under ``key`` (``scatter``'s table); -1 if none."""
    mask = keys.shape[0] - 1
    s = guide_slot(key, mask)
    while keys[s] != -1:
        if keys[s] == key:
            return vals[s]
        s = (s + np.uint64(1)) & np.uint64(mask)
    return -1


@numba.njit(cache=True)
def _enter(entries, e, k0, k1, k2, v, g, p, m):
    """Write entry ``e`` of a search's frontier: its key in the heap (three
    columns), cell, steps so far, parent cell and meetings so far."""
    ekey, ev, eg, ep, em = entries
    ekey[e, 0], ekey[e, 1], ekey[e, 2] = k0, k1, k2
    ev[e], eg[e], ep[e], em[e] = v, g, p, m


@numba.njit(cache=True)
def _meetings(cnt, who, last, n_cells, horizon, v, u, t):
    """Meetings of a move ``v -> u`` from step ``t`` with the routes enrolled."""
    t2 = t + 1
    m = 0
    if t2 <= horizon:
        m += cnt[t2 * n_cells + u]
        j = who[t2 * n_cells + v]
        if j >= 0 and who[t * n_cells + u] == j:
            m += 1
    if last[u] >= 0 and t2 > last[u]:
        m += 1  # somebody rests at u from last[u] on
    return m


@numba.njit(cache=True)
def _enroll(route, length, i, sign, cnt, who, last, n_cells, horizon):
    """Add (``sign`` 1) or remove (-1) a route; the change in meetings."""
    change = 0
    if sign < 0:
        last[route[length]] = -1
    for t in range(length + 1):
        c = route[t]
        k = t * n_cells + c
        if sign < 0:
            cnt[k] -= 1
            if who[k] == i:
                who[k] = -1
        if t > 0:
            change += _meetings(cnt, who, last, n_cells, horizon, route[t - 1], c, t - 1)
        if sign > 0:
            cnt[k] += 1
            who[k] = i
    # others passing the goal after the robot rests there
    end = route[length]
    for t in range(length + 1, horizon + 1):
        change += cnt[t * n_cells + end]
    if sign > 0:
        last[end] = length
    return sign * change


@numba.njit(cache=True)
def _scatter(nb, starts, goals, pool, rows, margin, deadline, seed, max_passes, weight):
    n = starts.size
    n_cells = nb.shape[0]
    none = np.iinfo(pool.dtype).max
    horizon = 0
    for i in range(n):
        d = pool[rows[i], starts[i]]
        if d != none and d > horizon:
            horizon = np.int64(d)
    horizon += margin
    cnt = np.zeros((horizon + 1) * n_cells, np.int32)
    who = np.full((horizon + 1) * n_cells, -1, np.int32)
    last = np.full(n_cells, -1, np.int64)
    routes = np.empty((n, horizon + 1), np.int32)
    lengths = np.full(n, -1, np.int64)  # -1: no route
    kept = routes.copy()
    kept_len = lengths.copy()
    # A*'s work space: parents (-2 unseen), stamp of the cell's search.
    parent = np.empty(n_cells, np.int32)
    seen = np.full(n_cells, -1, np.int64)
    cap = 4 * n_cells + 8
    # the frontier's entries (a search closes a cell once, so it makes at most
    # four a cell): key, cell, steps so far, parent cell, meetings so far
    entries = (np.empty((cap, 3), np.float64), np.empty(cap, np.int32), np.empty(cap, np.int32),
               np.empty(cap, np.int32), np.empty(cap, np.int64))
    ekey, ev, eg, ep, em = entries
    frontier = np.empty(cap, np.int64)
    rng = seeded(seed)
    order = np.arange(n)
    total = 0
    best_total = np.int64(1) << 62
    stamp = 0
    passes = 0
    timed_out = False
    while passes < max_passes:
        for k in range(n - 1, 0, -1):  # a new random order (Fisher-Yates)
            j = np.int64(draw(rng) % np.uint64(k + 1))
            order[k], order[j] = order[j], order[k]
        for k in range(n):
            if (k & 255) == 0 and deadline >= 0.0:
                with numba.objmode(now="float64"):
                    now = time.perf_counter()
                if now > deadline:
                    timed_out = True
                    break
            i = order[k]
            r = rows[i]
            s, goal = starts[i], goals[i]
            if pool[r, s] == none:
                continue
            if lengths[i] >= 0:
                total += _enroll(routes[i], lengths[i], i, -1, cnt, who, last, n_cells, horizon)
            bound = np.int64(pool[r, s]) + margin
            stamp += 1
            _enter(entries, 0, 0.0, pool[r, s], s, s, 0, -1, 0)
            n_entries = 1
            size = heap.push(frontier, 0, 0, ekey)
            found = False
            while size > 0:
                e = heap.pop(frontier, size, ekey)
                size -= 1
                v, gv, p, col = ev[e], eg[e], ep[e], em[e]
                if seen[v] == stamp:
                    continue
                seen[v] = stamp
                parent[v] = p
                if v == goal:
                    found = True
                    break
                for a in range(4):
                    u = nb[v, a]
                    if u == n_cells or u == v or u == s or seen[u] == stamp:
                        continue
                    du = pool[r, u]
                    if du == none or du + gv + 1 > bound:
                        continue
                    m = col + _meetings(cnt, who, last, n_cells, horizon, v, u, gv)
                    if m > (1 << 21) - 1:
                        m = (1 << 21) - 1
                    f = np.int64(du) + gv + 1
                    # lexicographic (meetings, length), as lacam3, or their weighted sum;
                    # ties to the deeper cell (the rectangle of a grid's shortest routes is one plateau)
                    deep = (1 << 21) - 1 - (gv + 1)
                    if weight <= 0:
                        _enter(entries, n_entries, m, f, deep, u, gv + 1, v, m)
                    else:
                        _enter(entries, n_entries, f + weight * m, deep, 0.0, u, gv + 1, v, m)
                    size = heap.push(frontier, size, n_entries, ekey)
                    n_entries += 1
            if found:
                length = 0
                c = goal
                while c != s:
                    c = parent[c]
                    length += 1
                c = goal
                for t in range(length, -1, -1):
                    routes[i, t] = c
                    c = parent[c]
                lengths[i] = length
            if lengths[i] >= 0:
                total += _enroll(routes[i], lengths[i], i, 1, cnt, who, last, n_cells, horizon)
        if timed_out:
            break
        passes += 1
        improved = total < best_total
        if improved:
            best_total = total
            kept[:] = routes
            kept_len[:] = lengths
        if total == 0 or (passes >= 2 and not improved):
            break
    if passes == 0:  # not one full pass: the partial one is better than none
        kept[:] = routes
        kept_len[:] = lengths
    entries = 0
    for i in range(n):
        if kept_len[i] > 0:
            entries += kept_len[i]
    size = 16
    while size < 2 * entries + 16:
        size *= 2
    keys = np.full(size, _NO, np.int64)
    vals = np.full(size, -1, np.int32)
    mask = size - 1
    for i in range(n):
        for t in range(kept_len[i]):
            key = np.int64(i) * n_cells + kept[i, t]
            sl = guide_slot(key, mask)
            while keys[sl] != -1 and keys[sl] != key:
                sl = (sl + np.uint64(1)) & np.uint64(mask)
            keys[sl] = key  # a route never visits a cell twice (closed per cell)
            vals[sl] = kept[i, t + 1]
    return keys, vals


# The kernels above carry compiled copies of the heap's and the generator's: rebuild them when those change
# (numba issue 6845).
kernel_cache.refresh(__name__, globals(), [heap, xorshift])
