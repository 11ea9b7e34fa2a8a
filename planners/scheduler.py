"""The reservation scheduler: conflict-free space-time plans from the shared Q-routes.

One core, two modes.

The core plans robots one after another in priority order, each by
space-time A* against the reservations of those before it (cooperative A*,
Silver 2005; prioritised planning). The heuristic is the shared Q-table's
cost-to-go, the number of steps its greedy route takes, which is exact once
the table is certified optimal, so the search leaves the learned route only to
wait or detour where an aisle is taken. Cells *and* edges are reserved, so
two robots never swap, and a robot's last planned cell is held from then on,
so it can always stay there.

Prioritised planning alone can fail (no path against the reservations) and,
over a window, can deadlock in narrow aisles; the plans are therefore executed
through PIBT (priority inheritance with backtracking, Okumura et al. 2022): a
one-step planner that always finds moves for every robot without a vertex
conflict or a swap. Each robot's first choice is the next cell of its plan;
where the plans agree, PIBT simply executes them, and where a robot has no
plan or its plan no longer fits, PIBT pushes robots aside with priority
inheritance instead of stalling.

* **One-shot** (``Scheduler.solve``): every robot to its own goal, then parked
  there. Prioritised planning with priority boosting on failure (a robot that
  found no path goes first next time) until a plan is found or time runs out,
  then PIBT rounds until everyone is home. Sum of costs counts each robot's
  last arrival at its goal.
* **Lifelong** (``LifelongScheduler``): goals keep coming. Every ``replan``
  steps (and whenever a plan breaks) robots are planned ``window`` steps ahead
  (WHCA*, Silver 2005; RHCR, Li et al. 2021), and PIBT executes one step.
  Priorities are dynamic: the longer a robot has been on its current task, the
  earlier it plans. A stuck fleet (more than half the robots without progress
  over ``stuck_window`` steps, RHCR's rule) is broken by shuffling priorities
  and planning from scratch.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from envs.errors import FleetError
from envs.maps import Cell, Warehouse
from planners.lacam import NoSolution, lacam
from planners.qlearning import QTable
from planners.reservations import ReservationTable

__all__ = ["LifelongScheduler", "Plan", "Scheduler", "SchedulerError", "UnsolvableError"]


class SchedulerError(FleetError):
    """Bad input to the scheduler."""


class UnsolvableError(SchedulerError):
    """An instance that no plan can solve (names the reason and the robots)."""


@dataclass(frozen=True)
class Plan:
    """A one-shot plan: one path of cells per robot, index = time step."""

    paths: tuple[tuple[Cell, ...], ...]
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


def _arrival(path: Sequence[int], goal: int) -> int:
    """Time of the last arrival at ``goal`` (the path stays there afterwards)."""
    t = len(path) - 1
    while t > 0 and path[t - 1] == goal:
        t -= 1
    return t


class _Core:
    """What both modes share: the map, the Q-table's cost-to-go, space-time A*, PIBT."""

    def __init__(self, warehouse: Warehouse, table: QTable, seed: int = 0) -> None:
        self.w = warehouse
        self.n_cells = warehouse.n_cells
        nb = warehouse.neighbors
        self._nbrs = [
            [int(v) for v in dict.fromkeys(nb[c].tolist()) if v != warehouse.shelf and v != c]
            for c in range(self.n_cells)
        ]
        self.set_table(table)
        self.rng = np.random.default_rng(seed)
        # Random tie-breaking between equally good cells spreads traffic over
        # equally short routes instead of sending everybody the same way.
        self._tie_cells = self.rng.random(self.n_cells).tolist()

    def set_table(self, table) -> None:
        """Route by ``table`` (a ``QTable`` or a ``planners.routes.RouteTable``
        of this map) from now on; plans already made are kept until their next
        replan."""
        if table.warehouse.content_hash != self.w.content_hash:
            raise SchedulerError("the Q-table was trained on another map")
        self.table = table
        self._h: dict[int, list[int]] = {}  # cost-to-go rows and greedy successors, per goal, as asked for
        self._succ: dict[int, list[int]] = {}

    # ---------------------------------------------------------- heuristic
    def h(self, goal: int) -> list[int]:
        """Cost-to-go to ``goal`` from every cell, from the route table
        (cached); for ``goal = -1`` (no goal: anywhere will do, but off the
        packaging stations, which others need) 1 on a station and 0 elsewhere.
        A cell with no route to the goal (another part of the map) reads as
        ``1 << 30``."""
        row = self._h.get(goal)
        if row is None and goal < 0:
            row = np.zeros(self.n_cells, dtype=np.int64)
            row[self.w.station_ids] = 1
            row = self._h[goal] = row.tolist()
        if row is None:
            try:
                pool, rows = self.table.rows([goal])
            except FleetError as exc:
                raise SchedulerError(f"goal {self.w.cell(goal)}: {exc}") from None
            steps = pool[rows[0]].astype(np.int64)
            steps[steps == np.iinfo(pool.dtype).max] = 1 << 30
            row = self._h[goal] = steps.tolist()
        return row

    def _route(self, goal: int, start: int) -> list[int]:
        """The route table's greedy route (its ideal, conflict-free path)."""
        succ = self._succ.get(goal)
        if succ is None:
            succ = self._succ[goal] = self.table.next_cells(goal).tolist()
        path = [start]
        while path[-1] != goal:
            path.append(succ[path[-1]])
        return path

    # ---------------------------------------------------- space-time A*
    def astar(
        self,
        robot: int,
        start: int,
        t0: int,
        goal: int,
        res: ReservationTable,
        horizon: int | None,
        max_expansions: int,
        contraflow: dict[int, int] | None = None,
        weight: float = 0.0,
        ignore_parked: bool = False,
        inflate: float = 1.0,
    ) -> list[int] | None:
        """Cells from ``start`` at ``t0`` to ``goal`` (held from arrival on),
        or, with a ``horizon``, up to ``t0 + horizon`` (ending wherever the
        cost-to-go is least); ``None`` when no path fits the reservations.

        A step costs one time step, plus ``weight`` for every planned move of
        another robot still to come over the same edge the other way
        (``contraflow[v * n + u]`` counts moves ``v -> u``), whenever it is:
        robots then keep to the lanes that flow their way, as traffic flow
        optimisation does (Chen et al. 2024). Counting only moves close in
        time gave lower throughput on kiva-33x46 (2.21 against 2.29 tasks per
        step at 60 robots)."""
        h = self.h(goal)
        n = self.n_cells
        nbrs = self._nbrs
        cells_res = res._cells
        edges_res = res._edges
        parked = {} if ignore_parked else res._parked
        if horizon is None:
            goal_free_after = res.last_held(goal, robot)
            end = None
        else:
            # Lifelong: the robot only touches its goal and gets its next task,
            # so the goal has to be free for the step after arrival, not for ever.
            goal_free_after = -1 if h[start] <= horizon else 1 << 60
            end = t0 + horizon
        # Nobody can finish before the goal is free for good: a bound that keeps
        # A* from spreading over every cell while it waits for a late passer.
        free_at = goal_free_after + 1 if horizon is None else 0
        start_key = t0 * n + start
        parent = {start_key: -1}
        best = {start_key: 0.0}
        tie = self._tie_cells
        flow = contraflow if contraflow and weight else None
        heap = [(h[start], -t0, 0.0, 0.0, start)]
        expansions = 0
        while heap:
            _, neg_t, _, g_here, cell = heapq.heappop(heap)
            t = -neg_t
            if flow is not None and g_here > best[t * n + cell]:
                continue  # a stale entry
            arrived = cell == goal and t > goal_free_after and (end is None or res.cell_free(goal, t + 1, robot))
            if arrived or t == end:
                key = t * n + cell
                path = []
                while key != -1:
                    path.append(key % n)
                    key = parent[key]
                path.reverse()
                return path
            expansions += 1
            if expansions > max_expansions:
                return None
            nt = t + 1
            base = nt * n
            for v in nbrs[cell] + [cell]:
                key = base + v
                if flow is None:
                    if key in parent:
                        continue
                    g = nt - t0
                else:
                    g = g_here + 1.0 + weight * flow.get(v * n + cell, 0) if v != cell else g_here + 1.0
                    if g >= best.get(key, 1e18):
                        continue
                holder = cells_res.get(key)
                if holder is not None and holder != robot:
                    continue
                parks = parked.get(v)
                if parks is not None and any(who != robot and a <= nt <= b for a, who, b in parks):
                    continue
                if v != cell:
                    other = edges_res.get((t * n + v) * n + cell)
                    if other is not None and other != robot:
                        continue
                parent[key] = t * n + cell
                best[key] = g
                hv = h[v]
                if free_at - nt > hv:
                    hv = free_at - nt
                heapq.heappush(heap, (g + inflate * hv, -nt, tie[v], g, v))
        return None

    # --------------------------------------------------------------- PIBT
    def pibt(
        self,
        cells: Sequence[int],
        goals: Sequence[int],
        order: Sequence[int],
        preferred: Sequence[int | None],
        fixed: Sequence[int] = (),
    ) -> list[int]:
        """One PIBT step: next cell of every robot, no vertex conflict, no swap.

        ``order`` lists robots from the highest priority down; ``preferred``
        is each robot's first choice (its plan's next cell) or ``None``.
        Other candidates are tried by the Q-table's cost-to-go, ties at random.
        Robots in ``fixed`` (at work where they stand) do not move.
        """
        n_rob = len(cells)
        nil = -1
        now = {c: i for i, c in enumerate(cells)}
        nxt_of: dict[int, int] = {}
        to = [nil] * n_rob
        for i in fixed:
            to[i] = cells[i]
            nxt_of[cells[i]] = i
        nbrs = self._nbrs
        tie = self.rng.random(self.n_cells + 1).tolist()

        def push(i: int) -> bool:
            here = cells[i]
            h = self.h(goals[i])
            cand = nbrs[here] + [here]
            cand.sort(key=lambda u: h[u] + tie[u])
            first = preferred[i]
            if first is not None and first in cand:
                cand.remove(first)
                cand.insert(0, first)
            for v in cand:
                if v in nxt_of:
                    continue
                j = now.get(v)
                if j is not None and j != i and to[j] == here:
                    continue  # a swap with the robot there
                to[i] = v
                nxt_of[v] = i
                if j is not None and j != i and to[j] == nil and not push(j):
                    continue
                return True
            to[i] = here
            nxt_of[here] = i
            return False

        for i in order:
            if to[i] == nil:
                push(i)
        return to


class Scheduler(_Core):
    """One-shot planning: every robot to its own goal, then parked there.

    >>> from envs.maps import load_map
    >>> from planners.qlearning import train
    >>> w = load_map("seed")
    >>> starts, goals = [(5, 0), (5, 10)], [(5, 10), (5, 0)]
    >>> table = train(w, goals, mode="sweep", until_optimal=True)
    >>> plan = Scheduler(w, table).solve(starts, goals)
    >>> plan.solved, plan.lower_bound, plan.sum_of_costs >= plan.lower_bound
    (True, 20, True)
    """

    #: Weighted A* (f = g + inflate * h): each path at most 5 % longer than the
    #: robot's best against the reservations, found with far fewer expansions
    #: on the plateaus of equally short grid routes. On the warehouse benchmark
    #: with 400 robots it also gave the cheaper plan (1.071 against 1.144 x the
    #: bound for exact searches, which needed more repairs).
    inflate = 1.05

    def solve(
        self,
        starts: Sequence[Cell],
        goals: Sequence[Cell],
        time_limit: float = 30.0,
        improve: float | None = 0.0,
    ) -> Plan:
        """Plan every robot from its start to its goal.

        Args:
            starts, goals: one cell each per robot.
            time_limit: seconds for the whole search.
            improve: seconds (from the start) until which the first plan is
                improved by large-neighbourhood search; ``None``: up to the
                time limit; 0: return the first plan.

        Raises:
            UnsolvableError: two robots with one start or one goal, a goal no
                robot can reach from its start (names the robots).
        """
        t_start = time.perf_counter()
        w = self.w
        s_ids = [w.cell_id(tuple(s), what=f"start of robot {i}") for i, s in enumerate(starts)]
        g_ids = [w.cell_id(tuple(g), what=f"goal of robot {i}") for i, g in enumerate(goals)]
        if len(s_ids) != len(g_ids):
            raise SchedulerError(f"{len(s_ids)} starts but {len(g_ids)} goals")
        self._check_solvable(s_ids, g_ids)
        lb = sum(self.h(g)[s] for s, g in zip(s_ids, g_ids, strict=True))
        n = len(s_ids)
        # Shorter trips first: a robot parked early at its goal costs the others
        # a short detour, while a goal that a later robot still has to cross
        # would keep its owner waiting. A robot that finds no path is repaired
        # locally (``_repair``); if that fails it moves to the front and
        # planning starts over. With time to improve, the robots that needed a
        # repair or were delayed most go first in the next round, the cheapest
        # plan is kept, and large-neighbourhood search polishes it.
        order = sorted(range(n), key=lambda i: self.h(g_ids[i])[s_ids[i]])
        until = t_start + (time_limit if improve is None else min(time_limit, improve))
        attempts = repairs = 0
        cap = 4 * self.n_cells
        best = None
        first = None
        while True:
            attempts += 1
            # The first plan may take the whole time limit; improving rounds stop at ``until``.
            deadline = t_start + time_limit if best is None else until
            paths, res, repaired, failed = self._prioritised(order, s_ids, g_ids, cap, deadline)
            if paths is None and failed is None and best is not None:
                break  # an improving round cut short by its deadline
            repairs += len(repaired)
            now = time.perf_counter()
            if paths is not None:
                soc = sum(_arrival(p, g) for p, g in zip(paths, g_ids, strict=True))
                if first is None:
                    first = (soc, now - t_start)
                if best is None or soc < best[0]:
                    best = (soc, paths, res)
                if now - t_start > 0.6 * (until - t_start) or now > until:
                    break
                delay = {i: _arrival(paths[i], g_ids[i]) - self.h(g_ids[i])[s_ids[i]] for i in range(n)}
                worst = sorted(delay, key=lambda i: -delay[i])[: max(1, n // 50)]
                lead = list(dict.fromkeys(repaired + [i for i in worst if delay[i] > 0]))
                if not lead:
                    break
                order = lead + [i for i in order if i not in set(lead)]
                continue
            if now - t_start > time_limit * 0.25 or failed is None or attempts >= 4 * n + 4:
                break
            order.remove(failed)
            order.insert(0, failed)
        if best is None:
            return self._complete(s_ids, g_ids, t_start, time_limit, lb, attempts)
        _, paths, res = best
        tried, kept = self._improve(paths, s_ids, g_ids, res, cap, until)
        stats = {"attempts": attempts, "repairs": repairs, "method": "prioritised",
                 "first_sum_of_costs": first[0], "first_seconds": round(first[1], 4),
                 "lns_iterations": tried, "lns_accepted": kept}
        return self._plan(paths, g_ids, True, t_start, lb, stats)

    def _prioritised(self, order, s_ids, g_ids, cap, deadline):
        """One round of prioritised planning in ``order``: ``(paths, table,
        repaired robots, None)``, or ``(None, table, repaired, failed robot)``."""
        n = len(s_ids)
        res = ReservationTable(self.n_cells)
        for i in range(n):
            res.reserve_cell(i, s_ids[i], 0)
        paths: list[list[int] | None] = [None] * n
        repaired: list[int] = []
        for i in order:
            res.release(i)
            path = self._search(i, s_ids[i], g_ids[i], res, cap)
            if path is None:
                repaired.append(i)
                if self._repair(i, s_ids, g_ids, res, paths, cap, depth=0):
                    continue
                res.reserve_cell(i, s_ids[i], 0)
                return None, res, repaired, i
            res.reserve_path(i, path, park=True)
            paths[i] = path
            if time.perf_counter() > deadline:
                return None, res, repaired, None
        return paths, res, repaired, None

    def _search(self, i: int, start: int, goal: int, res: ReservationTable, cap: int, **kw) -> list[int] | None:
        """Space-time A* for one robot, weighted by ``inflate``."""
        return self.astar(i, start, 0, goal, res, None, cap, inflate=self.inflate, **kw)

    def _improve(self, paths, s_ids, g_ids, res, cap, deadline) -> tuple[int, int]:
        """Large-neighbourhood search on the sum of costs (MAPF-LNS, Li et al.
        2021): take a delayed robot and the robots in the way of its learned
        route, replan them in a random order, keep the result if it is cheaper."""
        n = len(paths)
        tried = kept = 0
        while time.perf_counter() < deadline:
            delay = [_arrival(paths[i], g_ids[i]) - self.h(g_ids[i])[s_ids[i]] for i in range(n)]
            total = sum(delay)
            if total == 0:
                break
            i = int(self.rng.choice(n, p=np.array(delay, dtype=float) / total))
            group = [i]
            for t, c in enumerate(self._route(g_ids[i], s_ids[i])):
                j = res.holder(c, t)
                if j is not None and j not in group:
                    group.append(j)
                if len(group) >= 6:
                    break
            order = [group[k] for k in self.rng.permutation(len(group))]
            old = {j: paths[j] for j in group}
            before = sum(_arrival(paths[j], g_ids[j]) for j in group)
            for j in group:
                res.release(j)
            new = {}
            for j in order:
                p = self._search(j, s_ids[j], g_ids[j], res, cap)
                if p is None:
                    break
                res.reserve_path(j, p, park=True)
                new[j] = p
            tried += 1
            if len(new) == len(group) and sum(_arrival(p, g_ids[j]) for j, p in new.items()) < before:
                for j, p in new.items():
                    paths[j] = p
                kept += 1
                continue
            for j in new:
                res.release(j)
            for j, p in old.items():
                res.reserve_path(j, p, park=True)
        return tried, kept

    def _repair(self, i, s_ids, g_ids, res, paths, cap, depth) -> bool:
        """Find robot ``i`` a path through robots parked in its way, and replan
        those robots after it (they step aside and come back): prioritised
        planning with a local change of order. False if that does not work."""
        if depth > 3:
            return False
        cap *= 4  # few robots, and they may have to wait long for a late passer
        path = self._search(i, s_ids[i], g_ids[i], res, cap, ignore_parked=True)
        if path is None:
            return False
        blockers = []
        for t, c in enumerate(path):
            j = res.parked_at(c, t)
            if j is not None and j != i and j not in blockers:
                blockers.append(j)
        for j in blockers:
            res.release(j)
            paths[j] = None
        res.reserve_path(i, path, park=True)
        paths[i] = path
        for j in blockers:
            pj = self._search(j, s_ids[j], g_ids[j], res, cap)
            if pj is None and not self._repair(j, s_ids, g_ids, res, paths, cap, depth + 1):
                return False
            if pj is not None:
                res.reserve_path(j, pj, park=True)
                paths[j] = pj
        return True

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

    def _complete(self, s_ids, g_ids, t_start, time_limit, lb, attempts) -> Plan:
        """Fallback when prioritised planning keeps failing: LaCAM, a complete
        search over joint configurations (``planners.lacam``)."""
        pool, rows = self.table.rows(g_ids)
        seed = int(self.rng.integers(1 << 31))
        stats = {"attempts": attempts, "method": "lacam"}
        try:
            configs = lacam(self.w.neighbors, s_ids, g_ids, pool, rows, deadline=t_start + time_limit, seed=seed)
        except NoSolution as exc:
            return self._plan([[s] for s in s_ids], g_ids, False, t_start, lb, stats, str(exc))
        if configs is None:
            paths = [[s] for s in s_ids]
            return self._plan(paths, g_ids, False, t_start, lb, stats, f"no plan found within {time_limit:g} s")
        paths = configs.T.tolist()  # (steps, robots) -> one path per robot
        return self._plan(paths, g_ids, True, t_start, lb, stats)

    def _plan(self, paths, g_ids, solved, t_start, lb, stats, reason="") -> Plan:
        makespan = max(len(p) for p in paths) - 1
        full = [list(p) + [p[-1]] * (makespan + 1 - len(p)) for p in paths]
        soc = sum(_arrival(p, g) for p, g in zip(full, g_ids, strict=True)) if solved else 0
        cells = [tuple(tuple(int(v) for v in self.w.cells[c]) for c in p) for p in full]
        return Plan(
            paths=tuple(cells),
            solved=solved,
            sum_of_costs=soc,
            makespan=makespan,
            seconds=time.perf_counter() - t_start,
            lower_bound=lb,
            reason=reason,
            stats=stats,
        )


class LifelongScheduler(_Core):
    """Lifelong planning: a policy from the robots' cells and goals to moves.

    Args:
        warehouse: the map.
        table: a Q-table whose goals include every goal the robots will get.
        window: steps planned ahead (``w``, default 32).
        replan: steps between planning rounds (``h``, default 16); robots with
            a new goal, or off their plan, are replanned at once in between.
        stuck_window: steps over which a fleet with more than half its robots
            making no progress counts as stuck.
        contraflow: cost added per planned move of another robot, still to
            come, over the same edge the other way (0.2 per move).
        hold: steps a plan's last cell stays reserved past its end.
        seed: seed of the tie-breaking generator.

    Defaults were chosen on kiva-33x46 (RHCR protocol, 1000 steps): windows
    of 16 / 8 gave 2.88 tasks per step at 100 robots, 32 / 16 gave 3.3 before
    the other changes, 64 / 16 blew the expansion budget; contraflow 0 / 0.1 /
    0.2 / 0.5 gave 2.17 / 2.27 / 2.30 / 2.28 at 60 robots.

    >>> from envs.maps import load_map
    >>> from planners.qlearning import train
    >>> w = load_map("seed")
    >>> table = train(w, "endpoints", mode="sweep", until_optimal=True)
    >>> s = LifelongScheduler(w, table, seed=0)
    >>> cells = [w.cell_id((5, 0)), w.cell_id((5, 10))]
    >>> goals = [w.cell_id((5, 9)), w.cell_id((5, 1))]
    >>> [w.cell(c) for c in s.step(cells, goals)]
    [(5, 1), (5, 9)]
    """

    def __init__(
        self,
        warehouse: Warehouse,
        table: QTable,
        *,
        window: int = 32,
        replan: int = 16,
        stuck_window: int = 20,
        contraflow: float = 0.2,
        hold: int = 1,
        seed: int = 0,
    ) -> None:
        super().__init__(warehouse, table, seed=seed)
        #: (cell * n + next cell) -> the action that makes that move (for ``act``)
        nb = warehouse.neighbors.tolist()
        self._move_of = {c * self.n_cells + v: a for c in range(self.n_cells)
                         for a, v in reversed(list(enumerate(nb[c]))) if v != warehouse.shelf and v != c}
        self.contraflow = float(contraflow)
        self.hold = int(hold)
        if window < 1 or replan < 1 or replan > window:
            raise SchedulerError(f"need 1 <= replan <= window, got window={window}, replan={replan}")
        self.window, self.replan, self.stuck_window = window, replan, stuck_window
        self._stations = {int(c) for c in warehouse.station_ids}
        self.reset(0)

    def reset(self, n_robots: int) -> None:
        self._t = 0
        self._res = ReservationTable(self.n_cells)
        self._busy: list[int] = []
        self._flow: dict[int, int] = {}
        self._plans: list[tuple[int, list[int]]] = [(0, []) for _ in range(n_robots)]
        self._full_t = -self.replan
        self._goals = [-1] * n_robots
        self._since = [0] * n_robots
        self._best = [1 << 30] * n_robots
        self._progress = [0] * n_robots
        self._tie = self.rng.random(n_robots).tolist()
        self.events = []
        self._boost = [0.0] * n_robots
        #: robots (indices) whose plan was made at the last step, for recorders
        self.replanned: list[int] = []
        self.stats = {"full_replans": 0, "robot_replans": 0, "no_path": 0, "deadlocks": 0, "jams": 0}

    def plan_of(self, i: int) -> list[int]:
        """Robot ``i``'s current plan: cell ids from the current step on."""
        t0, path = self._plans[i]
        return path[max(0, self._t - t0):]

    def _on_plan(self, i: int, cell: int, t: int) -> bool:
        t0, path = self._plans[i]
        k = t - t0
        return 0 <= k < len(path) and path[k] == cell

    def step(self, cells: Sequence[int], goals: Sequence[int], busy: Sequence[int] | None = None) -> list[int]:
        """Next cell of every robot (ids), given their cells and goals (ids,
        -1 for a robot with nothing to do) and, in ``busy``, the steps each
        still has to stay where it is (at work on a pick or a drop).

        A busy robot is held where it stands, reserved to the end of its work,
        and plans first; an idle one (goal -1) plans last, stays put and is
        pushed aside by PIBT when others need its cell; a robot standing on a
        packaging station it is not bound for goes right after the busy ones.
        """
        n = len(cells)
        if len(self._plans) != n:
            self.reset(n)
        t = self._t
        cells = [int(c) for c in cells]
        goals = [int(g) for g in goals]
        self._busy = busy = [0] * n if busy is None else [int(b) for b in busy]
        self.replanned = []
        redo = []
        group = [2] * n
        for i in range(n):
            if busy[i] > 0 or goals[i] < 0:
                group[i] = 0 if busy[i] > 0 else 3
                self._goals[i] = goals[i]
                self._progress[i] = t  # at work or at rest: not stuck
                self._best[i] = 1 << 30
                redo.append(i)
                continue
            if cells[i] in self._stations and goals[i] != cells[i]:
                group[i] = 1
            if goals[i] != self._goals[i]:
                self._goals[i] = goals[i]
                self._since[i] = 0
                self._best[i] = 1 << 30
                self._boost[i] = 0.0
                redo.append(i)
            else:
                self._since[i] += 1
                if not self._on_plan(i, cells[i], t):
                    redo.append(i)
            d = self.h(goals[i])[cells[i]]
            if d < self._best[i]:
                self._best[i] = d
                self._progress[i] = t
            elif (t - self._progress[i]) % self.stuck_window == 0 and t > self._progress[i]:
                # A robot jammed for a whole stuck window (say, in a dead end whose
                # only way out is held by a robot that wants its cell) draws a new
                # random priority above everybody unjammed, and keeps it for the
                # rest of its task: sooner or later the jammed pair changes order.
                self._boost[i] = 1.0 + float(self.rng.random())
                self.stats["jams"] += 1
                self.events.append((t, "jam", f"robot {i} made no progress for {t - self._progress[i]} steps"))
        # Dynamic priorities: the longest on its current task plans first.
        # (Ordering by distance to go, either way, or by slack did no better.)
        order = sorted(range(n), key=lambda i: (group[i], -(self._boost[i] * 1e9 + self._since[i]), self._tie[i]))
        if t - self._full_t >= self.replan:
            self._plan_all(cells, goals, order, t)
        else:
            rank = {i: k for k, i in enumerate(order)}
            for i in sorted(redo, key=rank.__getitem__):
                self._plan_one(i, cells[i], goals[i], t)
        preferred = []
        for t0, path in self._plans:
            k = t - t0 + 1
            preferred.append(path[k] if 0 < k < len(path) else (path[-1] if path and k > 0 else None))
        fixed = []
        for i in range(n):
            if busy[i] > 0:
                fixed.append(i)
            elif goals[i] < 0:  # idle: stays put, unless it is on a station
                preferred[i] = None if cells[i] in self._stations else cells[i]
        nxt = self.pibt(cells, goals, order, preferred, fixed)
        for t0, path in self._plans:  # this step's planned moves are done: no longer to come
            k = t - t0
            if 0 <= k < len(path) - 1 and path[k] != path[k + 1]:
                self._flow[path[k] * self.n_cells + path[k + 1]] -= 1
        stuck = sum(1 for i in range(n) if t - self._progress[i] >= self.stuck_window)
        # (busy and idle robots count as making progress: they are not in a jam)
        if stuck * 2 > n:
            self.events.append((t, "deadlock", f"{stuck} of {n} robots made no progress for {self.stuck_window} steps"))
            self.stats["deadlocks"] += 1
            self._tie = self.rng.random(n).tolist()
            self._since = [int(x) for x in self.rng.permutation(n)]
            self._progress = [t] * n
            self._full_t = -self.replan  # plan from scratch next step
        self._t += 1
        return nxt

    def act(self, observations: dict[str, dict], infos: dict[str, dict] | None = None) -> dict[str, int]:
        """The policy: the environment's observations to one action per robot
        (0 up, 1 right, 2 down, 3 left, 4 wait). Robots keep their index in
        the sorted agent names; a robot with no goal waits where it is."""
        w = self.w
        names = sorted(observations, key=lambda a: int(a.rsplit("_", 1)[1]) if a.rsplit("_", 1)[1].isdigit() else a)
        index = w.index
        cells = [int(index[int(observations[a]["cell"][0]), int(observations[a]["cell"][1])]) for a in names]
        busy = [int(infos.get(a, {}).get("busy", 0)) for a in names] if infos is not None else None
        goals = []
        for a in names:
            g = observations[a]["goal"]
            gid = int(index[int(g[0]), int(g[1])])
            if infos is not None and infos.get(a, {}).get("goal", ()) is None:
                gid = -1  # no task: the observation's goal is its own cell
            goals.append(gid)
        nxt = self.step(cells, goals, busy)
        move_of = self._move_of
        n = self.n_cells
        return {a: 4 if v == c else move_of[c * n + v] for a, c, v in zip(names, cells, nxt, strict=True)}

    def _count_flow(self, path: list[int], sign: int, start: int = 0) -> None:
        """Add (``sign`` 1) or remove (-1) the moves of ``path`` from index
        ``start`` on to the contraflow counts: only moves still to come count."""
        n, flow = self.n_cells, self._flow
        for u, v in zip(path[start:], path[start + 1:], strict=False):
            if u != v:
                key = u * n + v
                flow[key] = flow.get(key, 0) + sign

    def _plan_one(self, i: int, cell: int, goal: int, t: int, keep: bool = True) -> None:
        """(Re)plan one robot against everybody else's reservations (``keep``:
        a busy robot already held to the end of its work stays as it is)."""
        res = self._res
        t0, old = self._plans[i]
        busy = self._busy[i]
        if keep and busy > 0 and t0 + len(old) - 1 >= t + busy and self._on_plan(i, cell, t):
            return  # already held to the end of its work
        res.release(i)
        self._count_flow(old, -1, max(0, t - t0))
        if busy > 0:  # at work: held where it stands to the end of it
            self._commit(i, t, [cell] * (busy + 1))
            return
        if goal < 0:  # nothing to do: here for now, and PIBT may push it on
            res.reserve_cell(i, cell, t)
            self._plans[i] = (t, [cell])
            return
        path = self.astar(i, cell, t, goal, res, self.window, 100 * self.window, self._flow, self.contraflow)
        self.stats["robot_replans"] += 1
        if path is None:
            self.stats["no_path"] += 1
            res.reserve_cell(i, cell, t)
            self._plans[i] = (t, [])
            return
        self._commit(i, t, path)

    def _commit(self, i: int, t: int, path: list[int]) -> None:
        """Reserve robot ``i``'s plan from ``t`` and count its moves."""
        # The last cell is held one step past the path's end: at a goal the robot
        # has its next task by then, and a window always ends after the next
        # planning round (replan <= window), which plans the robot afresh.
        # Holding window ends for longer walls off lanes that others then detour.
        end = t + len(path) - 1
        self._res.reserve_path(i, path, t0=t, park=True, until=end + self.hold)
        self._plans[i] = (t, path)
        self._count_flow(path, +1)
        self.replanned.append(i)

    def _plan_all(self, cells: list[int], goals: list[int], order: list[int], t: int) -> None:
        """A planning round: every robot, in priority order, ``window`` steps ahead."""
        self._res = ReservationTable(self.n_cells)
        for i, c in enumerate(cells):
            self._res.reserve_cell(i, c, t)
        for i in order:
            self._plan_one(i, cells[i], goals[i], t, keep=False)
        self._full_t = t
        self.stats["full_replans"] += 1
