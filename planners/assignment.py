"""Task assignment: which free robot takes which open task.

An ``Assigner`` is handed the free robots' cells and the open tasks (the
cell of each task's first errand and the length of its errand chain) and
returns the pairs it takes, in the order it takes them. The cost of a pair
is the robot's distance to the task's first errand plus the chain: what the
robot drives to finish the task. The distance is the shared route table's
(``RouteCosts``: the learned route length, congestion included where the
table learned it) when the assigner is given one, and Manhattan otherwise
(exact on an open floor, a lower bound elsewhere). The task sources that
use an assigner (``fleet.envs.lorr_tasks.LoRRPool``,
``fleet.envs.tasks.PickPackTasks``) compute the chains, with the same
``RouteCosts.distances`` when they are given it.

- ``GreedyAssigner``: the pairs of least cost first, one task per robot (the
  nearest-robot baseline, and the 2026 dispatcher's rule). Below
  ``dense_pairs`` robot-task pairs it ranks every pair; beyond, only each
  robot's ``k`` nearest tasks.
- ``RoundRobinAssigner``: robots in the order given (robot number) take
  tasks in the order given (the oldest first), distance aside.
- ``MatchingAssigner``: the assignment of least total cost over each robot's
  ``k`` nearest tasks (a sparse min-cost bipartite matching, scipy's
  ``min_weight_full_bipartite_matching``); a robot none of whose candidates
  is left stays free this step.

Both find the candidates with a k-d tree over the tasks' first errands
(Manhattan metric, the table's lower bound), so a step costs about
``robots * k * log(tasks)``, not ``robots * tasks``; with ``RouteCosts`` the
candidates are then costed by the table.

>>> import numpy as np
>>> robots = np.array([[0, 0], [0, 9]])
>>> tasks, chain = np.array([[0, 8], [0, 1], [5, 5]]), np.array([0, 0, 0])
>>> GreedyAssigner().pairs(robots, tasks, chain)
[(0, 1), (1, 0)]
>>> MatchingAssigner().pairs(robots, tasks, chain)
[(0, 1), (1, 0)]
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable

import numba
import numpy as np

from fleet.planners import kernel_cache

__all__ = ["ASSIGNERS", "Assigner", "GreedyAssigner", "MatchingAssigner", "RoundRobinAssigner", "RouteCosts",
           "make_assigner", "nearest"]


@runtime_checkable
class Assigner(Protocol):
    """Chooses which free robot takes which open task (see the module docstring)."""

    def pairs(self, robot_rc: np.ndarray, task_rc: np.ndarray, chain: np.ndarray) -> list[tuple[int, int]]:
        """``(robot index, task index)`` pairs taken, in order; indices into the
        ``(r, 2)`` robot cells and the ``(t, 2)`` first errands with their
        ``(t,)`` chain lengths."""
        ...


class RouteCosts:
    """Route lengths between cells from the fleet's shared route table, for assignment.

    ``distances(src, dst)`` is the learned route length from each cell of
    ``src`` to the paired cell of ``dst``: the table's row of the goal
    ``dst`` at ``src`` (in the turn model the least over the four headings,
    as a goal is reached under any heading), congestion included where the
    table learned it. Rows the table holds are looked at, never moved up its
    recency order; each call learns at most ``learn_states`` states' worth of
    new rows (the goals most asked for first), so a step's assignment stays
    well inside its time budget on a large map. A pair whose goal row is not
    held yet costs its Manhattan distance times ``ratio``, the mean stretch
    (learned over Manhattan) of the pairs last costed from the table: the
    next steps learn the rest.

    A route reversed is a route of the same length (grid moves and, in the
    turn model, forward moves and turns alike), so ``distances(b, a)`` is
    also the length from ``a`` to ``b``: the task sources cost an errand
    chain that way, from the rows of the errands the robots drive to, and
    with ``learn=False``, so that the rows a step learns are the ones its
    pairs want most.

    Args:
        table: a ``fleet.planners.tables.RouteSource`` (``RouteTable``, or the
            dense ``QTable`` of ``--learn-congestion``).
        learn_states: states (cells, or cells times headings) of new rows a
            call may learn; 0: only the rows held.
    """

    def __init__(self, table, learn_states: int = 300_000) -> None:
        self.table = table
        self.warehouse = table.warehouse
        self.group = int(getattr(table, "group", 1))
        n_states = self.warehouse.n_cells * self.group
        self.learn_rows = max(1, int(learn_states) // n_states) if learn_states > 0 else 0
        self.far = 4 * n_states + 4  # the cost of a pair with no route: dearer than any route
        self.ratio = 1.0
        self._dense_goals: np.ndarray | None = None  # a dense table's goal cells
        self.last_held = np.zeros(0, dtype=bool)  # which pairs of the last call came from the table
        #: ``pairs`` costed, ``from_table`` of them, ``learned`` rows learned for costs in ``learn_seconds``
        self.stats = {"pairs": 0, "from_table": 0, "learned": 0, "learn_seconds": 0.0}

    def _pair_slots(self, dst: np.ndarray, learn: bool) -> tuple[np.ndarray, np.ndarray]:
        """``(pool, slots)``: each pair's goal row (``-1``: not held), having
        learned up to ``learn_rows`` of the missing goals, the most asked for
        first (ties: the first asked for)."""
        table = self.table
        if not hasattr(table, "held_slots"):  # a dense table holds every goal it has, and only those
            if self._dense_goals is None:
                self._dense_goals = np.array([self.warehouse.cell_id(tuple(c)) for c in table.goals], dtype=np.int64)
            goals, inverse = np.unique(dst, return_inverse=True)
            has = np.isin(goals, self._dense_goals)
            slots = np.full(len(goals), -1, dtype=np.int64)
            pool = np.zeros((1, 1), dtype=np.int32)
            if has.any():
                pool, got = table.rows(goals[has])
                slots[has] = got
            return pool, slots[inverse.ravel()]
        pool, slots = table.held_slots(dst)
        if learn and self.learn_rows and (slots < 0).any():
            goals, first, wanted = np.unique(dst[slots < 0], return_index=True, return_counts=True)
            pick = goals[np.lexsort((first, -wanted))[: self.learn_rows]]
            t0 = time.perf_counter()
            table.rows(pick)
            self.stats["learn_seconds"] += time.perf_counter() - t0
            self.stats["learned"] += int(pick.size)
            pool, slots = table.held_slots(dst)
        return pool, slots

    def distances(self, src: np.ndarray, dst: np.ndarray, learn: bool = True) -> np.ndarray:
        """``(n,)`` int64 route lengths from cell ids ``src`` to cell ids ``dst``
        (paired); ``learn``: False to look at the rows held only."""
        src, dst = np.asarray(src, dtype=np.int64), np.asarray(dst, dtype=np.int64)
        cells = self.warehouse.cells.astype(np.int64)
        manhattan = np.abs(cells[src] - cells[dst]).sum(axis=1)
        if src.size == 0:
            self.last_held = np.zeros(0, dtype=bool)
            return manhattan
        pool, pair_slot = self._pair_slots(dst, learn)
        held = pair_slot >= 0
        out = np.empty(src.size, dtype=np.int64)
        if held.any():
            if self.group == 1:
                got = pool[pair_slot[held], src[held]].astype(np.int64)
            else:
                states = src[held, None] * self.group + np.arange(self.group)
                got = pool[pair_slot[held, None], states].min(axis=1).astype(np.int64)
            none = got >= np.iinfo(pool.dtype).max
            got[none] = self.far
            out[held] = got
            fine = ~none & (manhattan[held] > 0)
            if fine.sum() >= 4:
                self.ratio = float(got[fine].sum() / manhattan[held][fine].sum())
        out[~held] = np.ceil(manhattan[~held] * self.ratio).astype(np.int64)
        self.last_held = held
        self.stats["pairs"] += int(src.size)
        self.stats["from_table"] += int(held.sum())
        return out

    def between(self, robot_rc: np.ndarray, task_rc: np.ndarray) -> np.ndarray:
        """``distances`` for ``(row, col)`` cells: robots to tasks' first errands."""
        index = self.warehouse.index
        return self.distances(index[robot_rc[:, 0], robot_rc[:, 1]], index[task_rc[:, 0], task_rc[:, 1]])


def _candidates(robot_rc: np.ndarray, task_rc: np.ndarray, chain: np.ndarray, k: int,
                costs: RouteCosts | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each robot's ``k`` nearest tasks by Manhattan distance to the first
    errand: ``(robot index, task index, cost)`` arrays, ``k`` a robot, the
    cost the table's with ``costs``."""
    near = nearest(task_rc, robot_rc, k)
    k = near.shape[1]
    rows = np.repeat(np.arange(len(robot_rc), dtype=np.int64), k)
    cols = near.ravel()
    return rows, cols, _cost(robot_rc, task_rc, chain, rows, cols, costs)


def nearest(points_rc: np.ndarray, queries_rc: np.ndarray, k: int) -> np.ndarray:
    """``(len(queries_rc), min(k, len(points_rc)))`` int64: the indices of each
    query's ``k`` nearest points, by Manhattan distance (a k-d tree): what the
    task pools ask to find the robots a newly opened task might suit."""
    from scipy.spatial import cKDTree

    k = min(k, len(points_rc))
    _, near = cKDTree(points_rc).query(queries_rc, k=k, p=1)
    return np.asarray(near, dtype=np.int64).reshape(len(queries_rc), k)


def _cost(robot_rc: np.ndarray, task_rc: np.ndarray, chain: np.ndarray, rows: np.ndarray, cols: np.ndarray,
          costs: RouteCosts | None) -> np.ndarray:
    """The cost of the pairs ``(rows[i], cols[i])``: drive to the first errand plus the chain."""
    if costs is not None:
        return costs.between(robot_rc[rows], task_rc[cols]) + chain[cols]
    return np.abs(robot_rc[rows] - task_rc[cols]).sum(axis=1) + chain[cols]


@numba.njit(cache=True)
def _take_kernel(rows, cols, order, n_rows, n_cols, limit):  # pragma: no cover - compiled
    """The positions in ``order`` taken: a pair whose robot or task is already taken is skipped."""
    took_r = np.zeros(n_rows, np.bool_)
    took_t = np.zeros(n_cols, np.bool_)
    out = np.empty(min(limit, order.size), np.int64)
    n = 0
    for i in order:
        if n == limit:
            break
        r, t = rows[i], cols[i]
        if took_r[r] or took_t[t]:
            continue
        took_r[r] = True
        took_t[t] = True
        out[n] = i
        n += 1
    return out[:n]


def _take(rows: np.ndarray, cols: np.ndarray, order: np.ndarray, limit: int) -> list[tuple[int, int]]:
    """Pairs in ``order``, skipping a robot or a task already taken, until ``limit``."""
    took = _take_kernel(rows, cols, order.astype(np.int64), int(rows.max()) + 1, int(cols.max()) + 1, limit)
    return [(int(r), int(t)) for r, t in zip(rows[took].tolist(), cols[took].tolist(), strict=True)]


class GreedyAssigner:
    """The pairs of least cost first (see the module docstring).

    Args:
        k: candidate tasks a robot beyond ``dense_pairs``.
        dense_pairs: up to this many robot-task pairs, every pair is ranked.
        costs: the route table's distances (``RouteCosts``; None: Manhattan).
    """

    name = "greedy"
    nearest = staticmethod(nearest)

    def __init__(self, k: int = 16, dense_pairs: int = 200_000, costs: RouteCosts | None = None) -> None:
        self.k, self.dense_pairs, self.costs = int(k), int(dense_pairs), costs

    def pairs(self, robot_rc: np.ndarray, task_rc: np.ndarray, chain: np.ndarray) -> list[tuple[int, int]]:
        n, m = len(robot_rc), len(task_rc)
        if n == 0 or m == 0:
            return []
        if n * m <= self.dense_pairs:
            rows, cols = np.divmod(np.arange(n * m, dtype=np.int64), m)
            cost = _cost(robot_rc, task_rc, chain, rows, cols, self.costs)
            order = np.argsort(cost, kind="stable")
            return _take(rows, cols, order, min(n, m))
        rows, cols, cost = _candidates(robot_rc, task_rc, chain, self.k, self.costs)
        order = np.lexsort((cols, rows, cost))  # by cost, then robot, then task: the dense order's ties
        return _take(rows, cols, order, min(n, m))


class RoundRobinAssigner:
    """Robots in the order given take tasks in the order given (see the module docstring)."""

    name = "roundrobin"

    def pairs(self, robot_rc: np.ndarray, task_rc: np.ndarray, chain: np.ndarray) -> list[tuple[int, int]]:
        return [(i, i) for i in range(min(len(robot_rc), len(task_rc)))]


class MatchingAssigner:
    """The least total cost over each robot's ``k`` nearest tasks (see the module docstring).

    Args:
        k: candidate tasks a robot.
        costs: the route table's distances (``RouteCosts``; None: Manhattan).
    """

    name = "matching"
    nearest = staticmethod(nearest)

    def __init__(self, k: int = 16, costs: RouteCosts | None = None) -> None:
        self.k, self.costs = int(k), costs

    def pairs(self, robot_rc: np.ndarray, task_rc: np.ndarray, chain: np.ndarray) -> list[tuple[int, int]]:
        from scipy.sparse import coo_array
        from scipy.sparse.csgraph import min_weight_full_bipartite_matching

        n, m = len(robot_rc), len(task_rc)
        if n == 0 or m == 0:
            return []
        rows, cols, cost = _candidates(robot_rc, task_rc, chain, self.k, self.costs)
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
ASSIGNERS = {"greedy": GreedyAssigner, "matching": MatchingAssigner, "roundrobin": RoundRobinAssigner}


def make_assigner(name: str, costs: RouteCosts | None = None) -> Assigner:
    """The assigner called ``name`` (one of ``ASSIGNERS``), costing pairs by
    ``costs`` (the route table's; None: Manhattan)."""
    if name not in ASSIGNERS:
        raise ValueError(f"assign must be one of {', '.join(ASSIGNERS)}, got {name!r}")
    return RoundRobinAssigner() if name == "roundrobin" else ASSIGNERS[name](costs=costs)


kernel_cache.refresh(__name__, globals(), [])
