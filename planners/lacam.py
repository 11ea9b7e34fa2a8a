"""LaCAM: a complete search over joint configurations (Okumura, AAAI 2023).

The scheduler's fallback for one-shot instances that prioritised planning
cannot solve (two robots meeting head-on in a corridor whose only siding lies
between them: whichever robot plans first takes the straight line, and the
other cannot get out of its way in time). PIBT proposes the next joint
configuration; a low-level search adds constraints ("robot i goes to cell v")
one robot at a time, so that every successor configuration is eventually
tried, and the high-level depth-first search over configurations never
revisits one. It finds a solution whenever one exists (given time), though
not a short one.

>>> from envs.maps import parse_map
>>> w = parse_map(".........\\n@@@@.@@@@\\n")
>>> nbrs = [[int(v) for v in set(w.neighbors[c].tolist()) if v not in (w.shelf, c)] for c in range(w.n_cells)]
>>> def dist(goal):
...     d = w.reach([goal]); return d.tolist()
>>> a, b = w.cell_id((0, 0)), w.cell_id((0, 8))
>>> configs = lacam(nbrs, [a, b], [b, a], [dist(b), dist(a)], deadline=None)
>>> configs[0] == (a, b) and configs[-1] == (b, a)
True
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence

import numpy as np

__all__ = ["NoSolution", "lacam"]


class NoSolution(Exception):
    """LaCAM explored every reachable configuration: no plan exists."""


class _Constraint:
    """A low-level node: the chain of (robot, cell) assignments leading to it."""

    __slots__ = ("parent", "who", "where", "depth")

    def __init__(self, parent: _Constraint | None = None, who: int = -1, where: int = -1) -> None:
        self.parent, self.who, self.where = parent, who, where
        self.depth = 0 if parent is None else parent.depth + 1

    def pairs(self) -> list[tuple[int, int]]:
        out = []
        node = self
        while node.parent is not None:
            out.append((node.who, node.where))
            node = node.parent
        return out[::-1]


class _Node:
    """A high-level node: one joint configuration and its pending constraints."""

    __slots__ = ("config", "parent", "order", "tree", "priority")

    def __init__(self, config: tuple[int, ...], parent: _Node | None, priority: list[float], goals) -> None:
        self.config, self.parent, self.priority = config, parent, priority
        # Robots away from their goals first, then by priority.
        self.order = sorted(range(len(config)), key=lambda i: (config[i] == goals[i], -priority[i]))
        self.tree: deque[_Constraint] = deque([_Constraint()])


def lacam(
    nbrs: Sequence[Sequence[int]],
    starts: Sequence[int],
    goals: Sequence[int],
    dist: Sequence[Sequence[int]],
    deadline: float | None,
    seed: int = 0,
) -> list[tuple[int, ...]] | None:
    """Joint configurations from ``starts`` to ``goals`` (one tuple of cell ids
    per time step), or ``None`` if the deadline (``time.perf_counter()``
    value) passes first; ``NoSolution`` if the search space is exhausted.

    Args:
        nbrs: passable neighbours of every cell id (moves only, no wait).
        starts, goals: one cell id per robot.
        dist: ``dist[i][c]``: robot i's distance to its goal from cell c.
    """
    rng = np.random.default_rng(seed)
    goals = tuple(goals)
    n = len(starts)
    start = tuple(starts)
    root = _Node(start, None, [dist[i][start[i]] / 1e6 for i in range(n)], goals)
    explored = {start: root}
    stack = [root]
    steps = 0
    while stack:
        steps += 1
        if deadline is not None and steps % 64 == 0 and time.perf_counter() > deadline:
            return None
        node = stack[-1]
        if node.config == goals:
            out = []
            while node is not None:
                out.append(node.config)
                node = node.parent
            return out[::-1]
        if not node.tree:
            stack.pop()
            continue
        c = node.tree.popleft()
        if c.depth < n:
            i = node.order[c.depth]
            here = node.config[i]
            cand = list(nbrs[here]) + [here]
            rng.shuffle(cand)
            for v in cand:
                node.tree.append(_Constraint(c, i, v))
        nxt = _pibt(nbrs, node, c.pairs(), goals, dist)
        if nxt is None:
            continue
        known = explored.get(nxt)
        if known is not None:
            stack.append(known)
            continue
        prio = [node.priority[i] + 1 if nxt[i] != goals[i] else node.priority[i] - int(node.priority[i])
                for i in range(n)]
        new = _Node(nxt, node, prio, goals)
        explored[nxt] = new
        stack.append(new)
    raise NoSolution(f"no plan exists: all {len(explored)} reachable configurations explored")


def _pibt(nbrs, node: _Node, pairs, goals, dist) -> tuple[int, ...] | None:
    """PIBT's next configuration under the constraints, or None if they clash."""
    q_from = node.config
    n = len(q_from)
    now = {c: i for i, c in enumerate(q_from)}
    q_to = [-1] * n
    taken: dict[int, int] = {}
    for i, v in pairs:
        if v in taken:
            return None
        j = now.get(v)
        if j is not None and j != i and q_to[j] == q_from[i]:
            return None
        q_to[i] = v
        taken[v] = i

    def push(i: int) -> bool:
        here = q_from[i]
        d = dist[i]
        cand = sorted(list(nbrs[here]) + [here], key=lambda u: d[u])
        for v in cand:
            if v in taken:
                continue
            j = now.get(v)
            if j is not None and j != i and q_to[j] == here:
                continue
            q_to[i] = v
            taken[v] = i
            if j is not None and j != i and q_to[j] == -1 and not push(j):
                continue
            return True
        q_to[i] = here
        taken[here] = i
        return False

    for i in node.order:
        if q_to[i] == -1 and not push(i):
            return None
    # A robot that stayed put may clash with a constraint placed on its cell.
    if len(taken) != n or len(set(q_to)) != n:
        return None
    return tuple(q_to)
