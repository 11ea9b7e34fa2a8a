"""Lifelong planning: goals keep coming, and every step every robot moves.

Robots are planned ``window`` steps ahead, one after another in priority
order, each by space-time A* (``fleet.planners.astar``) against the reservations of
the robots before it (``fleet.planners.flat_reservations``): windowed cooperative
A* (WHCA*, Silver 2005) in the rolling-horizon form of RHCR (Li et al.
2021). The plans are executed through PIBT (``fleet.planners.pibt``, Okumura et al.
2022), which follows them where they agree and pushes robots aside with
priority inheritance where they do not, so the fleet never collides and never
waits for a plan.

Only robots that need it are planned at a step: a new goal, a plan that broke
(PIBT moved the robot elsewhere) or ran out, and, oldest first, up to
``ceil(n / replan)`` robots whose plan is ``replan`` steps old: the full
replans of RHCR, spread over the steps, so that a step costs about the same
however many robots there are. A robot plans through the reservations of
robots after it in priority order; those whose reservations its new path
overrides are planned again at once, after it. That keeps the order of
prioritised planning without planning everybody: on kiva-33x46 it is what
made spread replanning as good as replanning everybody at once
(``bench/lifelong.py``). A step plans at most half the fleet; past that,
robots that need a plan wait for the next step (PIBT still moves them), so
planning a whole fleet from scratch takes two steps.

Priorities are dynamic: the longer a robot has been on its current task, the
earlier it plans and chooses. A robot without progress for a whole
``stuck_window`` draws a random priority above everybody unjammed (a jam); a
fleet with more than half its robots so (RHCR's rule) is stuck: priorities
are shuffled and everybody is planned from scratch (a deadlock break).

Robots at work (``busy``) are held where they stand, reserved to the end of
their work, and plan first; a robot standing on a packaging station it is not
bound for comes right after them, so a queue at the station cannot shut it
in; an idle robot (goal -1) plans last, stays put and is pushed aside by PIBT
when others need its cell.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from fleet.envs.errors import FleetError
from fleet.envs.maps import Warehouse
from fleet.planners.astar import SearchSpace
from fleet.planners.errors import SchedulerError
from fleet.planners.flat_reservations import FlatReservations
from fleet.planners.pibt import pibt_kernel
from fleet.planners.routes import DEFAULT_MEMORY, RouteTable
from fleet.planners.tables import RouteSource
from fleet.planners.windowed_plans import NONE, PATH, WORK, advance_flow, hold_cells, next_moves, plan_robots

__all__ = ["LifelongScheduler"]

# What a robot's plan is (``_kind``): fleet.planners.windowed_plans' kinds.
_NONE, _PATH, _WORK = NONE, PATH, WORK
_FAR = 1 << 30  # "no best distance yet"
#: States a search may expand per step of its window before it gives up (far
#: fewer lose throughput on a busy floor: ``bench/lifelong.py``).
_EXPANSIONS = 100
#: Searches a step may make, as a share of the fleet: a fleet planned from
#: scratch is planned over two steps (a smaller share costs throughput where
#: thousands of robots need a search at one step: ``bench/scale.py``).
_BUDGET = 0.5
# Turning robots leave their plans far more often (a robot that must turn
# first holds up the robots planned behind it): with half the fleet's
# searches a step, the robots left without a plan pile up. Three quarters of
# the fleet, not all of it, up to _TURN_SEARCHES (searches for all cost
# nearly as much throughput in time per step as they win), half beyond,
# where the longest step grows with every search (``bench/lorr.py``).
_TURN_SEARCHES = 2000
_TURN_SHARE = 0.75
#: Replan at once the robots planned through the cell of a robot that is newly
#: held (at work, delayed, stopped), instead of when their plans break.
BUMP_HELD = True


# ---------------------------------------------------------------- scheduler
class LifelongScheduler:
    """Lifelong planning: a policy from the robots' cells and goals to moves.

    Args:
        warehouse: the map.
        table: the shared route table (``fleet.planners.routes.RouteTable`` or a
            ``QTable``): ``table.warehouse`` and ``table.rows(goal_ids) ->
            (pool, rows)``, ``pool[rows[k], c]`` the steps of the route from
            cell ``c`` to ``goal_ids[k]`` (the heuristic of A* and PIBT).
        window: steps planned ahead (``w``, default 32).
        replan: a plan this many steps old is made afresh (``h``, default 16).
        stuck_window: steps over which a fleet with more than half its robots
            making no progress counts as stuck.
        contraflow: cost added per planned move of another robot, still to
            come, over the same edge the other way (0.2 per move).
        hold: steps a plan's last cell stays reserved past its end.
        seed: seed of the tie-breaking generator.
        motion: ``"grid"`` (the default) or ``"turn"``, robots with headings
            whose turns take steps (the League of Robot Runners' model).
            ``table`` routes grid moves either way (progress and
            reachability are measured by it).
        turn_table: the turn model's routes over ``(cell, heading)``
            (``RouteTable(motion="turn")``), which the searches and PIBT
            cost by; None (the default) makes one of ``table``'s memory
            (``turn_table`` then holds it). Only with ``motion="turn"``.

    Attributes:
        replanned: robots (indices) whose plan was made at the last step.
        stats: ``full_replans`` (everybody planned from scratch: the first
            step and deadlock breaks), ``robot_replans`` (searches),
            ``no_path`` (searches that found none), ``deadlocks``, ``jams``,
            ``bumped`` (plans overridden by a robot before them, and made
            again), ``expansions`` (states the searches expanded).
        events: ``(step, kind, text)`` of every jam and deadlock broken.
        seconds: wall-clock seconds spent so far in ``routes`` (the route
            table's rows, learning included), ``planning`` (the searches),
            ``pibt`` and ``bookkeeping`` (the rest of ``step``); not in
            ``stats``, which a seed fixes.

    Raises:
        SchedulerError: a window or replan period out of range, a table of
            another map, a ``table`` over headings or a ``turn_table`` that is
            not one (or one given to grid moves).

    >>> from fleet.envs.maps import load_map
    >>> from fleet.planners.qlearning import train
    >>> w = load_map("seed")
    >>> table = train(w, "endpoints", mode="sweep", until_optimal=True)
    >>> s = LifelongScheduler(w, table, seed=0)
    >>> cells = [w.cell_id((5, 0)), w.cell_id((5, 10))]
    >>> goals = [w.cell_id((5, 9)), w.cell_id((5, 1))]
    >>> [w.cell(c) for c in s.step(cells, goals)]
    [(5, 1), (5, 9)]
    """

    #: whether ``step`` also sets ``actions``, the world's actions (the anytime subclass's)
    plans_actions = False

    def __init__(
        self,
        warehouse: Warehouse,
        table: RouteSource,
        *,
        window: int = 32,
        replan: int = 16,
        stuck_window: int = 20,
        contraflow: float = 0.2,
        hold: int = 1,
        seed: int = 0,
        motion: str = "grid",
        turn_table: RouteTable | None = None,
    ) -> None:
        if window < 1 or replan < 1 or replan > window:
            raise SchedulerError(f"need 1 <= replan <= window, got window={window}, replan={replan}")
        if stuck_window < 1 or hold < 0:
            raise SchedulerError(f"need stuck_window >= 1 and hold >= 0, got {stuck_window} and {hold}")
        self.w = warehouse
        self.n_cells = warehouse.n_cells
        self._nbr = np.ascontiguousarray(warehouse.neighbors, dtype=np.int32)
        self.closed = np.zeros(0, dtype=np.int64)
        self._on_station = np.zeros(self.n_cells, dtype=np.bool_)
        self._on_station[warehouse.station_ids] = True
        #: cost-to-go of a robot with no goal: anywhere will do, but off the stations, which others need
        self._free_cost = self._on_station.astype(np.int64)
        #: guidance (``fleet.planners.guidance``): the extra cost of a move by ``cell * 4 + direction``, None for none
        self._lanes: np.ndarray | None = None
        self.set_table(table)
        self.rng = np.random.default_rng(seed)
        # Random tie-breaking between equally good cells spreads traffic over
        # equally short routes instead of sending everybody the same way.
        self._tie_cells = self.rng.random(self.n_cells)
        self.contraflow = float(contraflow)
        self.hold = int(hold)
        self.window, self.replan, self.stuck_window = int(window), int(replan), int(stuck_window)
        if motion not in ("grid", "turn"):
            raise SchedulerError(f"motion must be 'grid' or 'turn', got {motion!r}")
        self.motion = motion
        self._headings = np.zeros(0, dtype=np.int64)  # the robots' headings (turn model), given to step
        #: the turn model: after each step, each robot's next cell other than its own in its plan (-1: none)
        self.next_moves = np.zeros(0, dtype=np.int64)
        #: the turn model: the route table over (cell, heading), whose costs count turns, for the searches
        self.turn_table = self._turning(turn_table, motion)
        self._space = SearchSpace(self.n_cells, self.window, _EXPANSIONS * self.window,
                                  headings=4 if motion == "turn" else 1)
        self.reset(0)

    def set_table(self, table: RouteSource) -> None:
        """Route by ``table`` (of this map) from now on; plans already made are
        kept until their next replan."""
        if table.warehouse.content_hash != self.w.content_hash:
            raise SchedulerError("the route table was trained on another map")
        if getattr(table, "motion", "grid") != "grid":
            raise SchedulerError("the route table routes robots with headings (motion='turn'); the scheduler's table "
                                 "routes grid moves, and the one over headings is its turn_table")
        self.table = table

    def _turning(self, turn_table: RouteTable | None, motion: str) -> RouteTable | None:
        """The turn model's table over headings: ``turn_table`` once checked,
        or a new one of the route table's memory; None for grid moves."""
        if motion != "turn":
            if turn_table is not None:
                raise SchedulerError("a turn_table is for the turn model (motion='turn'), not for grid moves")
            return None
        if turn_table is None:
            return RouteTable(self.w, memory=getattr(self.table, "memory", DEFAULT_MEMORY), motion="turn")
        if getattr(turn_table, "motion", "grid") != "turn":
            raise SchedulerError("the turn_table must route over headings (RouteTable(motion='turn')), "
                                 "not grid moves")
        if turn_table.warehouse.content_hash != self.w.content_hash:
            raise SchedulerError("the turn_table was learned on another map")
        return turn_table

    def reset(self, n_robots: int) -> None:
        """Forget every plan: a fleet of ``n_robots`` from step 0."""
        n, w = int(n_robots), self.window
        self._n = n
        self._t = 0
        self._res = FlatReservations(self.n_cells, depth=w + self.hold + 2)
        self._flow = np.zeros(4 * self.n_cells, dtype=np.int32)
        self._path = np.zeros((n, w + 1), dtype=np.int32)
        self._t0 = np.zeros(n, dtype=np.int64)
        self._len = np.zeros(n, dtype=np.int64)
        self._kind = np.zeros(n, dtype=np.int8)
        self._hold_steps = np.zeros(n, dtype=np.int64)
        self._work_until = np.full(n, -1, dtype=np.int64)
        self._goals = np.full(n, -1, dtype=np.int64)
        self._since = np.zeros(n, dtype=np.int64)
        self._best = np.full(n, _FAR, dtype=np.int64)
        self._progress = np.zeros(n, dtype=np.int64)
        self._boost = np.zeros(n, dtype=np.float64)
        self._tie = self.rng.random(n)
        self._from_scratch = True
        self._cut_goal = np.full(n, -1, dtype=np.int64)
        self._counts = np.zeros(3, dtype=np.int64)
        self._replanned = np.zeros(n, dtype=np.int64)
        self.events: list[tuple[int, str, str]] = []
        self.replanned: list[int] = []
        self.seconds = {"routes": 0.0, "planning": 0.0, "pibt": 0.0, "bookkeeping": 0.0}
        self.stats = {"full_replans": 0, "robot_replans": 0, "no_path": 0, "deadlocks": 0, "jams": 0, "bumped": 0,
                      "expansions": 0, "unreachable": 0}

    # ------------------------------------------------------------ reading
    def plan_of(self, i: int) -> list[int]:
        """Robot ``i``'s current plan: cell ids from the current step on (a robot
        at work: its cell to the end of the work, at most the window's length,
        for its hold is one open-ended span whatever the work time)."""
        kind, t = int(self._kind[i]), self._t
        if kind == _WORK:
            return [int(self._path[i, 0])] * max(0, min(int(self._work_until[i]) - t, self.window) + 1)
        if kind == _NONE:
            return []
        k = max(0, t - int(self._t0[i]))
        return self._path[i, k:int(self._len[i])].tolist()

    def _on_plan(self, cells: np.ndarray, t: int) -> np.ndarray:
        """Which robots stand where their plan has them at ``t``."""
        k = t - self._t0
        inside = (k >= 0) & (k < self._len)
        at = self._path[np.arange(self._n), np.clip(k, 0, self.window)]
        ok = inside & (at == cells) & (self._kind != _NONE)
        work = self._kind == _WORK
        ok[work] = (t <= self._work_until[work]) & (cells[work] == self._path[work, 0])
        return ok

    # --------------------------------------------------------------- step
    def _inputs(self, cells, goals, busy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cells = np.asarray(cells, dtype=np.int64).reshape(-1)
        goals = np.asarray(goals, dtype=np.int64).reshape(-1)
        busy = np.zeros(len(cells), dtype=np.int64) if busy is None else np.asarray(busy, dtype=np.int64).reshape(-1)
        n = len(cells)
        if len(goals) != n or len(busy) != n:
            raise SchedulerError(f"{n} cells but {len(goals)} goals and {len(busy)} busy counts")
        for what, arr, low in (("cell", cells, 0), ("goal", goals, -1)):
            bad = np.flatnonzero((arr < low) | (arr >= self.n_cells))
            if bad.size:
                i = int(bad[0])
                raise SchedulerError(f"robot {i}'s {what} id {int(arr[i])} is not a cell of {self.w.name} "
                                     f"(ids 0..{self.n_cells - 1}{', or -1 for none' if low < 0 else ''})")
        if n:
            first = np.full(self.n_cells, -1, dtype=np.int64)
            first[cells[::-1]] = np.arange(n - 1, -1, -1)
            dup = np.flatnonzero(first[cells] != np.arange(n))
            if dup.size:
                j = int(dup[0])
                raise SchedulerError(f"robots {int(first[cells[j]])} and {j} are both on {self.w.cell(int(cells[j]))}")
        return cells, goals, busy

    def _rows(self, goals: np.ndarray, table=None) -> tuple[np.ndarray, np.ndarray, int]:
        """``table``'s (default: the route table's) rows for the goals in use:
        ``(pool, row of each robot (-1 without a goal), the pool's "no route" value)``."""
        rows = np.full(len(goals), -1, dtype=np.int64)
        has = goals >= 0
        wanted, inverse = np.unique(goals[has], return_inverse=True)
        try:
            pool, got = (table or self.table).rows(wanted)
        except FleetError as exc:
            raise SchedulerError(f"the route table has no routes for a goal: {exc}") from None
        rows[has] = np.asarray(got, dtype=np.int64)[inverse]
        big = int(np.iinfo(pool.dtype).max) if np.issubdtype(pool.dtype, np.integer) else 1 << 62
        return pool, rows, big

    def step(self, cells: Sequence[int] | np.ndarray, goals: Sequence[int] | np.ndarray,
             busy: Sequence[int] | np.ndarray | None = None,
             headings: Sequence[int] | np.ndarray | None = None, started: float | None = None) -> np.ndarray:
        """Next cell of every robot (ids, an int64 array), given their cells
        and goals (ids, -1 for a robot with nothing to do) and, in ``busy``,
        the steps each still has to stay where it is (at work on a pick or a drop);
        in the turn model (``motion="turn"``), each robot's heading (0 N, 1
        E, 2 S, 3 W): plans then include the turns, as steps in place.
        ``started``: the ``time.perf_counter()`` a step budget counts from
        (a subclass's; this scheduler has none).

        Raises:
            SchedulerError: lengths that differ, an id off the map, two robots
                on one cell, a goal the route table cannot route to.
        """
        t_in = time.perf_counter()
        cells, goals, busy = self._inputs(cells, goals, busy)
        if self.motion == "turn":  # plans over (cell, heading): turns take steps
            if headings is None or len(headings) != len(cells):
                raise SchedulerError(f"the turn model needs one heading per robot ({len(cells)})")
            self._headings = np.asarray(headings, dtype=np.int64) % 4
        n = len(cells)
        if n != self._n:
            self.reset(n)
        t = self._t
        self._res.advance(t)
        t_rows = time.perf_counter()
        pool, rows, big = self._rows(goals)
        goals = self._reachable(cells, goals, busy, pool, rows, big, t)
        rows[goals < 0] = -1
        t_book = time.perf_counter()
        working = busy > 0
        redo, group = self._progress_of(cells, goals, working, pool, rows, big, t)
        # Dynamic priorities: the longest on its current task plans first.
        # (Ordering by distance to go, either way, or by slack did no better.)
        order = np.lexsort((self._tie, -(self._boost * 1e9 + self._since), group))
        rank = np.empty(n, dtype=np.int64)
        rank[order] = np.arange(n)
        budget = self._search_budget(self._searches(n), t_in if started is None else float(started))
        todo, must = self._todo(order, rank, redo, ~working & (goals >= 0), budget, cells, t)
        t_plan = time.perf_counter()
        turn_rows = self._turn_rows(goals, pool, rows, big)  # once a step, for the searches and for PIBT
        self._plan(todo, must, budget, not self._from_scratch, order, rank, cells, goals, busy, rows, pool, big, t,
                   turn_rows)
        self._from_scratch = False
        t_planned = time.perf_counter()
        # PIBT executes the plans: each robot's first choice is its plan's next cell.
        preferred = self._preferred(cells, goals, working, t)
        tie = self.rng.random(self.n_cells + 1)
        t_pibt = time.perf_counter()
        nxt = self._execute(cells, goals, working, order, preferred, tie, pool, rows, big, turn_rows, t, started)
        t_moved = time.perf_counter()
        if self.motion == "turn":  # where each robot's plan goes next: a robot staying turns towards it
            self.next_moves = next_moves(self._path, self._t0, self._len, self._kind, cells, t)
        advance_flow(self._flow, self._nbr, self._path, self._t0, self._len, self._kind, t)
        self._break_deadlock(n, t)
        self._t += 1
        sec, parts = self.seconds, (t_book - t_rows, t_planned - t_plan, t_moved - t_pibt)
        sec["routes"] += parts[0]
        sec["planning"] += parts[1]
        sec["pibt"] += parts[2]
        sec["bookkeeping"] += time.perf_counter() - t_in - sum(parts)
        return nxt

    def _progress_of(self, cells, goals, working, pool, rows, big, t) -> tuple[np.ndarray, np.ndarray]:
        """Each robot's progress on its task, recorded: new goals, the best
        distance to go so far and when it was reached, jams. Returns
        ``(redo, group)``: which robots need a plan (at rest, a new goal,
        off their plan) and each one's priority group (0 at work, 1 on a
        station it is not bound for, 2 on its way, 3 idle)."""
        n = len(cells)
        at_rest = working | (goals < 0)
        active = ~at_rest
        group = np.full(n, 2, dtype=np.int64)
        group[working] = 0
        group[~working & (goals < 0)] = 3
        group[active & self._on_station[cells] & (goals != cells)] = 1
        # at work or at rest: not stuck
        self._goals[at_rest] = goals[at_rest]
        self._progress[at_rest] = t
        self._best[at_rest] = _FAR
        new_goal = active & (goals != self._goals)
        self._goals[new_goal] = goals[new_goal]
        self._since[new_goal] = 0
        self._best[new_goal] = _FAR
        self._boost[new_goal] = 0.0
        same = active & ~new_goal
        self._since[same] += 1
        redo = at_rest | new_goal | (same & ~self._on_plan(cells, t))
        d = np.full(n, _FAR, dtype=np.int64)
        d[active] = pool[rows[active], cells[active]]
        d[d >= big] = _FAR
        closer = active & (d < self._best)
        self._best[closer] = d[closer]
        self._progress[closer] = t
        waited = t - self._progress
        jammed = np.flatnonzero(active & ~closer & (waited > 0) & (waited % self.stuck_window == 0))
        for i in jammed.tolist():
            # A robot jammed for a whole stuck window (say, in a dead end whose
            # only way out is held by a robot that wants its cell) draws a new
            # random priority above everybody unjammed, and keeps it for the
            # rest of its task: sooner or later the jammed pair changes order.
            self._boost[i] = 1.0 + float(self.rng.random())
            self.stats["jams"] += 1
            self.events.append((t, "jam", f"robot {i} made no progress for {int(waited[i])} steps"))
        return redo, group

    def _searches(self, n: int) -> int:
        """The searches a step of ``n`` robots may make, at most."""
        budget = max(1, int(np.ceil(n * _BUDGET)))
        if self.motion == "turn":
            budget = max(budget, min(int(np.ceil(n * _TURN_SHARE)), _TURN_SEARCHES))
        return budget

    def _todo(self, order, rank, redo, active, budget, cells, t) -> tuple[np.ndarray, np.ndarray]:
        """The robots to plan this step, in rank order, and which of them must
        be (``(todo, must)``): everybody from scratch, or those that need a
        plan and, while the budget lasts after them, plans ``replan`` steps
        old, the oldest first, up to ``ceil(n / replan)`` a step."""
        n = len(order)
        if self._from_scratch:
            self._start_afresh(cells, t)
            return order, np.ones(n, dtype=np.bool_)
        due = np.flatnonzero(active & ~redo & (self._kind == _PATH) & (t - self._t0 >= self.replan))
        quota = min(-(-n // self.replan), max(0, budget - int(np.count_nonzero(redo & active))))
        if len(due) > quota:  # the oldest plans first
            due = due[np.lexsort((rank[due], self._t0[due]))[:quota]]
        todo = np.concatenate([np.flatnonzero(redo), due])
        return todo[np.argsort(rank[todo], kind="stable")], redo

    def _preferred(self, cells, goals, working, t) -> np.ndarray:
        """Each robot's first choice for PIBT: its plan's next cell (its last
        past the plan's end); an idle robot its own cell, unless it is on a
        station (-1: none)."""
        n = len(cells)
        k = t - self._t0 + 1
        length = self._len
        has = (self._kind == _PATH) & (k > 0)
        inside = has & (k < length)
        idx = np.arange(n)
        preferred = np.full(n, -1, dtype=np.int64)
        preferred[inside] = self._path[idx[inside], k[inside]]
        past = has & ~inside  # beyond its plan: stays at its last cell
        preferred[past] = self._path[idx[past], length[past] - 1]
        idle = ~working & (goals < 0)  # idle: stays put, unless it is on a station
        preferred[idle] = np.where(self._on_station[cells[idle]], -1, cells[idle])
        return preferred

    def _break_deadlock(self, n: int, t: int) -> None:
        """More than half the fleet without progress for the stuck window (and
        ``_deadlocked``): every priority drawn afresh, everybody planned from
        scratch next step. (Busy and idle robots count as making progress.)"""
        stuck = int(np.count_nonzero(t - self._progress >= self.stuck_window))
        if stuck * 2 > n and self._deadlocked(t):
            self.events.append((t, "deadlock", f"{stuck} of {n} robots made no progress for {self.stuck_window} steps"))
            self.stats["deadlocks"] += 1
            self._tie = self.rng.random(n)
            self._since = self.rng.permutation(n).astype(np.int64)
            self._progress[:] = t
            self._from_scratch = True  # plan from scratch next step

    def _deadlocked(self, t: int) -> bool:
        """Whether more than half the fleet without progress for the stuck
        window is a deadlock to break (every priority drawn afresh, every
        robot planned from scratch): here, always."""
        return True

    def _search_budget(self, budget: int, started: float) -> int:
        """The searches this step may make: ``budget``, a count (a subclass
        with a budget in seconds lowers it)."""
        return budget

    def _execute(self, cells, goals, working, order, preferred, tie, pool, rows, big, turn_rows, t,
                 started) -> np.ndarray:
        """The plans executed for one step: every robot's next cell, by PIBT,
        each robot's first choice its plan's next cell (``preferred``). In
        the turn model PIBT's costs count the turns: a robot pushed aside
        goes ahead if it can."""
        heads = self._headings if self.motion == "turn" else np.zeros(0, dtype=np.int64)
        return pibt_kernel(cells, self._nbr, pool, rows, self._free_cost, big, order, preferred, working, tie, heads,
                     *turn_rows)

    def _reachable(self, cells, goals, busy, pool, rows, big, t) -> np.ndarray:
        """``goals`` with -1 for robots that cannot reach theirs (closed cells
        cut them off, ``set_closed``): those stay put, and may be pushed aside,
        until the way opens. Each such robot and goal is reported once
        (``events``, kind ``unreachable``; ``stats["unreachable"]``)."""
        has = (goals >= 0) & (busy == 0)
        cut = np.zeros(len(goals), dtype=np.bool_)
        cut[has] = pool[rows[has], cells[has]] >= big
        new = np.flatnonzero(cut & (self._cut_goal != goals))
        for i in new.tolist():
            self.stats["unreachable"] += 1
            self.events.append((t, "unreachable", f"robot {i} cannot reach its goal {self.w.cell(int(goals[i]))} "
                                                  f"from {self.w.cell(int(cells[i]))}: closed cells cut it off"))
        self._cut_goal = np.where(cut, goals, -1)
        if not cut.any():
            return goals
        goals = goals.copy()
        goals[cut] = -1
        return goals

    def set_closed(self, cell_ids: Sequence[int] | np.ndarray) -> None:
        """Close these cells (and open every other): nobody plans or is pushed
        into them (a robot standing in one may leave), and the route table
        learns its routes again round them (``RouteTable.set_closed``)."""
        ids = np.unique(np.asarray(cell_ids, dtype=np.int64))
        if ids.size and (ids[0] < 0 or ids[-1] >= self.n_cells):
            bad = int(ids[0] if ids[0] < 0 else ids[-1])
            raise SchedulerError(f"closed cell id {bad} is not a cell of {self.w.name}")
        if not isinstance(self.table, RouteTable):
            raise SchedulerError("closing cells needs a route table learned on demand "
                                 "(fleet.planners.routes.RouteTable)")
        self.table.set_closed(ids)
        if self.turn_table is not None:  # the searches' routes over headings too
            self.turn_table.set_closed(ids)
        nbr = np.array(self.w.neighbors, dtype=np.int32)  # a copy: the map's own is read-only
        if ids.size:
            shut = np.isin(nbr, ids)
            nbr[shut] = np.broadcast_to(np.arange(self.n_cells, dtype=np.int32)[:, None], nbr.shape)[shut]
        # Every plan may cross a closed cell now: all are void, planned afresh at
        # the next step (their moves leave the flow counts first, on the old moves).
        self._flow[:] = 0
        self._kind[self._kind == _PATH] = _NONE
        self._nbr = nbr
        self.closed = ids
        self._from_scratch = True

    def _turn_rows(self, goals: np.ndarray, pool: np.ndarray, rows: np.ndarray,
                   big: int) -> tuple[np.ndarray, np.ndarray, int]:
        """The turn model's route rows for the goals in use (the searches' and
        PIBT's costs, which count the turns): ``(pool, rows, big)`` as ``_rows``
        gives them; in the grid model an empty pool and the grid's rows."""
        if self.motion != "turn":
            return pool[:0], rows, big
        return self._rows(goals, self.turn_table)

    def replan_all(self) -> None:
        """Plan every robot from scratch at the next step."""
        self._from_scratch = True

    def _start_afresh(self, cells: np.ndarray, t: int) -> None:
        """Empty the table but for every robot's cell at ``t`` (each robot is
        planned from scratch next, in priority order)."""
        self._res.clear()
        hold_cells(self._res.view, cells, t)
        self.stats["full_replans"] += 1

    def _plan(self, todo, must, budget, keep, order, rank, cells, goals, busy, rows, pool, big, t,
              turn_rows) -> None:
        plans = (self._path, self._t0, self._len, self._kind, self._hold_steps, self._work_until)
        before = self._counts.copy()
        expanded = self._space.expanded
        self._res.set_priorities(rank)
        m = plan_robots(np.ascontiguousarray(todo, dtype=np.int64), must, budget, keep, order, cells, goals, busy,
                         rows, pool, big, self._res.view, self._nbr, self._flow, self.contraflow, t, self.window,
                         self.hold, self._space.max_expansions, self._tie_cells, plans, self._space.work,
                         self._replanned, self._counts, BUMP_HELD, self._headings, *turn_rows[:2], self._lanes)
        self.replanned = self._replanned[:m].tolist()
        self.stats["robot_replans"] += int(self._counts[0] - before[0])
        self.stats["no_path"] += int(self._counts[1] - before[1])
        self.stats["bumped"] += int(self._counts[2] - before[2])
        self.stats["expansions"] += self._space.expanded - expanded


#: The planning kernel under the name the command line looks for to say it is compiling (``fleet.cli``).
_plan_robots = plan_robots
