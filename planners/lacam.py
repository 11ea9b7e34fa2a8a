"""LaCAM: a complete search over joint configurations (Okumura, AAAI 2023).

The scheduler's fallback for one-shot instances that prioritised planning
cannot solve (two robots meeting head-on in a corridor whose only siding lies
between them, a maze of one-cell corridors). The high level is a depth-first
search over joint configurations that never creates one twice; PIBT proposes
each successor. Under every high-level node a low-level breadth-first tree of
constraints ("robot i goes to cell v", one robot deeper per level) makes PIBT
propose a different successor each time the node is visited again, so that in
the end every successor configuration is tried: the search finds a plan
whenever one exists (given time) and raises ``NoSolution`` once every
configuration reachable from the start has been explored.

What makes the first solution come early and reasonably cheap, after lacam3
(Okumura, AAMAS 2024) run with ``--no-star``:

* PIBT with the swap technique (LaCAM*, Okumura, IJCAI 2023): two robots that
  must pass each other in a corridor first back up to the nearest branching
  cell and swap there, instead of pushing each other back and forth;
* dynamic priorities, as in PIBT: a robot away from its goal gains one per
  step, one at its goal drops back to its initial share;
* parent rewriting (LaCAM*): when a successor is a known configuration, the
  explored graph gets the edge and every node's parent becomes the cheapest
  known predecessor (cost: robots not resting at their goals), so that the
  plan read back from the goal skips the search's detours.

After the first solution the search goes on as LaCAM* for an amount of work
(``refine``), up to a clock time (``refine_deadline``), or until a flag is
raised (``stop``, which a Ctrl-C handler can set): the scheduler gives it a
small, fixed amount when it must answer at once (on small instances enough
to reach the optimum in LaCAM*'s cost) and the time it has to improve
otherwise. Refinement also stops before its node arrays, the old ones and
the new while they grow, would outgrow ``REFINE_BYTES``; should memory run out
all the same while it refines, the first solution is handed back.

Everything runs in numba over flat arrays: configurations are rows of one
int32 array, explored ones are found through an open-addressing hash table,
the low-level trees live in shared arrays, PIBT's recursion is an explicit
stack. Distances come as a pool of rows shared by robots with one goal (the
contract of the route tables, ``QTable.rows``).

>>> from fleet.envs.maps import parse_map
>>> from fleet.planners.bfs import distance_table
>>> w = parse_map(".........\\n@@@@.@@@@\\n")  # a corridor with one siding
>>> a, b = w.cell_id((0, 0)), w.cell_id((0, 8))
>>> configs = lacam(w.neighbors, [a, b], [b, a], distance_table(w, [b, a]), [0, 1])
>>> configs[0].tolist() == [a, b], configs[-1].tolist() == [b, a]
(True, True)
>>> sorted({w.cell(int(c)) for c in configs.ravel()} - {(0, col) for col in range(9)})  # off the corridor
[(1, 4)]

One robot ducks into the siding to let the other pass. Without a siding there
is no plan:

>>> line = parse_map("....")
>>> lacam(line.neighbors, [0, 3], [3, 0], distance_table(line, [3, 0]), [0, 1])
Traceback (most recent call last):
...
fleet.planners.lacam.NoSolution: no plan exists: all 6 reachable configurations explored
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numba
import numpy as np

from fleet.envs.errors import FleetError
from fleet.planners import kernel_cache, lacam_graph, lacam_pibt, pibt, route_spreading, xorshift
from fleet.planners.lacam_graph import backtrack, config_hash, edge_cost, find, grown, insert, rewrite
from fleet.planners.lacam_pibt import SwapRule, successor
from fleet.planners.pibt import PibtSpace
from fleet.planners.xorshift import draw, seeded, uniform

__all__ = ["LaCAMError", "NoSolution", "lacam"]


class LaCAMError(FleetError, ValueError):
    """Bad input to ``lacam`` (names the value and the robot)."""


class NoSolution(FleetError):
    """LaCAM explored every reachable configuration: no plan exists."""


_SOLVED, _EXHAUSTED, _TIMEOUT = 0, 1, 2
_CHECK_WORK = 1 << 16  # robot-steps of work between two looks at the clock
_NO_GUIDE = (np.full(0, -1, np.int64), np.full(0, -1, np.int32))
_H_CAP = 1 << 31  # "no route" counts this much in LaCAM*'s heuristic (keeps int64 sums exact)
#: LaCAM* stops refining before its nodes (16 bytes per robot each) would take more than this.
REFINE_BYTES = 1 << 31
_ON_FIRST: list[Callable[[np.ndarray], None] | None] = [None]  # lacam's on_first while it runs


def _first_found(configs: np.ndarray) -> None:
    """The search's one call back into Python: its first solution, before LaCAM* refines it."""
    if _ON_FIRST[0] is not None:
        _ON_FIRST[0](configs)


def lacam(
    neighbors: np.ndarray,
    starts: Sequence[int] | np.ndarray,
    goals: Sequence[int] | np.ndarray,
    dist_pool: np.ndarray,
    dist_rows: Sequence[int] | np.ndarray,
    deadline: float | None = None,
    seed: int = 0,
    refine: int = 1 << 16,
    guide: tuple[np.ndarray, np.ndarray] | None = None,
    refine_deadline: float | None = None,
    stop: np.ndarray | None = None,
    on_first: Callable[[np.ndarray], None] | None = None,
) -> np.ndarray | None:
    """Joint configurations from ``starts`` to ``goals``, one row per time step.

    Args:
        neighbors: ``(n_cells, 4)`` int cell ids reached by each move, as
            ``Warehouse.neighbors``: ``n_cells`` for a shelf, the cell itself
            off the map's edge (both mean "no move that way").
        starts, goals: one cell id per robot, all distinct.
        dist_pool: 2-D integer array (any integer dtype), ``dist_pool[r, c]``
            a cost-to-go from cell ``c`` (0 at the goal), the dtype's maximum
            where there is none. It guides PIBT and bounds LaCAM*: any values
            keep the search complete; refined plans are optimal only if they
            are true distances (or lower bounds).
        dist_rows: robot ``i``'s row of ``dist_pool``.
        deadline: a ``time.perf_counter()`` value after which to give up;
            ``None``: search until solved or exhausted. The clock is read
            every 65,536 robot-steps (milliseconds), so a plan found within
            that much work comes back even past the deadline.
        seed: seeds the low-level candidate order and PIBT's tie-breaking;
            one seed gives one plan.
        refine: work to spend after the first solution, in robot-steps (one
            robot's turn in PIBT), continuing as
            LaCAM* (Okumura, IJCAI 2023) towards a cheaper plan; it stops
            early when the plan is proven optimal in LaCAM*'s cost (the sum
            over steps of the robots not resting at their goals) and at the
            deadline. 0 returns the first solution, as lacam3 --no-star does.
        guide: spread routes from ``fleet.planners.route_spreading.scatter``: from a cell of
            its spread route a robot tries that route's next cell first
            (lacam3's space-utilisation optimisation). ``None``: none.
        refine_deadline: a ``time.perf_counter()`` value at which refinement
            stops (``deadline`` still rules); ``None``: ``refine`` alone.
        stop: a one-element array read with the clock: once it is non-zero
            the search hands back the best plan so far (``None`` before the
            first). A signal handler may set it: Python runs handlers when
            the search looks at the clock.
        on_first: called with the first solution's configurations when
            LaCAM* is to refine it (``refine`` > 0), to report it at once.

    Returns:
        ``(T + 1, n_robots)`` int32 array of cell ids, row 0 ``starts`` and
        row T ``goals``, with no two robots in one cell and no two exchanging
        cells between rows; ``None`` if ``deadline`` passed (or ``stop``
        was raised) first.

    Raises:
        NoSolution: every configuration reachable from ``starts`` explored (or
            a goal in another part of the map than its robot's start).
        LaCAMError: malformed input (shapes, ids, repeated starts or goals, a
            goal whose cost-to-go is not 0).
    """
    nbrs, s, g, pool, rows = _checked(neighbors, starts, goals, dist_pool, dist_rows)
    if isinstance(refine, bool) or not isinstance(refine, (int, np.integer)) or refine < 0:
        raise LaCAMError(f"refine must be a non-negative integer (robot-steps), got {refine!r}")
    nb, deg = _compact(nbrs)
    labels = _components(nb, deg)
    apart = np.flatnonzero(labels[s] != labels[g])
    if apart.size:
        i = int(apart[0])
        raise NoSolution(f"no plan exists: robot {i}'s goal {int(g[i])} is cut off from its start {int(s[i])}")
    first: list[np.ndarray] = []

    def keep_first(configs: np.ndarray) -> None:
        first.append(configs)  # backtrack's own array: nothing writes to it after
        if on_first is not None:
            on_first(configs)

    _ON_FIRST[0] = keep_first
    try:
        status, configs, explored = _search(
            nb, deg, s, g, pool, rows, -1.0 if deadline is None else float(deadline), int(seed) & (2**63 - 1),
            refine, _NO_GUIDE if guide is None else (np.asarray(guide[0], np.int64), np.asarray(guide[1], np.int32)),
            -1.0 if refine_deadline is None else float(refine_deadline),
            np.zeros(1, np.int8) if stop is None else stop, REFINE_BYTES,
        )
    except MemoryError:
        if not first:
            raise
        return first[0]  # refinement outgrew the memory there is: the first solution stands
    finally:
        _ON_FIRST[0] = None
    if status == _SOLVED:
        return configs
    if status == _EXHAUSTED:
        raise NoSolution(f"no plan exists: all {explored} reachable configurations explored")
    return None


def _checked(neighbors, starts, goals, dist_pool, dist_rows):
    """The inputs as contiguous arrays of the kernel's types; ``LaCAMError`` otherwise."""
    nbrs = np.asarray(neighbors)
    if nbrs.ndim != 2 or nbrs.shape[1] != 4 or nbrs.shape[0] == 0 or not np.issubdtype(nbrs.dtype, np.integer):
        raise LaCAMError(f"neighbors must be an (n_cells, 4) integer array, got shape {nbrs.shape} {nbrs.dtype}")
    n_cells = nbrs.shape[0]
    if nbrs.min() < 0 or nbrs.max() > n_cells:
        raise LaCAMError(f"neighbors holds ids outside 0..{n_cells} (n_cells is the shelf sentinel)")
    nbrs = np.ascontiguousarray(nbrs, dtype=np.int32)
    ids = {}
    for what, given in (("starts", starts), ("goals", goals)):
        arr = np.asarray(given)
        if arr.ndim != 1 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
            raise LaCAMError(f"{what} must be a non-empty 1-D sequence of cell ids, got {given!r}")
        bad = np.flatnonzero((arr < 0) | (arr >= n_cells))
        if bad.size:
            raise LaCAMError(f"{what}[{int(bad[0])}] = {int(arr[bad[0]])} is not a cell id (0..{n_cells - 1})")
        order = np.argsort(arr, kind="stable")
        dup = np.flatnonzero(arr[order][1:] == arr[order][:-1])
        if dup.size:
            i, j = sorted((int(order[dup[0]]), int(order[dup[0] + 1])))
            raise LaCAMError(f"robots {i} and {j} have the same {what[:-1]} {int(arr[i])}")
        ids[what] = arr.astype(np.int32)
    s, g = ids["starts"], ids["goals"]
    if s.size != g.size:
        raise LaCAMError(f"{s.size} starts but {g.size} goals")
    pool = np.asarray(dist_pool)
    if pool.ndim != 2 or pool.shape[1] < n_cells or not np.issubdtype(pool.dtype, np.integer):
        raise LaCAMError(
            f"dist_pool must be a 2-D integer array with >= {n_cells} columns, got {pool.shape} {pool.dtype}"
        )
    pool = np.ascontiguousarray(pool).view()
    pool.flags.writeable = False  # one compiled kernel for read-only tables and writable ones
    rows = np.asarray(dist_rows)
    if rows.shape != s.shape or not np.issubdtype(rows.dtype, np.integer):
        raise LaCAMError(f"dist_rows must hold one integer row per robot ({s.size}), got shape {rows.shape}")
    bad = np.flatnonzero((rows < 0) | (rows >= pool.shape[0]))
    if bad.size:
        i = int(bad[0])
        raise LaCAMError(f"dist_rows[{i}] = {int(rows[i])} is not a row of dist_pool (0..{pool.shape[0] - 1})")
    rows = rows.astype(np.int32)
    at_goal = pool[rows, g]
    bad = np.flatnonzero(at_goal != 0)
    if bad.size:
        i = int(bad[0])
        raise LaCAMError(f"robot {i}: dist_pool[{int(rows[i])}, goal {int(g[i])}] is {at_goal[i]}, expected 0")
    return nbrs, s, g, pool, rows


# ------------------------------------------------------------------ graph
@numba.njit(cache=True)
def _compact(nbrs):
    """Each cell's distinct real neighbours, first ``deg[c]`` entries of ``nb[c]``."""
    n_cells = nbrs.shape[0]
    nb = np.full((n_cells, 4), -1, np.int32)
    deg = np.zeros(n_cells, np.int32)
    for c in range(n_cells):
        for a in range(4):
            u = nbrs[c, a]
            if u == n_cells or u == c:
                continue
            seen = False
            for k in range(deg[c]):
                seen |= nb[c, k] == u
            if not seen:
                nb[c, deg[c]] = u
                deg[c] += 1
    return nb, deg


@numba.njit(cache=True)
def _components(nb, deg):
    """Connected-component label of every cell (moves are symmetric on grids)."""
    n_cells = nb.shape[0]
    label = np.full(n_cells, -1, np.int32)
    queue = np.empty(n_cells, np.int32)
    k = 0
    for c0 in range(n_cells):
        if label[c0] >= 0:
            continue
        label[c0] = k
        head, tail = 0, 1
        queue[0] = c0
        while head < tail:
            c = queue[head]
            head += 1
            for a in range(deg[c]):
                u = nb[c, a]
                if label[u] < 0:
                    label[u] = k
                    queue[tail] = u
                    tail += 1
        k += 1
    return label


# ------------------------------------------------------------- priorities
@numba.njit(cache=True)
def _order_by(prio, out, tmp):
    """Robots by decreasing priority, ties by index: a bottom-up merge sort
    (numba's own argsort takes seconds longer to compile)."""
    n = prio.size
    for i in range(n):
        out[i] = i
    width = 1
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            a, b, k = lo, mid, lo
            while a < mid and b < hi:
                if prio[out[b]] > prio[out[a]]:
                    tmp[k] = out[b]
                    b += 1
                else:
                    tmp[k] = out[a]
                    a += 1
                k += 1
            while a < mid:
                tmp[k] = out[a]
                a += 1
                k += 1
            while b < hi:
                tmp[k] = out[b]
                b += 1
                k += 1
        out[:] = tmp
        width *= 2


# ------------------------------------------------------------ the search
@numba.njit(cache=True)
def _search(nb, deg, starts, goals, pool, rows, deadline, seed, refine, guide, refine_deadline, stop, most_bytes):
    """LaCAM's high-level depth-first search (then LaCAM* for ``refine``
    robot-steps, to ``refine_deadline``, until ``stop[0]`` or until its nodes
    would take ``most_bytes``): ``(status, configurations, nodes explored)``."""
    n = starts.size
    n_cells = nb.shape[0]
    rng = seeded(seed)

    # High-level nodes: configuration, priorities and agent order are rows of
    # flat arrays; parent, cost so far and the low-level queue per node.
    cap = 256
    conf = np.empty(cap * n, np.int32)
    prio = np.empty(cap * n, np.float64)
    order = np.empty(cap * n, np.int32)
    parent = np.empty(cap, np.int32)
    cost = np.empty(cap, np.int64)
    hashes = np.empty(cap, np.uint64)
    h_cost = np.empty(cap, np.int64)  # sum of the robots' cost-to-go, LaCAM*'s heuristic
    goal = -1  # the goal node, once found
    budget = 0  # robot-steps of refinement left
    l_head = np.empty(cap, np.int32)  # next low-level node to try, -1: none left
    l_tail = np.empty(cap, np.int32)
    e_head = np.empty(cap, np.int32)  # first edge of the node's adjacency list
    n_nodes = 0
    # Low-level nodes: one constraint each, chained to its parent's.
    l_parent = np.empty(1024, np.int32)
    l_who = np.empty(1024, np.int32)
    l_where = np.empty(1024, np.int32)
    l_depth = np.empty(1024, np.int32)
    l_next = np.empty(1024, np.int32)
    n_low = 0
    # Edges of the explored graph, for rewriting parents.
    e_to = np.empty(1024, np.int32)
    e_cost = np.empty(1024, np.int32)
    e_next = np.empty(1024, np.int32)
    n_edges = 0
    # Open-addressing hash table of node ids (-1 empty), kept under half full.
    table = np.full(1024, -1, np.int32)
    # The depth-first stack; a node may be on it several times.
    open_ = np.empty(1024, np.int32)
    n_open = 0
    queue = np.empty(1024, np.int32)

    # PIBT's work space, and what its candidates come from (fleet.planners.lacam_pibt).
    space = PibtSpace(np.full(n, -1, np.int32), np.full(n_cells, -1, np.int32), np.full(n_cells, -1, np.int32),
                      np.empty((n, 5), np.int32), np.zeros(n, np.int32), np.zeros(n, np.int32),
                      np.empty(n + 1, np.int32))
    rule = SwapRule(np.full(n, -1, np.int32), nb, deg, goals, pool, rows, rng, np.empty(5, np.float64), guide)
    q_to = space.q_to
    merge = np.empty(n, np.int32)
    shuffled = np.empty(5, np.int32)

    q = starts.copy()
    parent_id = -1
    work = 0
    while True:
        # ---- a new node from q (the start first), unless q is known
        if n_nodes == cap:
            if goal >= 0 and 3 * cap * n * 16 > most_bytes:  # the arrays as they grow: old and new
                return _SOLVED, backtrack(goal, parent, conf, n), n_nodes
            cap *= 2
            conf = grown(conf, cap * n)
            prio = grown(prio, cap * n)
            order = grown(order, cap * n)
            parent = grown(parent, cap)
            cost = grown(cost, cap)
            hashes = grown(hashes, cap)
            h_cost = grown(h_cost, cap)
            l_head = grown(l_head, cap)
            l_tail = grown(l_tail, cap)
            e_head = grown(e_head, cap)
        h = n_nodes
        n_nodes += 1
        conf[h * n : (h + 1) * n] = q
        parent[h] = parent_id
        hashes[h] = config_hash(q)
        e_head[h] = -1
        at_goal = True
        h_sum = 0
        for i in range(n):
            h_sum += np.int64(min(pool[rows[i], q[i]], _H_CAP))
            at_goal &= q[i] == goals[i]
            far = pool[rows[i], q[i]] != 0
            if parent_id < 0:
                d = pool[rows[i], q[i]]
                prio[h * n + i] = float(d) / 10000.0  # farther robots first, at the start
            elif far:
                prio[h * n + i] = prio[parent_id * n + i] + 1.0
            else:
                p = prio[parent_id * n + i]
                prio[h * n + i] = p - np.floor(p)
        _order_by(prio[h * n : (h + 1) * n], order[h * n : (h + 1) * n], merge)
        if parent_id < 0:
            cost[h] = 0
        else:
            c = edge_cost(conf[parent_id * n : (parent_id + 1) * n], q, goals)
            cost[h] = cost[parent_id] + c
            # the explored graph is undirected here, as in lacam3
            need = n_edges + 2
            if need > e_to.size:
                e_to = grown(e_to, need)
                e_cost = grown(e_cost, need)
                e_next = grown(e_next, need)
            e_to[n_edges], e_cost[n_edges], e_next[n_edges] = h, c, e_head[parent_id]
            e_head[parent_id] = n_edges
            e_to[n_edges + 1], e_cost[n_edges + 1], e_next[n_edges + 1] = parent_id, c, e_head[h]
            e_head[h] = n_edges + 1
            n_edges += 2
        # the root of its low-level tree: no constraint
        if n_low == l_parent.size:
            l_parent = grown(l_parent, n_low + 1)
            l_who = grown(l_who, n_low + 1)
            l_where = grown(l_where, n_low + 1)
            l_depth = grown(l_depth, n_low + 1)
            l_next = grown(l_next, n_low + 1)
        l_parent[n_low], l_who[n_low], l_where[n_low], l_depth[n_low], l_next[n_low] = -1, -1, -1, 0, -1
        l_head[h] = n_low
        l_tail[h] = n_low
        n_low += 1
        # into the hash table, doubling it past half full
        if 2 * n_nodes > table.size:
            table = np.full(table.size * 2, -1, np.int32)
            for x in range(n_nodes):
                insert(table, hashes, x)
        else:
            insert(table, hashes, h)
        h_cost[h] = h_sum
        if at_goal:
            if refine <= 0:
                return _SOLVED, backtrack(h, parent, conf, n), n_nodes
            goal = h  # LaCAM* from here on; the goal node is never expanded
            budget = refine
            first = backtrack(h, parent, conf, n)
            with numba.objmode():
                _first_found(first)
        else:
            if n_open == open_.size:
                open_ = grown(open_, n_open + 1)
            open_[n_open] = h
            n_open += 1

        # ---- depth-first: expand the top node until a new configuration comes up
        while True:
            if n_open == 0:
                if goal >= 0:  # refined to the optimum (in LaCAM*'s cost)
                    return _SOLVED, backtrack(goal, parent, conf, n), n_nodes
                return _EXHAUSTED, np.empty((0, n), np.int32), n_nodes
            work += n + 16
            if goal >= 0:
                budget -= n + 16
                if budget <= 0:
                    return _SOLVED, backtrack(goal, parent, conf, n), n_nodes
            if work >= _CHECK_WORK:  # the clock, the stop flag and any pending signal handler
                work = 0
                with numba.objmode(now="float64"):
                    now = time.perf_counter()
                late = (0.0 <= deadline < now) or stop[0] != 0
                if late or (goal >= 0 and 0.0 <= refine_deadline < now):
                    if goal >= 0:
                        return _SOLVED, backtrack(goal, parent, conf, n), n_nodes
                    return _TIMEOUT, np.empty((0, n), np.int32), n_nodes
            top = open_[n_open - 1]
            picked = False
            if goal >= 0:
                # LaCAM*: now and then resume from a random open node (lacam3's
                # 1 %), and drop nodes that cannot lead to a cheaper plan
                if uniform(rng) < 0.01:
                    top = open_[np.int64(draw(rng) % np.uint64(n_open))]
                    picked = True
                if cost[top] + h_cost[top] >= cost[goal]:
                    if not picked:
                        n_open -= 1
                    continue
            low = l_head[top]
            if low < 0:
                if not picked:
                    n_open -= 1  # every successor of top tried
                continue
            l_head[top] = l_next[low]
            depth = l_depth[low]
            base = top * n
            if depth < n:
                # the children constrain one more robot, in the node's order,
                # to each of its cells (its own included), in random order
                i = order[base + depth]
                v = conf[base + i]
                k_n = deg[v] + 1
                for k in range(k_n):
                    shuffled[k] = nb[v, k] if k < deg[v] else v
                for k in range(k_n - 1, 0, -1):
                    r = int(draw(rng) % np.uint64(k + 1))
                    shuffled[k], shuffled[r] = shuffled[r], shuffled[k]
                if n_low + k_n > l_parent.size:
                    l_parent = grown(l_parent, n_low + k_n)
                    l_who = grown(l_who, n_low + k_n)
                    l_where = grown(l_where, n_low + k_n)
                    l_depth = grown(l_depth, n_low + k_n)
                    l_next = grown(l_next, n_low + k_n)
                for k in range(k_n):
                    x = n_low
                    n_low += 1
                    l_parent[x], l_who[x], l_where[x], l_depth[x], l_next[x] = low, i, shuffled[k], depth + 1, -1
                    if l_head[top] < 0:
                        l_head[top] = x
                    else:
                        l_next[l_tail[top]] = x
                    l_tail[top] = x
            ok = successor(conf[base : base + n], order[base : base + n], (l_parent, l_who, l_where), low, space,
                           rule)
            if not ok:
                continue
            # known configuration?
            known = find(table, hashes, conf, q_to)
            if known < 0:
                q = q_to.copy()
                parent_id = top
                break
            # known: link it and rewrite parents along cheaper routes (LaCAM*), then
            # continue from it
            e_to, e_cost, e_next, n_edges, queue, open_, n_open = rewrite(
                top, known, conf, n, goals, parent, cost, e_head, e_to, e_cost, e_next, n_edges, queue, open_, n_open,
                goal, h_cost,
            )
            if n_open == open_.size:
                open_ = grown(open_, n_open + 1)
            open_[n_open] = known
            n_open += 1


#: The search kernel, by a public name: the command line asks its cache whether a first plan compiles.
search_kernel = _search

# The search carries compiled copies of the kernels it calls: rebuild it when they change (numba issue 6845).
kernel_cache.refresh(__name__, globals(), [lacam_graph, lacam_pibt, pibt, route_spreading, xorshift])
