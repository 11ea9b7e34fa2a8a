"""Prioritised sweeping over a goal's slice of the route table, compiled with numba.

The kernels of ``fleet.planners.routes.RouteTable`` (its docstring says why
the sweep is exact): the predecessors of every state in one CSR array, the
sweep itself (a first-in first-out queue out of the goal's states, each
transition backed up once), the BFS-free certificate of the route lengths
it leaves, and a batch of goals learned and certified in one call. States are
cells (grid moves) or ``cell * 4 + heading`` (the turn model,
``turn_transitions``).
"""

from __future__ import annotations

import numba
import numpy as np

from fleet.envs.dynamics import TURN_WAIT, turn_move
from fleet.envs.maps import Warehouse
from fleet.planners import kernel_cache

__all__ = ["certify_slice", "greedy_next", "learn_batch", "predecessors", "sweep", "turn_transitions"]


def turn_transitions(w: Warehouse) -> np.ndarray:
    """``(4 * n_cells, 4)`` the state each (state, action) of the turn model
    leads to, from the world's own step (``fleet.envs.dynamics.turn_move``): state
    ``cell * 4 + heading``, actions forward, clockwise, counter-clockwise,
    wait; ``4 * n_cells`` for a drive into a shelf."""
    n = w.n_cells
    cells = np.repeat(np.arange(n), 4)
    heads = np.tile(np.arange(4), n)
    out = np.empty((4 * n, 4), dtype=np.int64)
    for a in range(TURN_WAIT + 1):
        c, h, hit = turn_move(w, cells, heads, np.full(4 * n, a), shelves="crash")
        out[:, a] = np.where(hit, 4 * n, c * 4 + h)
    return out


@numba.njit(cache=True)
def predecessors(nxt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The transitions into each cell: ``(indptr, pred)``, ``pred[indptr[c]:indptr[c + 1]]``
    the cells with an action that leads to ``c`` (moves into a shelf and moves
    that stay put, off the map's edge, left out)."""
    n = nxt.shape[0]
    count = np.zeros(n + 1, dtype=np.int64)
    for s in range(n):
        for a in range(4):
            v = nxt[s, a]
            if v < n and v != s:
                count[v + 1] += 1
    for c in range(n):
        count[c + 1] += count[c]
    pred = np.empty(count[n], dtype=np.int32)
    fill = count[:-1].copy()
    for s in range(n):
        for a in range(4):
            v = nxt[s, a]
            if v < n and v != s:
                pred[fill[v]] = s
                fill[v] += 1
    return count, pred


@numba.njit(cache=True)
def sweep(indptr, pred, goals, value, queue) -> None:
    """Prioritised sweeping for one goal, held by the states ``goals`` (one
    cell, or a cell under each heading): ``value`` (int64, one per state) ends
    as ``V = max_a Q``, ``-(1 << 40)`` where no route is found. The queue
    pops states in order of their value's change (see the module docstring)."""
    none = -(1 << 40)
    value[:] = none
    for k in range(goals.shape[0]):
        value[goals[k]] = 0  # terminal for its own slice
        queue[k] = goals[k]
    head, tail = 0, goals.shape[0]
    while head < tail:
        s2 = queue[head]
        head += 1
        for k in range(indptr[s2], indptr[s2 + 1]):
            s = pred[k]
            if value[s] == 0:
                continue  # a goal state
            q_sa = -1 + value[s2]  # TD target r + max_b Q(s', b), learning rate 1
            if q_sa > value[s]:  # V(s) = max_a Q(s, a) rises: s's own predecessors change
                value[s] = q_sa
                queue[tail] = s
                tail += 1


@numba.njit(cache=True)
def certify_slice(nxt, goals, value, length, mark) -> bool:
    """Greedy route lengths from ``value`` into ``length`` (-1: no route), and
    whether they pass the BFS-free certificate (module docstring)."""
    n = nxt.shape[0]
    none = -(1 << 40)
    # The greedy action: the first maximum of Q(s, a) = -1 + V(s') over the moves
    # that stay on the map (np.argmax's rule); a shelf is never greedy.
    greedy = np.empty(n, dtype=np.int32)
    for s in range(n):
        best, arg = none - 1, -1
        for a in range(4):
            v = nxt[s, a]
            if v < n:
                q = -1 + value[v] if value[v] > none else none
                if q > best:
                    best, arg = q, v
        greedy[s] = arg
    length[:] = -2  # not walked yet
    for k in range(goals.shape[0]):
        length[goals[k]] = 0
    mark[:] = 0
    stack = np.empty(n, dtype=np.int32)
    for s0 in range(n):
        if length[s0] != -2:
            continue
        depth = 0
        s = s0
        while length[s] == -2 and mark[s] == 0:  # walk the greedy route until a known cell or a loop
            mark[s] = 1
            stack[depth] = s
            depth += 1
            s = greedy[s]
            if s < 0 or value[s] == none:
                s = -1
                break
        end = -1 if s < 0 or length[s] < 0 else length[s]
        for k in range(depth - 1, -1, -1):  # unwind: each cell one more step than the next
            c = stack[k]
            length[c] = -1 if end < 0 else end + 1 + (depth - 1 - k)
            mark[c] = 0
    # A cell with a route is at most one step farther than any cell it can move
    # to that has one; a cell without a route cannot move to a cell with one.
    # (Equivalent, on a map without closed cells, to "no cell with a route has
    # a neighbour without one"; with closed cells moves are one-way.)
    for s in range(n):
        for a in range(4):
            v = nxt[s, a]
            if v < n and v != s and length[v] >= 0:
                if length[s] < 0 or length[s] > 1 + length[v]:
                    return False
    return True


@numba.njit(cache=True, parallel=True)
def learn_batch(nxt, indptr, pred, goals, out, big, group) -> int:  # pragma: no cover - compiled
    """Learn and certify each goal's slice into ``out[k]`` (goal cell ``g`` is
    held by the states ``g * group .. g * group + group - 1``), the goals
    shared among the cores (each slice is learned alone, so the result does
    not depend on how many there are); returns the index of the first goal
    whose certificate fails, ``-2 - k`` for the first goal ``k`` with a route
    longer than ``big`` steps, or -1."""
    n = nxt.shape[0]
    m = goals.shape[0]
    status = np.zeros(m, dtype=np.int64)  # 0 learned, 1 certificate failed, 2 too long
    for k in numba.prange(m):
        value = np.empty(n, dtype=np.int64)
        queue = np.empty(n, dtype=np.int32)
        length = np.empty(n, dtype=np.int64)
        mark = np.empty(n, dtype=np.uint8)
        held = np.empty(group, dtype=np.int64)
        for h in range(group):
            held[h] = goals[k] * group + h
        sweep(indptr, pred, held, value, queue)
        if not certify_slice(nxt, held, value, length, mark):
            status[k] = 1
            continue
        row = out[k]
        for s in range(n):
            if length[s] >= big:
                status[k] = 2
                break
            row[s] = big if length[s] < 0 else length[s]
    for k in range(m):
        if status[k] == 1:
            return k
        if status[k] == 2:
            return -2 - k
    return -1


@numba.njit(cache=True)
def greedy_next(nxt, cost, big, shelf) -> np.ndarray:
    """The cell each greedy action leads to (``shelf`` where there is no route)."""
    n = nxt.shape[0]
    out = np.empty(n, dtype=np.int32)
    for s in range(n):
        best, arg = big, shelf
        if cost[s] != big:
            for a in range(4):
                v = nxt[s, a]
                if v < n and cost[v] < best:
                    best, arg = cost[v], v
        out[s] = arg
    return out


kernel_cache.refresh(__name__, globals(), [])
