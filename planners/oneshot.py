"""One-shot planning at scale: every robot from its start to its own goal, then parked there.

Prioritised planning (Erdmann and Lozano-Perez 1987; cooperative A*, Silver
2005): robots plan one after another, each by safe interval path planning
(``fleet.planners.sipp``, Phillips and Likhachev 2011) against the occupied
intervals of those before it (``fleet.planners.intervals``), the heuristic being
the shared route table's cost-to-go. A robot's last cell is held for ever,
so it can always stay there; cells are held over runs of time and a move is
refused when it would swap with a robot coming the other way.

* **Order**: shorter trips first. A robot parked early at its goal costs the
  others a short detour, while a goal that a later robot still has to cross
  keeps its owner waiting.
* **Cores**: robots are searched for sixteen at a time, a share on each
  core (``fleet.planners.sipp.sipp_batch``), against the table as it stands;
  their paths are held in priority order, and one that meets a path held
  before it in the same batch is searched again alone. The batch, not the
  number of cores, decides the plan.
* **Failure**: a robot with no path is repaired as MAPF-LNS2 (Li et al.
  2022) repairs a colliding plan: it plans with the others' paths as soft
  constraints (``fleet.planners.soft``), the robots its path meets are
  lifted off the table (a collision with a robot lifted before costs more),
  and they plan again after it; a repair that leaves more than one robot
  without a path is undone. Then, or where the soft search gives up, the
  robots in its way on its learned route are lifted instead; a robot left
  without a path queues up again at the end. If that fails, it goes first
  next time (priority boosting) and planning starts over, until a
  quarter of the time limit has passed (a round may run to 40 %); then LaCAM
  (``fleet.planners.lacam``), a complete search over joint configurations, finds a
  plan or proves there is none.
* **Improvement** (``improve``): large-neighbourhood search on the sum of
  costs (MAPF-LNS, Li et al. 2021), from whichever plan came first: take a
  delayed robot and the robots in the way of its learned route, or a random
  group, replan them in a random order, each within what it may cost for
  the group to come out cheaper, keep the result if it is. A plan from
  LaCAM is refined by LaCAM* first, up to the end of the improvement time.

The sum of costs counts each robot's last arrival at its goal.
"""

from __future__ import annotations

import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numba
import numpy as np

from fleet.envs.errors import FleetError
from fleet.envs.maps import Cell, Warehouse
from fleet.planners import soft
from fleet.planners.errors import SchedulerError
from fleet.planners.intervals import FOREVER, IntervalTable, occupant, path_free
from fleet.planners.lacam import NoSolution, lacam
from fleet.planners.route_spreading import scatter
from fleet.planners.sipp import FOUND, GROW, NO_BOUND, SippBatchSpace, SippSpace, sipp, sipp_batch
from fleet.planners.tables import RouteSource

__all__ = ["Plan", "PlanPaths", "Scheduler", "UnsolvableError"]


class UnsolvableError(SchedulerError):
    """An instance that no plan can solve (names the reason and the robots)."""


class PlanPaths(Sequence):
    """The paths of a plan, one per robot, each a tuple of ``(row, col)``
    cells from time 0 to the makespan (parked at its goal once there).

    Held as one int32 array of cell ids, each path only up to its arrival,
    a path becoming tuples only when it is read: 10,000 paths of makespan
    483 take 12.7 MiB, where tuples of tuples padded to the makespan took
    338 MiB (``python bench/oneshot.py --paths-memory``).
    ``cell_ids(i)`` gives it as ids, unpadded.
    """

    def __init__(self, ids: np.ndarray, ends: np.ndarray, makespan: int, cells: np.ndarray) -> None:
        self._ids, self._ends, self.makespan, self._cells = ids, ends, int(makespan), cells

    @classmethod
    def of(cls, paths: Sequence[np.ndarray], makespan: int, cells: np.ndarray) -> PlanPaths:
        ends = np.cumsum([len(p) for p in paths], dtype=np.int64)
        ids = np.concatenate(paths).astype(np.int32) if len(paths) else np.zeros(0, dtype=np.int32)
        return cls(ids, ends, makespan, cells)

    def __len__(self) -> int:
        return len(self._ends)

    def cell_ids(self, i: int) -> np.ndarray:
        """Robot ``i``'s cell ids from time 0 to its last arrival (read-only)."""
        lo = int(self._ends[i - 1]) if i > 0 else 0
        view = self._ids[lo : int(self._ends[i])]
        view.flags.writeable = False
        return view

    def __getitem__(self, i):
        if isinstance(i, slice):
            return tuple(self[k] for k in range(*i.indices(len(self))))
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"robot {i} of {n}")
        p = self.cell_ids(i % n)
        full = np.concatenate([p, np.full(self.makespan + 1 - len(p), p[-1], dtype=np.int32)])
        return tuple(map(tuple, self._cells[full].tolist()))

    def __eq__(self, other) -> bool:
        if isinstance(other, PlanPaths):
            return (self.makespan == other.makespan and np.array_equal(self._ends, other._ends)
                    and np.array_equal(self._ids, other._ids))
        if isinstance(other, Sequence):
            return len(self) == len(other) and all(a == tuple(map(tuple, b)) for a, b in zip(self, other, strict=True))
        return NotImplemented

    __hash__ = None

    def __repr__(self) -> str:
        return f"PlanPaths(robots={len(self)}, makespan={self.makespan})"


@dataclass(frozen=True)
class Plan:
    """A one-shot plan: one path of cells per robot, index = time step
    (``paths[i][t]``, a ``PlanPaths``)."""

    paths: PlanPaths
    solved: bool
    sum_of_costs: int
    makespan: int
    seconds: float
    lower_bound: int
    reason: str = ""
    stats: dict = field(default_factory=dict, compare=False)

    def __repr__(self) -> str:
        return (
            f"Plan(robots={len(self.paths)}, solved={self.solved}, sum_of_costs={self.sum_of_costs}, "
            f"makespan={self.makespan}, lower_bound={self.lower_bound})"
        )


def _arrival(path: Sequence[int] | np.ndarray, goal: int) -> int:
    """Time of the last arrival at ``goal`` (the path stays there afterwards)."""
    t = len(path) - 1
    while t > 0 and path[t - 1] == goal:
        t -= 1
    return t


def _compact_neighbors(w: Warehouse) -> tuple[np.ndarray, np.ndarray]:
    """``nb[c, :deg[c]]``: the distinct cells one move from ``c`` (no shelf, not ``c``)."""
    nb = np.full((w.n_cells, 4), -1, dtype=np.int32)
    deg = np.zeros(w.n_cells, dtype=np.int32)
    for c, row in enumerate(w.neighbors.tolist()):
        ways = [v for v in dict.fromkeys(row) if v != w.shelf and v != c]
        nb[c, : len(ways)] = ways
        deg[c] = len(ways)
    return nb, deg


class Scheduler:
    """One-shot planning: every robot to its own goal, then parked there.

    Args:
        warehouse: the map.
        table: the shared routes (a ``fleet.planners.routes.RouteTable`` or a
            ``QTable`` of this map); its cost-to-go guides the search.
        seed: seeds tie-breaking, restarts and the improvement; one seed
            gives one plan.

    >>> from fleet.envs.maps import load_map
    >>> from fleet.planners.routes import RouteTable
    >>> w = load_map("seed")
    >>> starts, goals = [(5, 0), (5, 10)], [(5, 10), (5, 0)]
    >>> plan = Scheduler(w, RouteTable(w)).solve(starts, goals)
    >>> plan.solved, plan.lower_bound, plan.sum_of_costs >= plan.lower_bound
    (True, 20, True)
    """

    #: Weighted SIPP (f = g + inflate * h): each path at most 5 % longer than
    #: the robot's best against the reservations, found with far fewer
    #: expansions on the plateaus of equally short grid routes.
    inflate = 1.05

    #: Time steps a collision is worth to the soft-constraint search of a
    #: repair (``fleet.planners.soft``), times one more for each time the robot
    #: hit has already been lifted: a detour shorter than that is preferred.
    penalty = 16.0

    #: Robots searched for at once in prioritised planning, on every core
    #: (``sipp_batch``); the plan depends on this, not on the cores.
    batch = 16

    #: Groups large-neighbourhood search replans at most (None: up to the
    #: deadline alone); a count makes the improved plan independent of the clock.
    lns_rounds: int | None = None

    #: Weight of the soft-constraint search's heuristic: greedy, for it runs
    #: where the exact search ran out of budget.
    soft_inflate = 2.0

    def __init__(self, warehouse: Warehouse, table: RouteSource, seed: int = 0) -> None:
        if table.warehouse.content_hash != warehouse.content_hash:
            raise SchedulerError("the Q-table was trained on another map")
        self.w = warehouse
        self.table = table
        self.n_cells = warehouse.n_cells
        self._nb, self._deg = _compact_neighbors(warehouse)
        self.rng = np.random.default_rng(seed)
        # Random tie-breaking between equally good cells spreads traffic over
        # equally short routes instead of sending everybody the same way.
        self._tie = self.rng.random(self.n_cells)
        self._space = SippSpace()
        self._soft_space = soft.SoftSpace()
        self._batch_space = SippBatchSpace(max(1, numba.get_num_threads()), self.batch)
        self._clashes = 0  # paths of a batch that met an earlier one of the same batch
        self._stop = False  # a Ctrl-C came (``solve``): stop and hand back the best plan
        self._stop_flag = np.zeros(1, np.int8)  # the same, for a LaCAM search under way

    # ------------------------------------------------------------ search
    def _search(self, res: IntervalTable, i: int, scale: int = 1, bound: int = NO_BOUND) -> np.ndarray | None:
        """SIPP for robot ``i`` against ``res``; None when there is no path
        within ``scale`` times its budget of expansions, arriving by ``bound``."""
        while True:
            status, path = sipp(res.view, self._nb, self._deg, int(self._s[i]), int(self._g[i]), self._pool,
                                int(self._rows[i]), self._weight, self._tie, scale * int(self._cap[i]),
                                self._space.work, bound)
            if status != GROW:
                return path if status == FOUND else None
            self._space.grow()

    def _soft(self, res: IntervalTable, i: int) -> np.ndarray | None:
        """Robot ``i``'s cheapest path against ``res`` with collisions allowed at a cost
        (``fleet.planners.soft``); None when the search ran out of room."""
        best = int(self._best[i])
        while True:
            status, path = soft.soft_path(res.view, self._nb, self._deg, int(self._s[i]), int(self._g[i]),
                                          self._pool, int(self._rows[i]), self._hit_cost, self.penalty,
                                          self.soft_inflate, self._tie, 2 * best + 64, 1 << 16,
                                          self._soft_space.work)
            if status != soft.GROW:
                return path if status == soft.FOUND else None
            self._soft_space.grow()

    # ------------------------------------------------------------- solve
    def solve(
        self,
        starts: Sequence[Cell],
        goals: Sequence[Cell],
        time_limit: float = 30.0,
        improve: float | None = 0.0,
        progress: Callable[[str, int, int, float], None] | None = None,
    ) -> Plan:
        """Plan every robot from its start to its goal.

        Args:
            starts, goals: one cell each per robot.
            time_limit: seconds for the whole search.
            improve: seconds (from the start) until which the first plan is
                improved by large-neighbourhood search; ``None``: up to the
                time limit; 0: return the first plan.
            progress: called with ``(what, sum of costs, lower bound,
                seconds)`` each time the best plan so far changes: ``first``
                (the first plan; LaCAM's is reported from inside its search),
                ``lacam*`` (LaCAM*'s refinement of it, cheaper), ``exact``
                (the exact round's, cheaper) and ``lns`` (an improvement kept).

        Returns:
            a ``Plan``; ``solved`` False (with the ``reason``) when no plan
            was found in time or LaCAM proved that none exists. A Ctrl-C
            (SIGINT, in the main thread) stops the search and hands back the
            best plan found so far (``stats["interrupted"]``); a second one
            stops at once (``KeyboardInterrupt``), even in a LaCAM search
            (which looks for a signal every few milliseconds).

        Raises:
            UnsolvableError: two robots with one start or one goal, a goal no
                robot can reach from its start (names the robots).
            SchedulerError: as many starts as goals are needed.
        """
        self._stop = False
        self._stop_flag[0] = 0
        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGINT, self._interrupt)
        try:
            return self._solve(starts, goals, time_limit, improve, progress or (lambda *_: None))
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)

    def _interrupt(self, signum, frame) -> None:
        """The first Ctrl-C: stop at the next check and hand back the best plan; the second: stop now."""
        if self._stop:
            raise KeyboardInterrupt
        self._stop = True
        self._stop_flag[0] = 1

    def _solve(self, starts, goals, time_limit, improve, progress) -> Plan:
        t_start = time.perf_counter()
        s_ids, g_ids = self._load(starts, goals)
        if not s_ids:
            return self._plan([], [], True, t_start, 0, {"method": "prioritised", "repairs": 0})
        lb = int(self._best.sum())
        until = t_start + (time_limit if improve is None else min(time_limit, improve))
        deadline = t_start + time_limit
        order = self._order()
        self._weight = self.inflate
        self._repairs = 0
        paths, res, attempts = self._first_plan(order, t_start, time_limit)
        method = "prioritised"
        if paths is None and self._stop:
            stats = {"attempts": attempts, "repairs": self._repairs, "method": method, "interrupted": True}
            return self._plan([[s] for s in s_ids], g_ids, False, t_start, lb, stats, "interrupted before a plan")
        first = None
        if paths is None:
            method = "lacam"

            def found(soc: int) -> None:  # LaCAM's first plan, before LaCAM* refines it
                nonlocal first
                first = (soc, time.perf_counter() - t_start)
                progress("first", soc, lb, first[1])

            paths, reason = self._complete(deadline, until, found)
            if paths is None:
                stats = {"attempts": attempts, "repairs": self._repairs, "method": method}
                return self._plan([[s] for s in s_ids], g_ids, False, t_start, lb, stats, reason)
            res = IntervalTable(self.n_cells)
            for i, p in enumerate(paths):
                res.reserve_path(i, p, park=True)
        soc = sum(len(p) - 1 for p in paths)
        if first is None:
            first = (soc, time.perf_counter() - t_start)
            progress("first", soc, lb, first[1])
        elif soc < first[0]:
            progress("lacam*", soc, lb, time.perf_counter() - t_start)
        # With time to improve: one more round of exact searches in the same
        # order (the inflated first plan is fast, the exact one often
        # cheaper, not always), then LNS with exact searches on the cheaper.
        self._weight = 1.0
        exact = None
        if method == "prioritised" and self.inflate != 1.0 and time.perf_counter() < until and not self._stop:
            exact, res2, _ = self._prioritised(order, until)
            if exact is not None and sum(len(p) - 1 for p in exact) < soc:
                paths, res = exact, res2
                soc = sum(len(p) - 1 for p in paths)
                progress("exact", soc, lb, time.perf_counter() - t_start)
        tried, kept = self._improve(paths, res, until, lambda c: progress("lns", c, lb, time.perf_counter() - t_start))
        stats = {"attempts": attempts, "repairs": self._repairs, "method": method,
                 "first_sum_of_costs": first[0], "first_seconds": round(first[1], 4),
                 "exact_round": exact is not None, "lns_iterations": tried, "lns_accepted": kept,
                 "interrupted": self._stop}
        return self._plan(paths, g_ids, True, t_start, lb, stats)

    def _load(self, starts: Sequence[Cell], goals: Sequence[Cell]) -> tuple[list[int], list[int]]:
        """The robots' start and goal ids, checked, and what the searches read
        of them: their cost-to-go rows, each one's shortest trip, and each
        one's search budget. Raises as ``solve`` says."""
        w = self.w
        s_ids = [w.cell_id(tuple(s), what=f"start of robot {i}") for i, s in enumerate(starts)]
        g_ids = [w.cell_id(tuple(g), what=f"goal of robot {i}") for i, g in enumerate(goals)]
        if len(s_ids) != len(g_ids):
            raise SchedulerError(f"{len(s_ids)} starts but {len(g_ids)} goals")
        self._check_solvable(s_ids, g_ids)
        if not s_ids:
            return s_ids, g_ids
        try:
            self._pool, rows = self.table.rows(g_ids)
        except FleetError as exc:
            raise SchedulerError(f"goals: {exc}") from None
        self._rows = np.asarray(rows, dtype=np.int64)
        self._s = np.asarray(s_ids, dtype=np.int64)
        self._g = np.asarray(g_ids, dtype=np.int64)
        self._best = self._pool[self._rows, self._s].astype(np.int64)  # each robot's shortest trip
        # A search that fails explores everything it can reach, which at
        # thousands of robots costs as much as a hundred that succeed: the
        # budget grows with the trip, not with the map.
        self._cap = np.minimum(4 * self.n_cells, 64 * (self._best + 16))
        return s_ids, g_ids

    def _first_plan(self, order: list[int], t_start: float, time_limit: float):
        """Prioritised planning, the robot that failed moved to the front of
        ``order`` each time, for 40 % of the time at most (what it cannot
        solve by then goes to LaCAM, whose plan LNS then improves):
        ``(paths or None, reservations, attempts)``."""
        n = len(order)
        attempts = 0
        give_up = t_start + 0.4 * time_limit
        while True:
            attempts += 1
            paths, res, failed = self._prioritised(order, give_up)
            if paths is not None or failed is None or self._stop:
                break
            now = time.perf_counter()
            if now - t_start > time_limit * 0.25 or attempts >= 4 * n + 4:
                break
            order.remove(failed)
            order.insert(0, failed)
        return paths, res, attempts

    def _order(self) -> list[int]:
        """The first priority order: shortest trip first."""
        return sorted(range(len(self._s)), key=lambda i: (self._best[i], i))

    def _prioritised(self, order, deadline):
        """One round of prioritised planning in ``order``: ``(paths, table, None)``,
        or ``(None, table, the first robot that found no path)``, or ``(None, table,
        None)`` when the deadline passed.

        Every robot is either planned (its path held, its goal for ever) or
        waiting for its turn, holding its start at t=0 only. A robot with no
        path is repaired (``_repair``); robots that repair leaves without a
        path queue up again at the end, up to three times each."""
        s = self._s
        n = len(order)
        res = IntervalTable(self.n_cells, capacity=64 * n)
        for i in range(n):
            res.reserve_path(i, s[i : i + 1])
        paths: list[np.ndarray | None] = [None] * n
        queue = deque(order)
        again = np.zeros(n, dtype=np.int64)
        self._hit_cost = np.ones(n, dtype=np.float64)
        failed: list[int] = []
        k = 0
        while queue:
            batch = self._batch(queue, res, paths)
            for i in batch:
                if paths[i] is not None:
                    continue  # planned by the batch's search
                if not self._plan_one(i, res, paths):
                    self._repairs += 1
                    failed.append(i)
                    left = self._lift(i, res, paths)
                    if left is None:
                        left = self._repair(i, res, paths)
                    for j in left:
                        again[j] += 1
                        if again[j] > 3:
                            return None, res, failed[0]
                        queue.append(j)
            k += len(batch)
            if k >= 64 and (self._stop or time.perf_counter() > deadline):
                return None, res, None
            k %= 64
        return paths, res, None

    def _batch(self, queue: deque, res: IntervalTable, paths: list) -> list[int]:
        """The next ``batch`` waiting robots of ``queue``, each searched for at
        once on every core against the table as it stands
        (``fleet.planners.sipp.sipp_batch``); those whose paths meet none of
        the batch's earlier ones are held, in queue order. The others are
        left to plan one by one."""
        batch: list[int] = []
        while queue and len(batch) < self.batch:
            i = queue.popleft()
            if paths[i] is None:
                batch.append(i)
        if len(batch) < 2:
            return batch
        s, space = self._s, self._batch_space
        for i in batch:
            res.release_path(i, s[i : i + 1])
        ids = np.asarray(batch, dtype=np.int64)
        while True:
            sipp_batch(res.view, self._nb, self._deg, s[ids], self._g[ids], self._pool, self._rows[ids],
                       self._weight, self._tie, self._cap[ids], space.work, space.paths, space.lens, space.status,
                       np.full(len(batch), NO_BOUND, dtype=np.int64))
            if not (space.status[: len(batch)] == GROW).any():
                break
            space.grow()
        for i in batch:
            res.reserve_path(i, s[i : i + 1])
        for b, i in enumerate(batch):
            if space.status[b] != FOUND:
                continue
            path = space.paths[b, : space.lens[b]]
            res.release_path(i, s[i : i + 1])
            if path_free(res.view, path):
                path = path.copy()
                res.reserve_path(i, path, park=True)
                paths[i] = path
            else:
                self._clashes += 1
                res.reserve_path(i, s[i : i + 1])
        return batch

    def _plan_one(self, i, res, paths, scale: int = 1) -> bool:
        """Plan waiting robot ``i`` against the table; False (and still waiting) if it finds no path."""
        s = self._s
        res.release_path(i, s[i : i + 1])
        path = self._search(res, i, scale)
        if path is None:
            res.reserve_path(i, s[i : i + 1])
            return False
        res.reserve_path(i, path, park=True)
        paths[i] = path
        return True

    def _lift(self, i, res, paths) -> list[int] | None:
        """MAPF-LNS2's repair, in prioritised planning: plan waiting robot
        ``i`` with collisions allowed at a cost (``_soft``), lift the robots
        its path collides with off the table (they wait again, and a
        collision with them costs more from now on) and hold the path.
        Returns the robots lifted, to plan again after it; None when the
        search gave up."""
        s = self._s
        res.release_path(i, s[i : i + 1])
        path = self._soft(res, i)
        if path is None:
            res.reserve_path(i, s[i : i + 1])
            return None
        hit = [int(j) for j in soft.victims(res.view, path) if paths[j] is not None]
        old = {j: paths[j] for j in hit}
        for j in hit:
            res.release_path(j, paths[j])
            res.reserve_path(j, s[j : j + 1])
            paths[j] = None
        res.reserve_path(i, path, park=True)
        paths[i] = path
        left = [j for j in hit if not self._plan_one(j, res, paths)]
        if len(left) <= 1:  # no more robots waiting than before
            for j in hit:
                self._hit_cost[j] += 1.0
            return left
        for j in hit:  # undo: back to the table as it was
            if paths[j] is not None:
                res.release_path(j, paths[j])
            else:
                res.release_path(j, s[j : j + 1])
            res.reserve_path(j, old[j], park=True)
            paths[j] = old[j]
        res.release_path(i, path)
        res.reserve_path(i, s[i : i + 1])
        paths[i] = None
        return None

    def _repair(self, i, res, paths) -> list[int]:
        """Find waiting robot ``i`` a path once the robots in its way are
        lifted off the table (made to wait again), then replan those robots
        after it: prioritised planning with a local change of order, the old
        order standing for everybody else. In its way: the robots parked on
        its learned route and beside its goal, and those about its start in
        the first steps (robots merely passing are left alone: lifting them
        costs more repairs than it saves). Returns the robots left waiting."""
        s, g = self._s, self._g
        view = res.view
        nxt = self._successors(i)
        near = [int(s[i]), *self._nb[s[i], : self._deg[s[i]]].tolist()]
        found = [occupant(view, c, t) for c in near for t in (0, 1, 2)]
        found += [occupant(view, int(c), FOREVER) for c in self._nb[g[i], : self._deg[g[i]]]]
        c = int(s[i])
        while True:
            found.append(occupant(view, c, FOREVER))
            if c == g[i]:
                break
            c = int(nxt[c])
        blockers = [int(j) for j in dict.fromkeys(found) if j >= 0 and j != i and paths[j] is not None]
        for j in blockers:
            res.release_path(j, paths[j])
            res.reserve_path(j, s[j : j + 1])
            paths[j] = None
        left = [] if self._plan_one(i, res, paths, 4) else [i]
        left += [j for j in blockers if not self._plan_one(j, res, paths)]
        return left

    def _successors(self, i: int) -> np.ndarray:
        """The learned route's next cell from every cell, towards robot ``i``'s
        goal (not cached: one map-sized row per robot would not fit at 10,000 robots)."""
        return self.table.next_cells(int(self._g[i]))

    def _improve(self, paths, res, deadline, kept_one: Callable[[int], None] = lambda _: None) -> tuple[int, int]:
        """Large-neighbourhood search on the sum of costs (MAPF-LNS, Li et al.
        2021): replan a group of robots (``_neighbourhood``) against everybody
        else, keep the result if it is cheaper (``_replan``), for at most
        ``lns_rounds`` groups. ``kept_one(sum of costs)`` is told of each
        improvement kept; a Ctrl-C stops the search between groups, ``paths``
        whole. Returns ``(groups tried, groups kept)``."""
        tried = kept = 0
        cost = np.array([len(p) - 1 for p in paths], dtype=np.int64)
        while time.perf_counter() < deadline and not self._stop and tried != self.lns_rounds:
            delay = cost - self._best
            total = int(delay.sum())
            if total == 0:
                break
            tried += 1
            if self._replan(self._neighbourhood(res, delay, total), paths, res, cost):
                kept += 1
                kept_one(int(cost.sum()))
        return tried, kept

    def _neighbourhood(self, res, delay, total, size: int = 8) -> list[int]:
        """A delayed robot (drawn in proportion to its delay) and the robots
        in the way of its learned route, at the times it would be there,
        filled up at random to ``size``, in a random order."""
        s, g, n = self._s, self._g, delay.size
        i = int(self.rng.choice(n, p=delay / total))
        group = [i]
        nxt = self._successors(i)
        c, t, view = int(s[i]), 0, res.view
        while len(group) < size:
            j = int(occupant(view, c, t))
            if j >= 0 and j not in group:
                group.append(j)
            if c == g[i]:
                break
            c, t = int(nxt[c]), t + 1
        if len(group) < size:  # fill up with robots anywhere
            for j in self.rng.choice(n, size=min(n, 2 * size), replace=False).tolist():
                if len(group) >= size:
                    break
                if j not in group:
                    group.append(j)
        return [group[k] for k in self.rng.permutation(len(group))]

    def _replan(self, group: list[int], paths, res, cost) -> bool:
        """Replan ``group`` in its order against everybody else, each robot
        arriving by what it may cost for the group to come out cheaper
        (``sipp``'s bound, which ends a hopeless search early, as in lacam3's
        refiner). True, and the new paths held, if all are found; else the
        old paths go back."""
        before, floor, spent = int(cost[group].sum()), int(self._best[group].sum()), 0
        for j in group:
            res.release_path(j, paths[j])
        new = {}
        for j in group:
            floor -= int(self._best[j])  # the least the robots after j can cost
            path = self._search(res, j, bound=before - 1 - spent - floor)
            if path is None:
                break
            res.reserve_path(j, path, park=True)
            new[j] = path
            spent += len(path) - 1
        if len(new) == len(group):
            for j, p in new.items():
                paths[j] = p
                cost[j] = len(p) - 1
            return True
        for j, p in new.items():
            res.release_path(j, p)
        for j in group:
            res.reserve_path(j, paths[j], park=True)
        return False

    def _check_solvable(self, s_ids: list[int], g_ids: list[int]) -> None:
        for what, ids in (("start", s_ids), ("goal", g_ids)):
            first: dict[int, int] = {}
            for i, c in enumerate(ids):
                if c in first:
                    raise UnsolvableError(
                        f"robots {first[c]} and {i} have the same {what} {self.w.cell(c)}: no plan can solve it"
                    )
                first[c] = i
        labels = self.w.components()
        for i, (s, g) in enumerate(zip(s_ids, g_ids, strict=True)):
            if labels[s] != labels[g]:
                raise UnsolvableError(
                    f"robot {i} cannot reach its goal {self.w.cell(g)} from {self.w.cell(s)}: "
                    "they are in separate parts of the map"
                )

    def _complete(self, deadline: float, until: float,
                  found: Callable[[int], None]) -> tuple[list[np.ndarray] | None, str]:
        """Fallback when prioritised planning keeps failing: LaCAM, a complete
        search over joint configurations (``fleet.planners.lacam``), refined
        as LaCAM* up to ``until`` (the end of improvement) once it has a plan,
        of whose sum of costs ``found`` is told first. Each path is cut at its
        last arrival (it stays at its goal from then on)."""
        seed = int(self.rng.integers(1 << 31))
        # Spread routes first (lacam3's space-utilisation optimisation), with
        # at most half the time left: at high density they cut the cost of
        # LaCAM's first plan by a fifth or more (fleet.planners.route_spreading).
        now = time.perf_counter()
        guide = scatter(self.w.neighbors, self._s, self._g, self._pool, self._rows,
                        deadline=now + (deadline - now) / 2, seed=seed)
        # With no time to improve, a little LaCAM* after the first solution (1 << 16 robot-steps:
        # milliseconds, and the optimum on small cases such as tests/scenarios/cases); with time,
        # LaCAM* to the end of it. The deadline still rules, and a Ctrl-C stops either.
        improving = until > time.perf_counter()
        try:
            configs = lacam(self.w.neighbors, self._s, self._g, self._pool, self._rows, deadline=deadline, seed=seed,
                            refine=1 << 62 if improving else 1 << 16, guide=guide,
                            refine_deadline=until if improving else None,
                            stop=self._stop_flag, on_first=lambda c: found(self._sum_of_costs(c)))
        except NoSolution as exc:
            return None, str(exc)
        except MemoryError:  # before its first plan: lacam hands back the first once it has one
            return None, (f"LaCAM ran out of memory before its first plan of {len(self._s)} robots: "
                          "give it a machine with more memory, or fewer robots")
        if configs is None:
            return None, "interrupted before a plan" if self._stop else "no plan found within the time limit"
        paths = []
        for i, p in enumerate(configs.T):
            paths.append(np.ascontiguousarray(p[: _arrival(p, int(self._g[i])) + 1], dtype=np.int32))
        return paths, ""

    def _sum_of_costs(self, configs: np.ndarray) -> int:
        """The sum of costs of LaCAM's configurations: each robot's last arrival at its goal."""
        away = configs[:-1] != self._g[None, :].astype(configs.dtype)
        last = away.shape[0] - np.argmax(away[::-1], axis=0)  # one past the last step away
        return int(np.where(away.any(axis=0), last, 0).sum())

    def _plan(self, paths, g_ids, solved, t_start, lb, stats, reason="") -> Plan:
        cut = [np.asarray(p, dtype=np.int32)[: _arrival(p, goal) + 1] for p, goal in zip(paths, g_ids, strict=True)]
        makespan = max((len(p) for p in cut), default=1) - 1
        return Plan(
            paths=PlanPaths.of(cut, makespan, self.w.cells),
            solved=solved,
            sum_of_costs=sum(len(p) - 1 for p in cut) if solved else 0,
            makespan=makespan,
            seconds=time.perf_counter() - t_start,
            lower_bound=lb,
            reason=reason,
            stats=stats,
        )
