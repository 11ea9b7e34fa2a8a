"""Anytime lifelong planning over operations: EPIBT, then windowed LNS.

``OperationScheduler`` plans as ``LifelongScheduler`` does (windowed
searches against the reservations) and executes those plans by EPIBT over
short operations (``fleet.planners.epibt``), each robot's operations costed
to follow its plan where it can; the windowed LNS (``fleet.planners.lns``)
then improves the operations for as long as the step's budget lasts. Only
each robot's first action is executed; the next step plans again, each
robot's last plan first among its candidates where it still holds.

On a dense floor (robots on ``fleet.planners.guidance.DENSE`` of the free cells or
more, by default) the searches and the operations' costs also price each
move by its direction: crisscross lanes, every row and column one way,
alternately, a move against its lane a step more (``fleet.planners.guidance``),
so that robots meet head on less often.

Under a budget in seconds the windowed searches that make the plans stop by
60 % of it (by what a search has cost so far), so a dense floor, where
searches fail slowly, stays inside the step: the plans matter more there
than the LNS (``bench/anytime.py`` measures the share).
"""

from __future__ import annotations

import time

import numpy as np

from fleet.envs.dynamics import CLOCKWISE, COUNTER
from fleet.envs.maps import Warehouse
from fleet.planners.epibt import CALLS, continuations, epibt, operation_table
from fleet.planners.errors import SchedulerError
from fleet.planners.guidance import DENSE, LANE_COST, crisscross
from fleet.planners.lifelong import LifelongScheduler
from fleet.planners.lns import best_costs, lns, lns_bands
from fleet.planners.routes import RouteTable
from fleet.planners.tables import RouteSource

__all__ = ["OperationScheduler", "operation_table"]

_MASK = (1 << 63) - 1  # generator states stay int64
#: The share of a step's budget in seconds the windowed searches (the guide's plans) may take.
_SEARCH_SHARE = 0.6


# ---------------------------------------------------------------- scheduler
class OperationScheduler(LifelongScheduler):
    """Lifelong planning whose plans are executed by EPIBT over operations,
    improved by windowed LNS.

    ``LifelongScheduler`` plans every robot ``window`` steps ahead (WHCA*
    over the reservations, in the turn model over headings); here those
    plans guide, and EPIBT decides: each robot's operations cost as the
    module's docstring says, ``penalty`` more for one that leaves the next
    ``depth`` cells of its plan, so a robot follows its plan where it can,
    and where it cannot (a robot in the way that must turn first, a plan
    broken by a delay) it chooses the best operation that is free, asking the
    robots in its way to choose theirs first. The windowed LNS then improves
    the operations with the step's budget. In the turn model the world's
    actions come out too (``actions``), so that a robot planned to turn turns.

    Args:
        warehouse, table, window, replan, stuck_window, seed, motion,
            turn_table: as ``LifelongScheduler``'s.
        depth: actions per operation (default 3 turning, 2 grid).
        step_budget: seconds of planning a step may take, all told, counted
            from ``step``'s ``started`` (the LNS improves until then); None
            for none.
        step_iterations: LNS neighbourhoods a step (reproducible, unlike a
            budget in seconds); None for none. With neither, no LNS.
        neighbourhood: robots per LNS neighbourhood.
        penalty: the cost of leaving the plan's path, in steps.
        threads: bands of rows the LNS works on at once, a thread each
            (numba's; on a map of fewer than ``threads * (2 * depth + 2)``
            rows, one). The plan depends on it, not on the machine's cores:
            with fewer cores the bands take turns.
        lanes: guidance (``fleet.planners.guidance.crisscross``): what a move
            against its lane costs, in steps, in the windowed searches and
            the operations' costs; 0 for none. None (the default) lays lanes
            of ``LANE_COST`` where the fleet fills ``DENSE`` of the free
            cells (decided at ``reset``), none below; ``lane_cost`` says which.

    Attributes:
        actions: after each step, every robot's action in the world's codes
            (``fleet.envs.dynamics``: the turn model's ``FORWARD``, ``CLOCKWISE``,
            ``COUNTER``, ``TURN_WAIT``; the grid's moves 0-3 and ``WAIT``).
        stats: ``LifelongScheduler``'s and ``chosen`` (robots EPIBT chose for
            at the top of a chain), ``inherited`` (choices asked for by
            another robot: priority inheritance), ``no_operation`` (choices
            that found no free operation), ``choices``, ``lns_tried``,
            ``lns_kept`` (neighbourhoods tried and kept), ``lns_saved``
            (windowed cost saved), ``cost`` (the windowed cost, summed over
            the steps).

    >>> from fleet.envs.maps import load_map
    >>> from fleet.planners.routes import RouteTable
    >>> w = load_map("seed")
    >>> s = OperationScheduler(w, RouteTable(w), step_iterations=10, seed=0)
    >>> cells = [w.cell_id((5, 0)), w.cell_id((5, 10))]
    >>> goals = [w.cell_id((5, 9)), w.cell_id((5, 1))]
    >>> [w.cell(c) for c in s.step(cells, goals)]
    [(5, 1), (5, 9)]
    """

    #: ``step`` sets ``actions``, the world's actions, and counts its budget from ``started``
    plans_actions = True

    def __init__(self, warehouse: Warehouse, table: RouteSource, *, window: int = 32, replan: int = 16,
                 depth: int | None = None, step_budget: float | None = None, step_iterations: int | None = None,
                 neighbourhood: int = 8, penalty: float = 10.0, threads: int = 2, lanes: float | None = None,
                 stuck_window: int = 20, seed: int = 0, motion: str = "grid",
                 turn_table: RouteTable | None = None) -> None:
        if step_budget is not None and (isinstance(step_budget, bool) or not isinstance(step_budget, (int, float))
                                        or not 0 < step_budget < 1e6):
            raise SchedulerError(f"step_budget must be a number of seconds above 0, got {step_budget!r}")
        if step_iterations is not None and (isinstance(step_iterations, bool) or not isinstance(step_iterations, int)
                                            or step_iterations < 0):
            raise SchedulerError(f"step_iterations must be a whole number >= 0, got {step_iterations!r}")
        if step_budget is not None and step_iterations is not None:
            raise SchedulerError("give a step budget in seconds or in iterations, not both")
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise SchedulerError(f"threads must be a whole number >= 1, got {threads!r}")
        if lanes is not None and (isinstance(lanes, bool) or not isinstance(lanes, (int, float))
                                  or not 0 <= lanes < 1e6):
            raise SchedulerError(f"lanes must be a cost in steps >= 0 (0: none), got {lanes!r}")
        if not (isinstance(neighbourhood, int) and neighbourhood >= 2):
            raise SchedulerError(f"neighbourhood must be a whole number >= 2, got {neighbourhood!r}")
        d = 3 if depth is None and motion == "turn" else 2 if depth is None else depth
        if not (isinstance(d, int) and 1 <= d <= 5):
            raise SchedulerError(f"depth must be 1 to 5 actions, got {depth!r}")
        self.depth = d
        self.step_budget = None if step_budget is None else float(step_budget)
        self.step_iterations = step_iterations
        self.neighbourhood = neighbourhood
        self.penalty = float(penalty)
        self.threads = threads
        self.lanes = None if lanes is None else float(lanes)
        self._table = operation_table(motion, d)
        self._cont = continuations(self._table[0], self._table[1], self._table[3])
        self._chunk = 16  # LNS neighbourhoods per kernel call under a budget in seconds (adapted)
        self._per_iteration = 0.0
        super().__init__(warehouse, table, window=window, replan=replan, stuck_window=stuck_window, seed=seed,
                         motion=motion, turn_table=turn_table)
        rows_of = np.asarray(warehouse.cells)[:, 0]
        # the first cell id on row r or below (ids run row by row), r = 0 .. H
        self._row_start = np.searchsorted(rows_of, np.arange(warehouse.kinds.shape[0] + 1)).astype(np.int64)

    def reset(self, n_robots: int) -> None:
        super().reset(n_robots)
        n, depth = int(n_robots), self.depth
        self._op_of = np.full(n, -1, dtype=np.int64)
        self._ops_plan = np.zeros((n, depth + 1), dtype=np.int64)
        self._cost = np.zeros(n, dtype=np.float64)
        self._best_cost = np.zeros(n, dtype=np.float64)
        self._occ = np.full((depth + 1, self.n_cells), -1, dtype=np.int64)
        self._turned_from = np.full(n, -1, dtype=np.int64)  # the heading each robot turned from last step (-1: none)
        self._moved_at = np.zeros(n, dtype=np.int64)  # the last step each robot moved (or was at work or at rest)
        self._last_cells = np.full(n, -1, dtype=np.int64)
        self._per_search = None  # the seconds a windowed search takes (a running mean), None before the first
        cost = self.lanes if self.lanes is not None else LANE_COST if n >= DENSE * self.n_cells else 0.0
        self.lane_cost = float(cost)  # the lanes' cost in force (0: none)
        self._lanes = crisscross(self.w, cost) if cost > 0 else None
        #: the kernels' ``free_cost``: what ending on a cell costs a robot with no goal, then the guidance
        self._op_costs = np.concatenate([self._free_cost.astype(np.float64),
                                         np.zeros(4 * self.n_cells) if self._lanes is None else self._lanes])
        self._prefer = np.full(n, -1, dtype=np.int64)  # each robot's last operation gone on with (-1: none)
        self._lns_state = int(self.rng.integers(1, 1 << 62))
        self.actions = np.zeros(0, dtype=np.int64)
        self.stats.update({"chosen": 0, "inherited": 0, "no_operation": 0, "choices": 0, "lns_tried": 0,
                           "lns_kept": 0, "lns_saved": 0.0, "cost": 0.0})
        self.seconds["lns"] = 0.0

    def _deadlocked(self, t: int) -> bool:
        """A deadlock is broken only where the fleet stands still: more than
        half of it has not moved for half the stuck window. On a dense floor
        most robots that make no progress are still moving, and breaking that
        churn, every priority drawn afresh, costs tasks (``bench/churn.py``
        counts the robots that stand still); gridlock, most of the fleet
        still, is broken as before."""
        still = int(np.count_nonzero(t - self._moved_at >= max(1, self.stuck_window // 2)))
        return still * 2 > len(self._moved_at)

    def _plan(self, *args) -> None:
        """``LifelongScheduler``'s windowed searches, timed: what a search
        costs feeds ``_search_budget``."""
        before, t0 = int(self._counts[0]), time.perf_counter()
        super()._plan(*args)
        searched = int(self._counts[0]) - before
        if searched > 0:
            per = (time.perf_counter() - t0) / searched
            self._per_search = per if self._per_search is None else 0.8 * self._per_search + 0.2 * per

    def _search_budget(self, budget: int, started: float) -> int:
        """Under a budget in seconds, the windowed searches stop by
        ``_SEARCH_SHARE`` of it (by what a search has cost so far), so that
        EPIBT and the LNS have the rest: a dense floor, where searches fail
        slowly, no longer runs over the step's budget."""
        if self.step_budget is None or self._per_search is None:
            return budget
        left = _SEARCH_SHARE * self.step_budget - (time.perf_counter() - started)
        return max(1, min(budget, int(left / self._per_search)))

    def _guide(self, cells: np.ndarray, t: int) -> np.ndarray:
        """``(n, depth + 2)``: columns ``0 .. depth``, each robot's plan's cells
        from ``t`` on (its last cell past the plan's end), ``-1`` for a robot
        with no plan; column ``depth + 1``, the heading it turned from last
        step (``-1``: it did not turn), which ``fleet.planners.epibt.op_cost`` charges
        ``FLIP_COST`` for turning back to. (One array, so the kernels that
        pass the guide on carry both.)"""
        n, depth = len(cells), self.depth
        k = (t - self._t0)[:, None] + np.arange(depth + 1)[None, :]
        length = self._len[:, None]
        at = self._path[np.arange(n)[:, None], np.clip(np.minimum(k, length - 1), 0, self.window)]
        guide = np.where(self._kind[:, None] == 1, at, -1)  # 1: _PATH
        guide[self._kind == 3] = cells[self._kind == 3, None]  # 3: _WORK, held where it stands
        guide[(guide[:, 0] != cells) & (guide[:, 0] >= 0)] = -1  # off its plan already
        return np.ascontiguousarray(np.column_stack([guide, self._turned_from]), dtype=np.int64)

    def _execute(self, cells, goals, working, order, preferred, tie, pool, rows, big, turn_rows, t,
                 started) -> np.ndarray:
        t_in = time.perf_counter() if started is None else float(started)
        self._moved_at[(cells != self._last_cells) | working | (goals < 0)] = t  # at work or at rest: not still
        self._last_cells = cells.copy()
        n = len(cells)
        turn = self.motion == "turn"
        heads = self._headings if turn else np.zeros(n, dtype=np.int64)
        cpool, crows, cbig = turn_rows if turn else (pool, rows, big)
        crows = np.where(goals < 0, -1, crows)
        dirs, opheads, first, count, wait = self._table
        # The last step's operation, gone on with, is first among equals where the robot did its first step.
        prefer = np.where(self._ops_plan[:, 1] == cells, self._prefer, -1)
        guide = self._guide(cells, t)
        stats = np.zeros(4, dtype=np.int64)
        args = (cells, heads, goals, crows, cpool, cbig, 4 if turn else 1, self._nbr, dirs, opheads, count)
        epibt(*args, wait, self._op_costs, guide, self.penalty, tie, prefer, order, working, self._occ,
               self._op_of, self._ops_plan, self._cost, stats, CALLS)
        for key, v in zip(("chosen", "inherited", "no_operation", "choices"), stats.tolist(), strict=True):
            self.stats[key] += v
        t_lns = time.perf_counter()
        self._improve(t_in, args, guide, working)
        self.seconds["lns"] += time.perf_counter() - t_lns
        self.stats["cost"] += float(self._cost[~working].sum())
        self._prefer = self._cont[heads, self._op_of]
        self.actions = first[heads, self._op_of]
        if turn:
            turning = (self.actions == CLOCKWISE) | (self.actions == COUNTER)
            self._turned_from = np.where(turning, heads, -1)
        return self._ops_plan[:, 1].copy()

    def _bands(self, state: int) -> tuple[np.ndarray, np.ndarray]:
        """The LNS's bands of cell ids for this call, one per thread: rows
        split at lines drawn from ``state`` (so that no row stays at a
        band's edge), each band ``depth`` rows short of a line on either
        side, so no robot's operation in one band reaches a cell an
        operation from another can (they are ``depth`` moves long)."""
        h, d, k = len(self._row_start) - 1, self.depth, self.threads
        if k == 1 or h < k * (2 * d + 2):
            return np.array([0], dtype=np.int64), np.array([self.n_cells], dtype=np.int64)
        span = h / k
        shift = ((state % 1024) / 1024.0 - 0.5) * span  # the lines move from call to call
        lines = [int(span * b + shift) for b in range(1, k)]
        lo = [0] + [self._row_start[min(h, r + d)] for r in lines]
        hi = [self._row_start[max(0, r - d)] for r in lines] + [self.n_cells]
        return np.array(lo, dtype=np.int64), np.array(hi, dtype=np.int64)

    def _lns_call(self, iterations: int, args, guide, working, stats) -> None:
        """One call of the LNS kernels: ``iterations`` neighbourhoods in all
        (one thread: ``_lns`` over the map; more: ``_lns_bands``, shared
        between the bands)."""
        more = (self._op_costs, guide, self.penalty, working, self._occ, self._op_of, self._ops_plan, self._cost,
                self._best_cost)
        lo, hi = self._bands(self._lns_state)
        if len(lo) == 1:
            self._lns_state = int(lns(iterations, self._lns_state, self.neighbourhood, *args, *more, stats[0], 0,
                                       self.n_cells)) & _MASK
            return
        seeds = np.array([(self._lns_state * (2 * b + 1) + 0x9E3779B97F4A7C15 * b) & _MASK | 1
                          for b in range(len(lo))], dtype=np.int64)
        lns_bands(-(-iterations // len(lo)), seeds, self.neighbourhood, *args, *more, stats, lo, hi)
        x = 0
        for v in seeds.tolist():
            x ^= v
        self._lns_state = x & _MASK | 1

    def _improve(self, t_in, args, guide, working) -> None:
        """Windowed LNS for ``step_iterations`` neighbourhoods, or until the
        step's budget is spent (less a reserve for the step's last work)."""
        if self.step_iterations is None and self.step_budget is None or self.step_iterations == 0:
            return
        best_costs(*args, self._op_costs, guide, self.penalty, working, self._best_cost)
        stats = np.zeros((self.threads, 3), dtype=np.float64)
        if self.step_iterations is not None:
            self._lns_call(self.step_iterations, args, guide, working, stats)
        else:
            # The rest of the step (the flow counts, the actions, the caller's
            # own work) needs a little time: the LNS stops that much earlier.
            deadline = t_in + self.step_budget - min(0.004 + 1e-6 * len(working), 0.2 * self.step_budget)
            chunk = self._chunk
            while time.perf_counter() + self._per_iteration * chunk < deadline:
                now = time.perf_counter()
                self._lns_call(chunk, args, guide, working, stats)
                self._per_iteration = max((time.perf_counter() - now) / chunk, 1e-7)
                chunk = int(min(4096, max(1, 0.002 / self._per_iteration)))  # about 2 ms a call
            self._chunk = chunk
        stats = stats.sum(axis=0)
        self.stats["lns_tried"] += int(stats[0])
        self.stats["lns_kept"] += int(stats[1])
        self.stats["lns_saved"] += float(stats[2])
