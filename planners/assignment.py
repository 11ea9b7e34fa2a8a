"""Task assignment: which free robot takes which open task.

An ``Assigner`` is handed the free robots' cells and the open tasks (the
cell of each task's first errand and the length of its errand chain) and
returns the pairs it takes, in the order it takes them. The cost of a pair
is the robot's distance to the task's first errand plus the chain: what the
robot drives to finish the task. ``distance`` is Manhattan here (exact on an
open floor, a lower bound elsewhere); the task sources that use an assigner
(``fleet.envs.lorr_tasks.LoRRPool``) say which.

- ``GreedyAssigner``: the pairs of least cost first, one task per robot (the
  nearest-robot baseline, and the 2026 dispatcher's rule). Below
  ``dense_pairs`` robot-task pairs it ranks every pair; beyond, only each
  robot's ``k`` nearest tasks.
- ``MatchingAssigner``: the assignment of least total cost over each robot's
  ``k`` nearest tasks (a sparse min-cost bipartite matching, scipy's
  ``min_weight_full_bipartite_matching``); a robot none of whose candidates
  is left stays free this step.

Both find the candidates with a k-d tree over the tasks' first errands
(Manhattan metric), so a step costs about ``robots * k * log(tasks)``, not
``robots * tasks``.

>>> import numpy as np
>>> robots = np.array([[0, 0], [0, 9]])
>>> tasks, chain = np.array([[0, 8], [0, 1], [5, 5]]), np.array([0, 0, 0])
>>> GreedyAssigner().pairs(robots, tasks, chain)
[(0, 1), (1, 0)]
>>> MatchingAssigner().pairs(robots, tasks, chain)
[(0, 1), (1, 0)]
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["ASSIGNERS", "Assigner", "GreedyAssigner", "MatchingAssigner", "make_assigner"]


@runtime_checkable
class Assigner(Protocol):
    """Chooses which free robot takes which open task (see the module docstring)."""

    def pairs(self, robot_rc: np.ndarray, task_rc: np.ndarray, chain: np.ndarray) -> list[tuple[int, int]]:
        """``(robot index, task index)`` pairs taken, in order; indices into the
        ``(r, 2)`` robot cells and the ``(t, 2)`` first errands with their
        ``(t,)`` chain lengths."""
        ...


def _candidates(robot_rc: np.ndarray, task_rc: np.ndarray, chain: np.ndarray, k: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each robot's ``k`` nearest tasks by Manhattan distance to the first
    errand: ``(robot index, task index, cost)`` arrays, ``k`` a robot."""
    from scipy.spatial import cKDTree

    k = min(k, len(task_rc))
    _, near = cKDTree(task_rc).query(robot_rc, k=k, p=1)
    near = np.asarray(near, dtype=np.int64).reshape(len(robot_rc), k)
    rows = np.repeat(np.arange(len(robot_rc), dtype=np.int64), k)
    cols = near.ravel()
    cost = np.abs(robot_rc[rows] - task_rc[cols]).sum(axis=1) + chain[cols]
    return rows, cols, cost


def _take(rows: np.ndarray, cols: np.ndarray, order: np.ndarray, limit: int) -> list[tuple[int, int]]:
    """Pairs in ``order``, skipping a robot or a task already taken, until ``limit``."""
    took_r, took_t = set(), set()
    out = []
    for i in order.tolist():
        r, t = int(rows[i]), int(cols[i])
        if r in took_r or t in took_t:
            continue
        took_r.add(r)
        took_t.add(t)
        out.append((r, t))
        if len(out) == limit:
            break
    return out


class GreedyAssigner:
    """The pairs of least cost first (see the module docstring).

    Args:
        k: candidate tasks a robot beyond ``dense_pairs``.
        dense_pairs: up to this many robot-task pairs, every pair is ranked.
    """

    name = "greedy"

    def __init__(self, k: int = 16, dense_pairs: int = 2_000_000) -> None:
        self.k, self.dense_pairs = int(k), int(dense_pairs)

    def pairs(self, robot_rc: np.ndarray, task_rc: np.ndarray, chain: np.ndarray) -> list[tuple[int, int]]:
        n, m = len(robot_rc), len(task_rc)
        if n == 0 or m == 0:
            return []
        if n * m <= self.dense_pairs:
            cost = np.abs(robot_rc[:, None, :] - task_rc[None, :, :]).sum(axis=2) + chain[None, :]
            order = np.argsort(cost, axis=None, kind="stable")
            rows, cols = np.divmod(np.arange(n * m, dtype=np.int64), m)
            return _take(rows, cols, order, min(n, m))
        rows, cols, cost = _candidates(robot_rc, task_rc, chain, self.k)
        order = np.lexsort((cols, rows, cost))  # by cost, then robot, then task: the dense order's ties
        return _take(rows, cols, order, min(n, m))


class MatchingAssigner:
    """The least total cost over each robot's ``k`` nearest tasks (see the module docstring)."""

    name = "matching"

    def __init__(self, k: int = 16) -> None:
        self.k = int(k)

    def pairs(self, robot_rc: np.ndarray, task_rc: np.ndarray, chain: np.ndarray) -> list[tuple[int, int]]:
        from scipy.sparse import coo_array
        from scipy.sparse.csgraph import min_weight_full_bipartite_matching

        n, m = len(robot_rc), len(task_rc)
        if n == 0 or m == 0:
            return []
        rows, cols, cost = _candidates(robot_rc, task_rc, chain, self.k)
        # One "stays free" column per robot, dearer than any task, so a full matching always exists.
        free = int(cost.max()) + 1 if cost.size else 1
        big = float(free) * (self.k + 1) + 1.0
        rows = np.concatenate([rows, np.arange(n, dtype=np.int64)])
        cols = np.concatenate([cols, m + np.arange(n, dtype=np.int64)])
        weights = np.concatenate([cost.astype(np.float64) + 1.0, np.full(n, big)])  # +1: no zero weights
        graph = coo_array((weights, (rows, cols)), shape=(n, m + n)).tocsr()
        robot_of, task_of = min_weight_full_bipartite_matching(graph)
        return [(int(r), int(t)) for r, t in zip(robot_of.tolist(), task_of.tolist(), strict=True) if t < m]


#: The assigners by name (``--assign``).
ASSIGNERS = {"greedy": GreedyAssigner, "matching": MatchingAssigner}


def make_assigner(name: str) -> Assigner:
    """The assigner called ``name`` (one of ``ASSIGNERS``)."""
    if name not in ASSIGNERS:
        raise ValueError(f"assign must be one of {', '.join(ASSIGNERS)}, got {name!r}")
    return ASSIGNERS[name]()
