"""BFS distance tables over a warehouse, for diagnostics and tests.

The router never uses these: routes come from the learned Q-table. They answer
"how short could this route be?" for ``fleet train --json``'s
``optimal_fraction`` (with ``--bfs-check``) and for checks against BFS. The
scheduler's lower bound is not BFS's: it is the sum of the route table's trip
lengths, shortest because every slice is certified.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from fleet.envs.maps import Warehouse
from fleet.planners import kernel_cache

__all__ = ["distance_table", "lone_tasks", "optimal_fraction"]


def distance_table(warehouse: Warehouse, goal_ids: Sequence[int]) -> np.ndarray:
    """``(G, n_cells)`` int32 BFS distance from every passable cell to each goal
    (``-1`` where unreachable); moves are symmetric, so this is one
    breadth-first flood per goal.

    >>> from fleet.envs.maps import parse_map
    >>> w = parse_map("P..")
    >>> distance_table(w, [0]).tolist()
    [[0, 1, 2]]
    """
    goal_ids = np.asarray(goal_ids, dtype=np.int64)
    out = np.empty((len(goal_ids), warehouse.n_cells), dtype=np.int32)
    for i, g in enumerate(goal_ids):
        out[i] = warehouse.reach([int(g)])
    return out


def optimal_fraction(steps: np.ndarray, distances: np.ndarray) -> float:
    """Share of cells whose routes to every goal are as short as BFS says:
    ``steps`` and ``distances`` are ``(G, n_cells)`` tables (``-1`` = no route).
    Goals themselves count as optimal for their own row."""
    ok = (steps == distances) & (distances >= 0)
    return float(ok.all(axis=0).mean())


@numba.njit(cache=True)
def _turn_bfs(nbr, source, target, dist, queue):
    """Steps from state ``source`` (``cell * 4 + heading``) to each heading of
    cell ``target`` in the turn model (drive ahead, turn either way: one step
    each), into ``dist[0..3]`` (-1: unreachable); stops once all four are found."""
    n_cells = nbr.shape[0]
    seen = np.full(n_cells * 4, -1, dtype=np.int64)
    for h in range(4):
        dist[h] = -1
    seen[source] = 0
    queue[0] = source
    head, tail, found = 0, 1, 0
    while head < tail and found < 4:
        s = queue[head]
        head += 1
        c, h = s // 4, s % 4
        if c == target:
            dist[h] = seen[s]
            found += 1
        v = nbr[c, h]
        for nxt in ((v * 4 + h) if v != n_cells and v != c else -1, c * 4 + (h + 1) % 4, c * 4 + (h + 3) % 4):
            if nxt >= 0 and seen[nxt] < 0:
                seen[nxt] = seen[s] + 1
                queue[tail] = nxt
                tail += 1


@numba.njit(cache=True)
def _lone_tasks(nbr, starts, heads, tasks, first, stride, wrap, steps, out):
    n_cells = nbr.shape[0]
    queue = np.empty(n_cells * 4, dtype=np.int64)
    dist = np.empty(4, dtype=np.int64)
    inf = np.int64(1) << 60
    m = tasks.shape[0]
    for i in range(starts.shape[0]):
        at = np.full(4, inf, dtype=np.int64)  # the fewest steps to the last goal, arriving with each heading
        at[heads[i]] = 0
        cell = starts[i]
        k = 0
        while True:
            idx = first[i] + k * stride
            if idx >= m and not wrap:
                break
            goal = tasks[idx % m]
            nxt = np.full(4, inf, dtype=np.int64)
            for h in range(4):
                if at[h] >= inf:
                    continue
                _turn_bfs(nbr, cell * 4 + h, goal, dist, queue)
                for g in range(4):
                    if dist[g] >= 0:  # a task on the robot's cell takes a step too
                        nxt[g] = min(nxt[g], at[h] + max(1, dist[g]))
            if nxt.min() > steps:
                break
            at = nxt
            cell = goal
            k += 1
        out[i] = k


def lone_tasks(warehouse: Warehouse, starts: Sequence[int], headings: Sequence[int], tasks: Sequence[int],
               steps: int, *, stride: int | None = None, wrap: bool = True) -> np.ndarray:
    """The tasks each turning robot would finish in ``steps`` steps alone on
    the map: the physical limit of a fleet, summed over it (no planner with
    others about can beat it).

    Robot ``i`` starts on cell id ``starts[i]`` facing ``headings[i]`` (0 N, 1
    E, 2 S, 3 W) and does the tasks ``tasks[(i + k * stride) % m]``, ``k = 0,
    1, ...`` in order (the League of Robot Runners' round-robin; ``stride``
    defaults to the fleet's size; ``wrap=False``: none past the list's end),
    at full speed in the turn model (a drive ahead or a turn, one step each),
    a task finished by a step that ends on its cell (one a step: a task on
    the robot's cell takes a step). The heading a robot arrives with is
    carried to its next trip (exact, over the four headings of every goal).

    Returns:
        ``(n,)`` int64: each robot's tasks finished.

    >>> from fleet.envs.maps import parse_map
    >>> w = parse_map(".....")
    >>> lone_tasks(w, [0], [1], [4, 0], 16).tolist()  # 4 east; 2 turns, 4 west; 2 turns, 4 east
    [3]
    """
    starts = np.ascontiguousarray(starts, dtype=np.int64)
    n = len(starts)
    stride = n if stride is None else int(stride)
    out = np.zeros(n, dtype=np.int64)
    tasks = np.ascontiguousarray(tasks, dtype=np.int64)
    if len(tasks) == 0:
        return out
    nbr = np.ascontiguousarray(warehouse.neighbors, dtype=np.int64)
    _lone_tasks(nbr, starts, np.ascontiguousarray(headings, dtype=np.int64) % 4, tasks, np.arange(n, dtype=np.int64),
                stride, wrap, int(steps), out)
    return out

kernel_cache.refresh(__name__, globals(), [])
