"""The lifelong simulation loop: environment, scheduler (the policy), validation.

One loop for every run: the environment hosts the robots and the task
source, the lifelong scheduler is the policy handed its observations, the
metrics and, optionally, a recorder observe each step. ``tasks="endpoints"``
is the RHCR protocol (robots start on the home cells, every goal a uniformly
random pick endpoint, throughput = tasks finished per step);
``tasks="pickpack"`` runs orders: pick and drop times, a backlog or a Poisson
order stream, stations serving one robot at a time.

>>> result = simulate("seed", robots=3, steps=30, tasks="endpoints", starts="random", seed=1)
>>> result.collisions, result.steps
(0, 30)
>>> run = simulate("seed", robots=4, steps=200, tasks="pickpack", starts="random", order_rate=360.0)
>>> run.metrics["orders_delivered"] > 0, run.collisions
(True, 0)
"""

from __future__ import annotations

import functools
import gc
import math
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from fleet.envs.dynamics import CLOCKWISE, COUNTER, FORWARD, HEADINGS, TURN_WAIT, resolve_targets
from fleet.envs.errors import EnvError, FleetError
from fleet.envs.faults import FOREVER, FaultModel
from fleet.envs.maps import Warehouse, load_map
from fleet.envs.tasks import PickPackTasks
from fleet.envs.warehouse_v0 import parallel_env
from fleet.metrics import FleetMetrics, is_waiting
from fleet.planners.qlearning import train
from fleet.planners.scheduler import LifelongScheduler
from fleet.planners.validate import PlanError, StepValidator

__all__ = ["SchedulerPolicy", "SimResult", "StepOutcome", "goal_table", "order_source", "simulate"]

_DOING_CODE = {None: -1, "forward": FORWARD, "clockwise": CLOCKWISE, "counter": COUNTER}  # infos' "doing"

#: The largest dense table (goals x cells) ``--learn-congestion`` takes on; its
#: working arrays hold several numbers per (goal, cell, action). For scale:
#: kiva-33x46's 480 endpoints are 0.6 million pairs, warehouse-10-20-10-2-1's 2,776
#: are 16 million, warehouse-20-40-10-2-1's 10,356 are 234 million.
DENSE_PAIRS = 50_000_000

#: Default pick and drop times of ``pickpack`` runs, seconds.
PICK_TIME = 5.0
DROP_TIME = 5.0


@dataclass(frozen=True)
class SimResult:
    """What one run did."""

    robots: int
    steps: int
    seed: int
    tasks_completed: int
    throughput: float  # tasks per step
    ms_per_step: float  # scheduler time
    collisions: int
    stalled: bool
    deadlocks_broken: int
    seconds: float
    stats: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)  # fleet.metrics.FleetMetrics.summary()

    def to_dict(self) -> dict:
        return asdict(self)


def goal_table(warehouse: Warehouse, tasks: str, memory: int | str | None = None, dense: bool = False,
               motion: str = "grid"):
    """The shared route table for a task mode: a ``RouteTable`` that learns
    each goal's routes the first time a robot is sent there, under the memory
    cap ``memory`` (bytes, or ``"512M"``, ``"2G"``; default
    ``fleet.planners.routes.DEFAULT_MEMORY``, 1 GiB, and ``TURN_MEMORY``, 2 GiB, for
    turning robots, whose scheduler's table over headings takes the same
    cap). With ``dense`` the dense
    ``QTable`` over every pick endpoint (and the packaging stations, where
    tasks visit them), learned ahead by synchronous sweeps: what
    ``--learn-congestion`` learns again from."""
    if not dense:
        from fleet.planners.routes import DEFAULT_MEMORY, TURN_MEMORY, RouteTable

        if memory is None:
            memory = TURN_MEMORY if motion == "turn" else DEFAULT_MEMORY
        return RouteTable(warehouse, memory=memory)
    goals = [int(g) for g in warehouse.endpoint_ids]
    if tasks in ("pickpack", "single"):
        goals += [int(s) for s in warehouse.require_stations() if int(s) not in set(goals)]
    if len(goals) * warehouse.n_cells > DENSE_PAIRS:
        raise EnvError(f"--learn-congestion re-learns a dense table of every goal, and {len(goals)} goals x "
                       f"{warehouse.n_cells} cells of {warehouse.name} is more than it takes ({DENSE_PAIRS:,} "
                       "goal-cell pairs); run without it on this map")
    return train(warehouse, warehouse.cells_of(goals), mode="sweep", until_optimal=True)


def order_source(
    pick_time: float = PICK_TIME,
    drop_time: float = DROP_TIME,
    order_rate: float | None = None,
    backlog: int | None = None,
    step_seconds: float = 1.0,
) -> PickPackTasks:
    """The ``pickpack`` task source for times in seconds (rounded up to whole
    steps of ``step_seconds``) and an order stream (orders per hour)."""
    def steps_of(value: float, name: str) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise EnvError(f"{name} must be a number of seconds >= 0, got {value!r}")
        return math.ceil(value / step_seconds - 1e-9)

    return PickPackTasks(pick_steps=steps_of(pick_time, "pick_time"), drop_steps=steps_of(drop_time, "drop_time"),
                         order_rate=order_rate, backlog=backlog, step_seconds=step_seconds)


def simulate(
    map: str | Warehouse,
    robots: int,
    steps: int,
    *,
    seed: int = 0,
    tasks: str = "endpoints",
    starts: str = "homes",
    pick_time: float = PICK_TIME,
    drop_time: float = DROP_TIME,
    order_rate: float | None = None,
    backlog: int | None = None,
    table=None,
    route_memory: int | str | None = None,
    window: int = 32,
    replan: int = 16,
    validate: bool = True,
    record: str | Path | None = None,
    step_seconds: float = 1.0,
    progress=None,
    learn_congestion: bool = False,
    retable=None,
    faults: FaultModel | None = None,
    fault_response: str = "robust",
    motion: str = "grid",
    agent_counter: int = 1,
    ticks: int | None = None,
    lorr_output: str | Path | None = None,
    time_limit: float = 1.0,
    record_process: bool = True,
    step_budget: float | None = None,
    step_iterations: int | None = None,
    lanes: float | None = None,
) -> SimResult:
    """Run the lifelong loop for ``steps`` steps and measure it.

    The plan validator (``fleet.planners.validate``, no code shared with the
    scheduler) checks the whole trajectory; a fleet counts as stalled when
    more than half the robots made no progress over the scheduler's stuck
    window at least once (the scheduler then breaks the jam). With ``record``
    a ``logs.Recorder`` observes every step and writes the run to that MCAP
    file; the file is closed, and valid, whatever stops the loop (what
    stopped it is logged as an ``interrupted`` event). The recorder runs in a
    second process (``fleet.logs.background``), so the loop only hands each step
    over; ``record_process=False`` writes in the loop's own thread (the same
    bytes, more time per step).

    ``pick_time``, ``drop_time`` (seconds), ``order_rate`` (orders per hour,
    a Poisson stream) and ``backlog`` (orders waiting at the start) shape
    ``pickpack`` runs (see ``fleet.envs.tasks.PickPackTasks``); with neither a
    rate nor a backlog, robots always have an order.

    ``table`` is the shared route table (default: ``goal_table``, which
    learns each goal's routes when a robot is first sent there, under the
    memory cap ``route_memory``).

    ``learn_congestion`` keeps the shared Q-table learning from the run:
    every 100 steps it is learned again with each cell costing more the more
    robots waited in it (``fleet.planners.congestion.CongestionLearner``), and the
    scheduler routes by the new table.

    ``retable(step, waits)``, if given, is called after every step with the
    step number and the ``(H, W)`` waits-per-cell counts so far; a ``QTable``
    it returns replaces the scheduler's table from the next step on (the
    learned-congestion experiment's hook).

    ``faults`` (an ``fleet.envs.faults.FaultModel``) makes robots late, break down
    and cells close; ``fault_response`` is how the fleet answers
    (``SchedulerPolicy``): ``robust`` (the default), or the two baselines
    ``replan`` (everybody planned afresh at every new fault) and ``wait``
    (lockstep: the whole fleet waits while any robot is delayed or stopped).
    The summary's ``faults`` gives the delays, breakdowns and robot-steps lost.

    ``motion="turn"`` runs the robots of the League of Robot Runners' turn
    model (headings; forward, turn, wait): the scheduler plans cell moves and
    ``SchedulerPolicy`` turns them into actions.

    ``step_budget`` (seconds) or ``step_iterations`` (LNS neighbourhoods, for
    runs that a seed reproduces bit for bit) plans with the anytime planner
    (``fleet.planners.operations.OperationScheduler``: EPIBT over short operations,
    then windowed LNS until the budget is spent); ``step_iterations=0`` is
    EPIBT alone. The summary's ``step_budget`` then says which budget ran
    and how many steps took longer, and ``planner_ms`` holds every step's
    planning time (the policy's whole call, as the budget counts it).
    ``lanes`` is the anytime planner's guidance (``fleet.planners.guidance``): the
    cost of a move against its crisscross lane, 0 for none, None for lanes
    on a dense floor only; the summary's ``guidance`` says which ran.
    """
    w = load_map(map)
    table = table or goal_table(w, tasks, route_memory, dense=learn_congestion, motion=motion)
    if learn_congestion and retable is None:
        from fleet.planners.congestion import CongestionLearner

        retable = CongestionLearner(table)
    source = tasks
    if tasks == "pickpack":
        source = order_source(pick_time, drop_time, order_rate, backlog, step_seconds)
    elif order_rate is not None or backlog is not None:
        raise EnvError(f"an order rate or backlog needs tasks='pickpack', not {tasks!r}")
    if ticks is not None:
        steps = -(-int(ticks) // max(1, int(agent_counter)))
    env = parallel_env(map=w, n_robots=robots, tasks=source, starts=starts, max_cycles=steps, shelves="block",
                       faults=faults, motion=motion, agent_counter=agent_counter, max_ticks=ticks)
    anytime = step_budget is not None or step_iterations is not None
    if lanes is not None and not anytime:
        raise FleetError("lanes guide the anytime planner: give a step_budget or step_iterations too")
    if anytime:
        from fleet.planners.operations import OperationScheduler

        scheduler = OperationScheduler(w, table, step_budget=step_budget, step_iterations=step_iterations, seed=seed,
                                       motion=motion, lanes=lanes)
    else:
        scheduler = LifelongScheduler(w, table, window=window, replan=replan, seed=seed, motion=motion)
    obs, infos = env.reset(seed=seed)
    names = list(env.possible_agents)
    policy = SchedulerPolicy(w, scheduler, names, fault_response, motion, ticks=agent_counter)
    policy.faults(env.fault_events, env.state)
    first_goals = np.unique([w.cell_id(infos[a]["goal"]) for a in names if infos[a]["goal"] is not None])
    table.learn(first_goals)  # learned ahead: the routes to the goals the robots start with
    if scheduler.turn_table is not None:  # and the turn model's routes over headings
        scheduler.turn_table.learn(first_goals)
    scheduler.reset(len(names))  # set up before the first step, which then only plans
    metrics = FleetMetrics(w, names, step_seconds)
    observers: list = [_MetricsObserver(metrics)]
    if validate:
        observers.append(_ValidationObserver(w, names))
        if env.fault_model is not None:
            observers.append(_FaultCheckObserver(w, names, agent_counter))
    recorder = None
    if record is not None:
        from fleet.logs import Recorder

        meta = {"robots": robots, "seed": seed, "steps": steps, "tasks": _task_name(tasks),
                "starts": starts if isinstance(starts, str) else "given",
                **({"orders": _order_meta(source)} if tasks == "pickpack" else {}),
                "scheduler": {"window": window, "replan": replan, "contraflow": scheduler.contraflow,
                              "stuck_window": scheduler.stuck_window},
                "learn_congestion": bool(learn_congestion)}
        orders_of = source if tasks == "pickpack" else None
        errands = getattr(source, "errands_now", None)
        if record_process:  # the same file, written by a second process
            from fleet.logs.background import BackgroundRecorder

            recorder = BackgroundRecorder(record, w, step_seconds=step_seconds, metadata=meta,
                                          builder=_StepBuilder(w, names))
            observers.append(_RawRecordingObserver(recorder, env, w, names, orders_of, metrics, errands))
        else:
            recorder = Recorder(record, w, step_seconds=step_seconds, metadata=meta)
            observers.append(_RecordingObserver(recorder, w, names, orders_of, metrics, errands))
    lorr = None
    if lorr_output is not None:
        if motion != "turn":
            raise EnvError("the LoRR output is of turning robots (its MAPF_T model): run with motion='turn' "
                           "(--motion turn)")
        if not hasattr(source, "reveal_log"):
            raise EnvError("the LoRR output needs the tasks of a LoRR problem (--problem FILE.json)")
        from fleet.logs.lorr import LoRROutput

        lorr = LoRROutput(lorr_output, [obs[a]["cell"] for a in names],
                          [obs[a]["heading"] for a in names], agent_counter, time_limit,
                          "2026 LoRR" if getattr(source.problem, "edition", 2023) == 2026 else "2023 LoRR",
                          budget={"seconds": step_budget, "iterations": step_iterations} if anytime else None)
        observers.append(_LoRRObserver(lorr, env, names))
    if retable is not None:
        observers.append(_RelearningObserver(retable, metrics, scheduler))
    closed = policy.closed
    first = StepOutcome(0, names, [], policy.cells_of(obs), {}, infos, {}, 0.0, scheduler, env.fault_events,
                        frozenset(), closed)
    t0 = time.perf_counter()
    # Everything set up so far (the map, the tables, the env) lives to the end:
    # out of the collector's sight, a full collection no longer walks it. At
    # 8,000 robots one took 75 ms, every third step, and freed nothing.
    gc.freeze()
    stop = None
    try:
        for o in observers:
            o.start(first)
        before, step = first.after, 0
        while env.agents:
            s = time.perf_counter()
            actions = policy(obs, infos)
            planned = time.perf_counter() - s
            old_infos, closed = infos, policy.closed
            obs, rewards, _, _, infos = env.step(actions)
            step += 1
            policy.faults(env.fault_events, env.state)
            outcome = StepOutcome(step, names, before, policy.cells_of(obs), old_infos, infos, rewards, planned,
                                  scheduler, env.fault_events, closed, policy.closed)
            for o in observers:
                o.step(outcome)
            before = outcome.after
            if progress is not None:
                progress(step, steps)
        for o in observers:
            o.end()
    except BaseException as exc:
        stop = exc
        raise
    finally:
        # After a Ctrl-C a second one must not cut the files' closing short: it is
        # ignored until they are closed (and the caller's handler then restored).
        calm = isinstance(stop, KeyboardInterrupt) and threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if calm else None
        try:
            gc.unfreeze()
            if tasks == "pickpack":
                metrics.add_orders(source.orders, source.waiting)
            if recorder is not None:  # closes the file, with an ``interrupted`` event if the loop failed
                recorder.__exit__(type(stop) if stop is not None else None, stop, None)
            if lorr is not None:
                _write_lorr(lorr, source, env)
        finally:
            if calm:
                signal.signal(signal.SIGINT, previous)
    seconds = time.perf_counter() - t0
    stats = dict(scheduler.stats)
    if retable is not None and hasattr(retable, "history"):
        stats["relearned"] = len(retable.history)
    summary = metrics.summary()
    if anytime:
        took = np.array(metrics.planner_step_seconds)
        summary["step_budget"] = {
            "seconds": step_budget, "iterations": step_iterations,
            "steps_over": int(np.count_nonzero(took > step_budget)) if step_budget else 0,
            "steps_over_10pct": int(np.count_nonzero(took > 1.1 * step_budget)) if step_budget else 0,
            "lns_neighbourhoods_per_step": scheduler.stats["lns_tried"] / max(1, metrics.steps)}
        summary["planner_ms"] = [round(1000.0 * v, 3) for v in metrics.planner_step_seconds]
        summary["guidance"] = {"lanes": scheduler.lane_cost}  # what a move against its lane cost (0: none)
    if getattr(getattr(source, "problem", None), "edition", None) == 2026:  # the task pool: tasks of several errands
        summary["pool"] = {"tasks_finished": source.finished, "errands": len(source.events), "ticks": env.ticks,
                           "ticks_per_action": agent_counter}
    if env.fault_model is not None:
        f = env.faults
        span = env.ticks if agent_counter > 1 else metrics.steps  # with ticks per action, faults count ticks
        summary["faults"] = {"delays": f.delays, "breakdowns": f.breakdowns, "robot_steps_lost": f.lost,
                             "robot_steps_lost_share": f.lost / max(1, span * robots),
                             "unit": "tick" if agent_counter > 1 else "step",
                             "unreachable_goals": scheduler.stats["unreachable"], "response": fault_response}
    return SimResult(
        robots=robots,
        steps=metrics.steps,
        seed=seed,
        tasks_completed=summary["tasks_completed"],
        throughput=summary["throughput_per_step"],
        ms_per_step=summary["ms_per_step"],
        collisions=metrics.collisions,
        stalled=scheduler.stats["deadlocks"] > 0,
        deadlocks_broken=scheduler.stats["deadlocks"],
        seconds=seconds,
        stats=stats,
        metrics=summary,
    )


def _task_name(tasks) -> str:
    return tasks if isinstance(tasks, str) else type(tasks).__name__


# ------------------------------------------------------------------ the loop
class SchedulerPolicy:
    """The adapter between PettingZoo and the scheduler: observations and
    infos to cell ids, goals and work left; the scheduler's next cells to
    actions (0 up, 1 right, 2 down, 3 left, 4 wait). Robots keep their index
    in ``names``; a robot with no task (its info's goal is ``None``) has goal
    -1 and waits where it is unless pushed aside.

    In the turn model (``motion="turn"``) the scheduler still plans moves
    from cell to cell, and the adapter turns them into the robots' actions,
    as the League of Robot Runners' default planner does: a robot facing the
    way of its next move drives forward; one that is not turns towards it
    (clockwise or counter-clockwise, whichever is shorter) and stays. Robots
    planned into the cell of a robot that stays stay too, down the chain
    (``fleet.envs.dynamics.resolve_targets``, the env's own rule), and a robot
    that stays turns meanwhile towards where it is going, so no action sent
    can collide. Their plans broke, and the scheduler replans them.
    """

    def __init__(self, warehouse: Warehouse, scheduler: LifelongScheduler, names: list[str],
                 fault_response: str = "robust", motion: str = "grid", ticks: int = 1) -> None:
        if fault_response not in FAULT_RESPONSES:
            raise EnvError(f"fault response must be one of {', '.join(FAULT_RESPONSES)}, got {fault_response!r}")
        if motion not in ("grid", "turn"):
            raise EnvError(f"motion must be 'grid' or 'turn', got {motion!r}")
        self.motion, self.warehouse = motion, warehouse
        self.index, self.scheduler, self.names = warehouse.index, scheduler, names
        self._nbrs = warehouse.neighbors  # action a leads from cell c to neighbors[c, a]
        self.response = fault_response
        self.closed = frozenset()  # cell ids closed now
        self.ticks = int(ticks)  # execution ticks per action (the env's agent_counter)

    def faults(self, events: list, state: Callable[[], np.ndarray]) -> None:
        """The faults the env reported for the coming step: closed cells
        (from the global state's closed-cell layer; ``state`` is the env's
        ``state``, read only when a cell closes or opens) go to the scheduler;
        under ``replan`` any new fault makes the scheduler plan everybody afresh."""
        if any(kind in ("closed", "reopened") for kind, _, _ in events):
            rows, cols = np.nonzero(state()[4])
            ids = self.index[rows, cols]
            self.scheduler.set_closed(ids)
            self.closed = frozenset(ids.tolist())
        if self.response == "replan" and any(kind in ("delay", "breakdown") for kind, _, _ in events):
            self.scheduler.replan_all()

    def cells_of(self, obs: dict) -> list[tuple[int, int]]:
        return [(int(obs[a]["cell"][0]), int(obs[a]["cell"][1])) for a in self.names if a in obs]

    def __call__(self, obs: dict, infos: dict) -> dict[str, int]:
        started = time.perf_counter()  # a step budget counts from here
        names, index = [a for a in self.names if a in obs], self.index
        rc = np.array([obs[a]["cell"] for a in names], dtype=np.int64).reshape(-1, 2)
        grc = np.array([obs[a]["goal"] for a in names], dtype=np.int64).reshape(-1, 2)
        cells = index[rc[:, 0], rc[:, 1]].astype(np.int64)
        goals = index[grc[:, 0], grc[:, 1]].astype(np.int64)
        goals[[infos[a]["goal"] is None for a in names]] = -1  # no task: the observation's goal is its own cell
        busy = np.array([infos[a].get("busy", 0) for a in names], dtype=np.int64)
        # Delayed or stopped: held where it stands for as long as the env says
        # (broken for good: for ever), like a robot at work.
        late = np.array([infos[a].get("delayed", 0) for a in names], dtype=np.int64)
        stop = np.array([infos[a].get("stopped", 0) for a in names], dtype=np.int64)
        stop[stop < 0] = FOREVER
        frozen = (late > 0) | (stop > 0)
        turn = self.motion == "turn"
        if frozen.any() and self.response == "wait":  # lockstep: nobody moves, the plans wait too
            return dict.fromkeys(names, TURN_WAIT if turn else 4)
        heading = np.array([obs[a]["heading"] for a in names], dtype=np.int64) if turn else None
        ticks = self.ticks
        if ticks > 1:  # the env counts delays in ticks; a robot part way through an action goes on with it
            late = -(-late // ticks)
            stop = np.where(stop >= FOREVER, FOREVER, -(-stop // ticks))
            env_cells, env_heading = cells.copy(), heading.copy()
            doing = np.array([_DOING_CODE[infos[a].get("doing")] for a in names], dtype=np.int64)
            driving = doing == FORWARD
            cells[driving] = self._nbrs[cells[driving], heading[driving]]  # planned from where it will be
            turning = (doing == CLOCKWISE) | (doing == COUNTER)
            heading[turning] = (heading[turning] + np.where(doing[turning] == CLOCKWISE, 1, 3)) % 4
            busy = np.where(doing >= 0, np.maximum(busy, 1), busy)
            if len(np.unique(cells)) < len(cells):  # (never expected) two robots on one cell: as they stand
                cells[:] = env_cells
        busy = np.maximum(busy, np.maximum(late, stop))
        if self.scheduler.plans_actions:  # the world's actions come from the planner
            nxt = np.asarray(self.scheduler.step(cells, goals, busy, heading, started=started), dtype=np.int64)
            if turn and self.scheduler.motion == "turn":
                act = self.scheduler.actions.copy()
                if ticks > 1:
                    act = self._tick_safe(env_cells, env_heading, driving, act)
                return dict(zip(names, act.tolist(), strict=True))
        elif turn and self.scheduler.motion == "turn":
            nxt = np.asarray(self.scheduler.step(cells, goals, busy, heading), dtype=np.int64)
        else:
            nxt = np.asarray(self.scheduler.step(cells, goals, busy), dtype=np.int64)
        # The direction of each move: the first neighbour slot that leads there (4, wait, if none).
        hit = self._nbrs[cells] == nxt[:, None]
        hit &= nxt[:, None] != cells[:, None]
        act = np.where(hit.any(axis=1), hit.argmax(axis=1), 4)
        if turn:
            if self.scheduler.motion == "turn":  # a robot planned to stay may be planned to turn: towards its next move
                ahead = self.scheduler.next_moves
                side = (self._nbrs[cells] == ahead[:, None]) & (ahead[:, None] >= 0)
                d = side.argmax(axis=1)
                turn_to = (act == 4) & side.any(axis=1) & (d != heading)
                act[turn_to] = 5 + d[turn_to]  # turn towards d, staying
            act = self._turn_actions(cells, nxt, act, heading)
            if ticks > 1:
                act = self._tick_safe(env_cells, env_heading, driving, act)
        return dict(zip(names, act.tolist(), strict=True))

    def _tick_safe(self, cells, heading, driving, act) -> np.ndarray:
        """With actions that take several ticks, a drive may begin only into
        a free cell nobody else is driving into, or behind a robot driving
        out of it the same way (``fleet.envs.dynamics.resolve_ticks``): other
        drives wait, and so do the robots behind them, down the chain."""
        w = self.warehouse
        n = len(cells)
        fw = act == FORWARD
        into = self._nbrs[cells, heading]
        occupant = np.full(w.n_cells + 1, -1, dtype=np.int64)
        occupant[cells] = np.arange(n)
        owner = np.zeros(w.n_cells + 1, dtype=bool)
        owner[into[driving]] = True  # claimed by a drive under way
        while True:
            o = occupant[np.where(fw, into, w.shelf)]
            oo = np.maximum(o, 0)
            leaving = (fw[oo] | driving[oo]) & (heading[oo] == heading)
            bad = fw & (((o >= 0) & ~leaving) | owner[np.where(fw, into, w.shelf)])
            if not bad.any():
                break
            fw &= ~bad
        act = act.copy()
        act[(act == FORWARD) & ~fw] = TURN_WAIT
        return act

    def _turn_actions(self, cells, nxt, way, heading) -> np.ndarray:
        """The turn model's actions for moves ``cells -> nxt`` in directions ``way`` (4: none)."""
        planned_turn = way >= 5  # planned to turn in place (way - 5: towards)
        way = np.where(planned_turn, way - 5, way)
        moving = (way < 4) & ~planned_turn
        stays = moving & (way != heading)  # must turn first
        target = np.where(moving & ~stays, nxt, cells)
        # robots planned into the cell of one that stays stay too (the env's chain rule)
        _, blocked, _ = resolve_targets(self.warehouse, cells, target, np.zeros(len(cells), dtype=bool))
        forward = moving & ~stays & ~blocked
        act = np.full(len(cells), TURN_WAIT, dtype=np.int64)
        act[forward] = FORWARD
        turning = (moving | planned_turn) & ~forward & (way != heading) & (way < 4)
        act[turning & ((way - heading) % 4 == 3)] = COUNTER
        act[turning & ((way - heading) % 4 != 3)] = CLOCKWISE
        return act


#: How the fleet answers faults (``SchedulerPolicy``).
FAULT_RESPONSES = ("robust", "replan", "wait")


@dataclass
class StepOutcome:
    """What one step did, as the loop hands it to its observers: the robots'
    cells before and after it (``(row, col)``, in ``names`` order), the env's
    infos before and after, its rewards, and the scheduler's planning time."""

    step: int
    names: list[str]
    before: list[tuple[int, int]]
    after: list[tuple[int, int]]
    old_infos: dict
    infos: dict
    rewards: dict
    planner_seconds: float
    scheduler: LifelongScheduler
    fault_events: list = field(default_factory=list)  # the env's, for the coming step
    closed: frozenset = frozenset()  # cell ids closed during this step
    closed_next: frozenset = frozenset()  # cell ids closed for the coming step

    @functools.cached_property
    def waiting(self) -> list[bool]:
        """Which robots waited this step (``fleet.metrics.is_waiting``, the one definition)."""
        return [is_waiting(b, a, self.infos[n]) for n, b, a in zip(self.names, self.before, self.after, strict=True)]

    @functools.cached_property
    def finished(self) -> list[str]:
        return [a for a in self.names if self.rewards.get(a, 0.0) > 0]

    @functools.cached_property
    def collided(self) -> list[str]:
        return [a for a in self.names if self.infos[a]["collided"]]


class _Observer:
    """Something that watches the loop: ``start`` with the first
    observations (step 0), ``step`` after every step, ``end`` when the run is
    done (not called when it stops on an error)."""

    def start(self, first: StepOutcome) -> None:
        pass

    def step(self, outcome: StepOutcome) -> None:
        pass

    def end(self) -> None:
        pass


class _MetricsObserver(_Observer):
    def __init__(self, metrics: FleetMetrics) -> None:
        self.metrics = metrics

    def step(self, o: StepOutcome) -> None:
        self.metrics.observe(o.before, o.after, o.infos, o.rewards, o.planner_seconds)


class _ValidationObserver(_Observer):
    """The plan validator (``fleet.planners.validate``, no code shared with the
    scheduler) on every step as it happens."""

    def __init__(self, warehouse: Warehouse, names: list[str]) -> None:
        self.check = StepValidator(warehouse, names).check

    def start(self, first: StepOutcome) -> None:
        self.check(0, first.after)

    def step(self, o: StepOutcome) -> None:
        self.check(o.step, o.after)


class _FaultCheckObserver(_Observer):
    """Faults kept, checked from the env's infos and the closed cells alone:
    no robot reported delayed or stopped before a step moves in it, and no
    robot enters a cell closed during the step (a ``PlanError`` naming the
    robot, the step and the cell otherwise). With ``ticks`` per step (the
    env's ``agent_counter``) delays count ticks, and a robot delayed for
    fewer than a step's ticks may finish a drive before the step ends."""

    def __init__(self, warehouse: Warehouse, names: list[str], ticks: int = 1) -> None:
        self.index, self.names, self.ticks = warehouse.index, names, ticks

    def step(self, o: StepOutcome) -> None:
        for k, a in enumerate(self.names):
            b, c = o.before[k], o.after[k]
            if b == c:
                continue
            info = o.old_infos[a]
            late, stop = info.get("delayed", 0), info.get("stopped", 0)
            if late >= self.ticks or stop < 0 or stop >= self.ticks:
                raise PlanError(f"step {o.step}: {a} moved from {b} to {c} while delayed or stopped")
            if int(self.index[c]) in o.closed:
                raise PlanError(f"step {o.step}: {a} entered the closed cell {c}")


class _LoRRObserver(_Observer):
    """The ticks of each step, for the LoRR output (``fleet.logs.lorr``): from the
    env's tick record, or, with one tick per action, from each robot's
    action and how its cell and heading changed."""

    def __init__(self, out, env, names: list[str]) -> None:
        self.out, self.env, self.names = out, env, names

    def _headings(self, infos: dict) -> np.ndarray:
        return np.array([HEADINGS.index(infos[a]["heading"]) for a in self.names], dtype=np.int64)

    def step(self, o: StepOutcome) -> None:
        env = self.env
        busy = np.array([o.old_infos[a]["goal"] is not None for a in self.names], dtype=bool)
        if env.agent_counter > 1:
            self.out.step(env.tick_actions, env.tick_commands, busy, o.planner_seconds)
            return
        moved = np.array([b != c for b, c in zip(o.before, o.after, strict=True)], dtype=bool)
        turn = (self._headings(o.infos) - self._headings(o.old_infos)) % 4
        actual = np.full(len(self.names), TURN_WAIT, dtype=np.int8)
        actual[turn == 1] = CLOCKWISE
        actual[turn == 3] = COUNTER
        actual[moved] = FORWARD
        collided = np.array([o.infos[a]["collided"] if a in o.infos else False for a in self.names], dtype=bool)
        asked = actual.copy()
        asked[collided] = FORWARD
        self.out.step(actual[None], asked[None], busy, o.planner_seconds)


def _write_lorr(out, source, env) -> None:
    """Write the LoRR output of the run so far (tasks, events, delays from the source and the env)."""
    p = source.problem
    cells = env.warehouse.cells
    tasks = [(k, t, [tuple(int(v) for v in cells[c]) for c in p.task_cells(line)]) for k, t, line in source.reveal_log]
    f = env.faults
    out.write(tasks_finished=source.finished, events=source.events, tasks=tasks,
              delays=f.delay_log if f is not None else [], schedule=source.schedule_log)


class _RelearningObserver(_Observer):
    """``retable(step, waits)`` after every step; a table it returns routes the
    scheduler from the next step on."""

    def __init__(self, retable, metrics: FleetMetrics, scheduler: LifelongScheduler) -> None:
        self.retable, self.metrics, self.scheduler = retable, metrics, scheduler

    def step(self, o: StepOutcome) -> None:
        new = self.retable(o.step, self.metrics.waits)
        if new is not None:
            self.scheduler.set_table(new)


class _RecordingObserver(_Observer):
    """The recorder's view of each step: robots, metrics, events, routes."""

    def __init__(self, recorder, warehouse: Warehouse, names: list[str], orders: PickPackTasks | None,
                 metrics: FleetMetrics, errands=None) -> None:
        self.recorder, self.names, self.metrics = recorder, names, metrics
        self.errands = errands  # each robot's (task, errand, errands), for tasks of several errands
        self.cell_rc = [(int(r), int(c)) for r, c in warehouse.cells]
        self.orders = _OrderLog(orders, names, warehouse) if orders is not None else None
        self.done = self.collisions = 0

    def start(self, first: StepOutcome) -> None:
        events = _events(0, self.names, None, first.infos) + (self.orders.events(0) if self.orders else [])
        events += self._faults(first)
        self.recorder.step(0, _states(self.names, first.after, first.infos, errands=self._errands()),
                           self._metrics(0, 0), events, closed=self._closed(first))

    def step(self, o: StepOutcome) -> None:
        self.done += len(o.finished)
        self.collisions += len(o.collided)
        sched = o.scheduler
        routes = {self.names[i]: [self.cell_rc[c] for c in sched.plan_of(i)] for i in sched.replanned}
        events = _events(o.step, self.names, o.old_infos, o.infos, o.finished, o.collided, sched)
        if self.orders is not None:
            events += self.orders.events(o.step)
        events += self._faults(o)
        states = _states(self.names, o.after, o.infos, o.waiting, self._errands())
        self.recorder.step(o.step, states, self._metrics(o.step, sum(o.waiting)), events, routes or None,
                           closed=self._closed(o))

    def _errands(self):
        return self.errands() if self.errands is not None else None

    def _faults(self, o: StepOutcome) -> list:
        """The env's fault events for the coming step, for /fleet/events."""
        from fleet.logs import Event

        out = []
        for kind, who, steps in o.fault_events:
            if kind == "delay":
                out.append(Event("warning", self.names[who], "delay", f"delayed for {steps} steps"))
            elif kind == "breakdown":
                what = "for good" if steps < 0 else f"for {steps} steps"
                out.append(Event("error", self.names[who], "breakdown", f"broken down {what}, blocks its cell"))
            elif kind == "repaired":
                out.append(Event("info", self.names[who], "repaired", "repaired, moving again"))
            else:  # closed, reopened: a cell
                cell = self.cell_rc[who]
                span = "" if kind == "reopened" else (" for good" if steps < 0 else f" for {steps} steps")
                out.append(Event("warning" if kind == "closed" else "info", "", kind, f"cell {cell} {kind}{span}"))
        return out

    def _closed(self, o: StepOutcome) -> list | None:
        """The cells closed for the coming step, when that changed (for /map)."""
        if not any(kind in ("closed", "reopened") for kind, _, _ in o.fault_events):
            return None
        return sorted(self.cell_rc[c] for c in o.closed_next)

    def end(self) -> None:
        self.recorder.congestion(self.metrics.waits)  # the metrics' count, by the same definition of waiting

    def _metrics(self, step: int, waiting: int) -> dict:
        return _recorded_metrics(step, self.done, waiting, self.collisions, self._orders())

    def _orders(self) -> tuple[int, int] | None:
        """Orders delivered and waiting, in pickpack runs."""
        return (self.orders.delivered, self.orders.source.waiting) if self.orders is not None else None


def _recorded_metrics(step: int, done: int, waiting: int, collisions: int, orders: tuple[int, int] | None) -> dict:
    """``/fleet/metrics`` of a step: the tasks done so far, throughput, waiting robots,
    collisions so far, and in pickpack runs the orders delivered and waiting."""
    out = {"tasks_completed": done, "throughput": done / step if step else 0.0, "waiting": waiting,
           "collisions": collisions}
    if orders is not None:
        out["orders_delivered"], out["orders_waiting"] = orders
    return out


def _this_steps(scheduler_events: list, step: int) -> list:
    """The scheduler's events of the step that led to ``step`` (and any later),
    from the end of its list, in their order."""
    tail = []
    for event in reversed(scheduler_events):
        if event[0] < step - 1:
            break
        tail.append(event)
    return tail[::-1]


class _RawRecordingObserver(_RecordingObserver):
    """The same view of each step for a ``BackgroundRecorder``: the loop hands
    over the env's arrays (``info_arrays``), the replanned robots' cell ids and
    the few events only it can see; ``_StepBuilder``, in the writing process,
    makes of them what ``_RecordingObserver`` makes in the loop (the same
    file, byte for byte), so no per-robot Python runs in the loop."""

    def __init__(self, recorder, env, *args, **kwargs) -> None:
        super().__init__(recorder, *args, **kwargs)
        self.env = env
        self.index = {a: k for k, a in enumerate(self.names)}

    def _payload(self, o: StepOutcome, sched) -> tuple:
        events = (self.orders.events(o.step) if self.orders else []) + self._faults(o)
        plans = tail = None
        if sched is not None:
            plans = {i: sched.plan_of(i) for i in sched.replanned} or None
            tail = _this_steps(sched.events, o.step)
        arrays = self.env.info_arrays(self.names)
        keys = tuple(arrays)  # one array of rows pickles in a tenth of the time of eight arrays
        packed = np.vstack([arrays["rc"].T] + [arrays[k] for k in keys[1:]])
        return (o.step, keys, packed, len(sched.replanned) if sched is not None else 0, tail, plans,
                [tuple(e) for e in events], self._orders(), self._errands(), self._closed(o))

    def start(self, first: StepOutcome) -> None:
        self.recorder.step_raw(self._payload(first, None))

    def step(self, o: StepOutcome) -> None:
        self.recorder.step_raw(self._payload(o, o.scheduler))


class _StepBuilder:
    """In the writing process: ``_RawRecordingObserver``'s payload turned into
    ``Recorder.step``'s arguments, by the functions ``_RecordingObserver`` uses."""

    def __init__(self, warehouse: Warehouse, names: list[str]) -> None:
        self.warehouse, self.names = warehouse, names
        self.cell_rc: list | None = None
        self.before = self.infos = self.counts = None
        self.done = self.collisions = 0

    def __call__(self, payload: tuple) -> tuple:
        from types import SimpleNamespace

        from fleet.envs.warehouse_v0 import infos_from_arrays
        from fleet.logs import Event

        step, keys, packed, replanned, tail, plans, extra, orders, errands, closed = payload
        names = self.names
        if self.cell_rc is None:
            self.cell_rc = [tuple(rc) for rc in self.warehouse.cells.tolist()]
        arrays = {"rc": packed[:2].T, **{k: packed[2 + j] for j, k in enumerate(keys[1:])}}
        arrays["collided"] = arrays["collided"].astype(bool)
        infos = infos_from_arrays(self.warehouse, names, arrays)
        after = [tuple(rc) for rc in arrays["rc"].tolist()]
        # a robot finished a task this step where it reached its goal: its count went up (its reward was > 0)
        count = arrays["tasks_completed"]
        done = [] if self.counts is None else [names[k] for k in np.flatnonzero(count > self.counts).tolist()]
        self.counts = count.copy()
        if step == 0:
            events = _events(0, names, None, infos)
            states = _states(names, after, infos, errands=errands, plain=True)
            waiting = 0
        else:
            wait = [is_waiting(b, a, infos[n]) for n, b, a in zip(names, self.before, after, strict=True)]
            hit = [a for a in names if infos[a]["collided"]]
            self.done += len(done)
            self.collisions += len(hit)
            sched = SimpleNamespace(replanned=range(replanned), events=tail)
            events = _events(step, names, self.infos, infos, done, hit, sched)
            states = _states(names, after, infos, wait, errands, plain=True)
            waiting = sum(wait)
        events += [Event(*e) for e in extra]
        metrics = _recorded_metrics(step, self.done, waiting, self.collisions, orders)
        cell_rc = self.cell_rc
        routes = {names[i]: [cell_rc[c] for c in path] for i, path in plans.items()} if plans else None
        self.before, self.infos = after, infos
        return step, states, metrics, events, routes, closed


def _states(names, cells, infos, waiting=None, errands=None, plain=False):
    """The robots as the recorder sees them, a waiting robot (``StepOutcome.waiting``)
    drawn as ``waiting``; ``errands``: each robot's errand (tasks of several errands).
    ``plain``: as plain tuples in ``RobotState``'s order (what a ``BackgroundRecorder``
    sends on, built in a fifth of the time)."""
    from fleet.logs import RobotState

    out = []
    for k, a in enumerate(names):
        r, c = cells[k]
        info = infos[a]
        if info["stopped"]:
            phase = "stopped"
        elif info["delayed"]:
            phase = "delayed"
        else:
            phase = "waiting" if waiting is not None and waiting[k] else info["phase"]
        state = (a, r, c, phase, info["goal"], info.get("heading"), errands[k] if errands is not None else None)
        out.append(state if plain else RobotState._make(state))
    return out


def _order_meta(source: PickPackTasks) -> dict:
    return {"pick_steps": source.pick_steps, "drop_steps": source.drop_steps, "order_rate": source.order_rate,
            "backlog": source.backlog}


class _OrderLog:
    """Turns the order source's log into /fleet/events, step by step: each
    order's arrival, assignment, pick and delivery (with its cycle time)."""

    def __init__(self, source: PickPackTasks, names: list[str], warehouse: Warehouse) -> None:
        self.source, self.names, self.cell = source, names, warehouse.cell
        self.seen = 0  # orders announced
        self.held = [None] * len(names)  # the order each robot held, and whether it was picked
        self.delivered = 0

    def events(self, step: int) -> list:
        from fleet.logs import Event

        src, out = self.source, []
        orders = src.orders
        for o in orders[self.seen:]:
            out.append(Event("info", "", "order_arrived", f"order {o.id} for pick {self.cell(o.pick)}"))
        self.seen = len(orders)
        for k, name in enumerate(self.names):
            now = src.order_of(k)
            was = self.held[k]
            if was is not None and (now is None or now.id != was[0]):
                o = orders[was[0]]
                out.append(Event("info", name, "order_delivered",
                                 f"order {o.id} delivered at {self.cell(o.station)}, "
                                 f"{o.cycle_time} steps after it arrived"))
                self.delivered += 1
                was = None
            if now is not None:
                if was is None:
                    out.append(Event("info", name, "order_assigned", f"order {now.id} to pick {self.cell(now.pick)}"))
                    was = (now.id, False)
                if now.picked >= 0 and not was[1]:
                    out.append(Event("info", name, "order_picked",
                                     f"order {now.id} picked, to station {self.cell(now.station)}"))
                    was = (now.id, True)
            self.held[k] = was
        return out


def _events(step, names, old_infos, infos, finished=(), hit=(), scheduler=None):
    """What happened at a step, for /fleet/events."""
    from fleet.logs import Event

    out = []
    for a in finished:
        out.append(Event("info", a, "task_finished", f"task {infos[a]['tasks_completed']} finished"))
    # A new goal is a new task (at a goal, or after the work there).
    for a in names:
        info = infos[a]
        goal = info["goal"]
        if goal is not None and (old_infos is None or old_infos[a]["goal"] != goal) and (
                info["phase"] in ("to_pick", "to_station")):
            out.append(Event("info", a, "task_assigned", f"{info['phase']} {tuple(goal)}"))
    for a in hit:
        out.append(Event("warning", a, "collision", "move blocked by another robot"))
    if scheduler is not None:
        if len(scheduler.replanned) > 1:
            out.append(Event("info", "", "replan", f"{len(scheduler.replanned)} robots replanned"))
        for t, kind, text in _this_steps(scheduler.events, step):
            if t == step - 1 and kind in ("deadlock", "jam"):
                out.append(Event("warning", "", "deadlock", text))
            elif t == step - 1 and kind == "unreachable":
                robot = int(text.split()[1])  # the scheduler's message: "robot {index} cannot reach ..."
                out.append(Event("warning", names[robot], "unreachable", text))
    return out


def free_flow(warehouse: Warehouse, robots: int, tasks: str = "endpoints", work_steps: int = 0,
               sources: int = 512, seed: int = 0) -> float:
    """Tasks per step if nobody ever waited: robots divided by the mean trip.

    ``endpoints``: the mean BFS distance between distinct endpoints of the
    largest part of the map (exact up to ``sources`` endpoints; beyond, the
    mean over all endpoints seen from ``sources`` of them drawn at random with
    ``seed``: the bound of a 10,000-endpoint map in seconds, not minutes).
    ``pickpack``: a task is a trip between a pick and its nearest station
    (either way), plus half an order's ``work_steps`` (pick and drop time).
    """
    from fleet.planners.bfs import distance_table

    ep = warehouse.endpoint_ids
    ep = ep[np.isin(ep, warehouse.largest_component())]
    if tasks == "pickpack":
        d = distance_table(warehouse, warehouse.require_stations())[:, ep].astype(float)
        d[d < 0] = np.nan
        return robots / (float(np.nanmean(np.nanmin(d, axis=0))) + work_steps / 2.0)
    src = ep if len(ep) <= sources else np.sort(np.random.default_rng(seed).choice(ep, sources, replace=False))
    d = distance_table(warehouse, src)[:, ep].astype(float)
    d[src[:, None] == ep[None, :]] = np.nan
    return robots / float(np.nanmean(d))
