"""LaCAM's explored graph: configurations, their hash table, edges and parents.

High-level nodes are rows of flat arrays (``fleet.planners.lacam``'s search
owns them); here is what reads and rewrites them: the hash of a
configuration and the open-addressing table that finds a known one, the
edge cost of LaCAM* (robots not resting at their goals), the relaxation
that gives every node its cheapest known parent (``rewrite``), and the plan
read back from a node (``backtrack``). ``grown`` doubles an array that is
full, so appends stay amortised O(1).
"""

from __future__ import annotations

import numba
import numpy as np

from fleet.planners import kernel_cache

__all__ = ["backtrack", "config_hash", "edge_cost", "find", "grown", "insert", "rewrite"]


@numba.njit(cache=True)
def config_hash(q):
    """64-bit hash of a configuration (FNV-1a over the ids, then splitmix64's
    finaliser so that the low bits, which index the table, are mixed too)."""
    h = np.uint64(14695981039346656037)
    for v in q:
        h = (h ^ np.uint64(v)) * np.uint64(1099511628211)
    h ^= h >> np.uint64(30)
    h *= np.uint64(0xBF58476D1CE4E5B9)
    h ^= h >> np.uint64(27)
    h *= np.uint64(0x94D049BB133111EB)
    h ^= h >> np.uint64(31)
    return h


@numba.njit(cache=True)
def insert(table, hashes, x):
    """Put node ``x`` into the open-addressing ``table`` (linear probing)."""
    mask = table.size - 1
    slot = np.int64(hashes[x] & np.uint64(mask))
    while table[slot] >= 0:
        slot = (slot + 1) & mask
    table[slot] = x


@numba.njit(cache=True)
def find(table, hashes, conf, q):
    """The node holding configuration ``q``, or -1."""
    n = q.size
    hq = config_hash(q)
    mask = table.size - 1
    slot = np.int64(hq & np.uint64(mask))
    while table[slot] >= 0:
        x = table[slot]
        if hashes[x] == hq:
            same = True
            for i in range(n):
                if conf[x * n + i] != q[i]:
                    same = False
                    break
            if same:
                return x
        slot = (slot + 1) & mask
    return -1


@numba.njit(cache=True)
def grown(a, need):
    """``a`` or a copy at least ``need`` long (doubling, so appends stay amortised O(1))."""
    if need <= a.size:
        return a
    size = a.size
    while size < need:
        size *= 2
    out = np.empty(size, a.dtype)
    out[: a.size] = a
    return out


@numba.njit(cache=True)
def edge_cost(q1, q2, goals):
    """Robots not resting at their goals over one step (LaCAM*'s edge cost)."""
    c = 0
    for i in range(goals.size):
        if q1[i] != goals[i] or q2[i] != goals[i]:
            c += 1
    return c


@numba.njit(cache=True)
def rewrite(
    a, b, conf, n, goals, parent, cost, e_head, e_to, e_cost, e_next, n_edges, queue, open_, n_open, goal, h_cost
):
    """Add the edge ``a -> b`` to the explored graph and relax costs from ``a``
    (a first-in first-out label-correcting pass, as lacam3 does): every node
    whose cost drops gets the cheaper parent. Once a plan is known (``goal``),
    a node that has become promising again goes back on the open stack."""
    x = e_head[a]
    while x >= 0 and e_to[x] != b:
        x = e_next[x]
    if x < 0:
        if n_edges == e_to.size:
            e_to = grown(e_to, n_edges + 1)
            e_cost = grown(e_cost, n_edges + 1)
            e_next = grown(e_next, n_edges + 1)
        e_to[n_edges] = b
        e_cost[n_edges] = edge_cost(conf[a * n : (a + 1) * n], conf[b * n : (b + 1) * n], goals)
        e_next[n_edges] = e_head[a]
        e_head[a] = n_edges
        n_edges += 1
    head, tail = 0, 1
    queue[0] = a
    while head < tail:
        u = queue[head]
        head += 1
        x = e_head[u]
        while x >= 0:
            v = e_to[x]
            c = cost[u] + e_cost[x]
            if c < cost[v]:
                cost[v] = c
                parent[v] = u
                if tail == queue.size:
                    if head > 0:  # reuse the consumed front
                        queue[: tail - head] = queue[head:tail]
                        tail -= head
                        head = 0
                    if tail == queue.size:
                        queue = grown(queue, tail + 1)
                queue[tail] = v
                tail += 1
                if goal >= 0 and c + h_cost[v] < cost[goal]:
                    if n_open == open_.size:
                        open_ = grown(open_, n_open + 1)
                    open_[n_open] = v
                    n_open += 1
            x = e_next[x]
    return e_to, e_cost, e_next, n_edges, queue, open_, n_open


@numba.njit(cache=True)
def backtrack(h, parent, conf, n):
    """The configurations from the root to node ``h``."""
    length = 0
    x = h
    while x >= 0:
        length += 1
        x = parent[x]
    out = np.empty((length, n), np.int32)
    x = h
    for t in range(length - 1, -1, -1):
        out[t] = conf[x * n : (x + 1) * n]
        x = parent[x]
    return out


kernel_cache.refresh(__name__, globals(), [])
