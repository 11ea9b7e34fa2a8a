"""The lifelong simulation loop: the environment, a policy and the observers.

``run(setup, policy, observers)`` steps the world of a prepared run
(``fleet.setup.Setup``) to its end: each step it asks the policy for the
robots' actions, steps the world (``fleet.envs.world.World``, the state and
rules under the PettingZoo env, without the env's observations, which the
loop does not read) and hands the outcome to every observer: the metrics,
the independent validator, the recorder and any the caller adds. Whoever
planned, the run is validated, measured and recorded the same way.
``fleet.simulate`` is the front door.
"""

from __future__ import annotations

import gc
import signal
import threading
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fleet.envs.dynamics import CLOCKWISE, COUNTER, FORWARD
from fleet.envs.errors import EnvError, FleetError
from fleet.envs.world import World, infos_from_arrays
from fleet.logs.recorder import HeldSignals
from fleet.metrics import FleetMetrics
from fleet.observers import (
    FaultCheckObserver,
    LoRRObserver,
    MetricsObserver,
    RelearningObserver,
    StepOutcome,
    ValidationObserver,
    write_lorr,
)
from fleet.planners.scheduler import LifelongScheduler
from fleet.policy import ExternalPolicy, Policy, SchedulerPolicy, WorldView
from fleet.recording import RecordingObserver, StepBuilder, order_meta
from fleet.setup import Setup, order_source

__all__ = ["SimResult", "run"]


@dataclass(frozen=True)
class SimResult:
    """What one run did."""

    robots: int
    steps: int
    seed: int
    tasks_completed: int
    throughput: float  # tasks per step
    ms_per_step: float  # the policy's time
    collisions: int
    stalled: bool
    deadlocks_broken: int
    seconds: float
    stats: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)  # fleet.metrics.FleetMetrics.summary()

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class _Run:
    """One run's moving parts, as ``run`` assembles them."""

    setup: Setup
    env: World  # the world the robots live in
    source: Any
    scheduler: Any  # a LifelongScheduler or OperationScheduler, or None for an outside policy
    policy: Any  # SchedulerPolicy or ExternalPolicy
    metrics: FleetMetrics
    names: list[str]
    recorder: Any = None
    lorr: Any = None
    errands: Any = None  # a run's tasks for its LoRR output, where it is not a LoRR problem's
    retable: Any = None  # the route relearner, if any
    first_seconds: float = 0.0  # learning the first goals' routes, before the loop: part of the first step


def _scheduler(setup: Setup):
    """fleet's own scheduler for the run: the anytime planner with a step budget, else the lifelong one."""
    c = setup.config
    if c.step_budget is not None or c.step_iterations is not None:
        from fleet.planners.operations import OperationScheduler

        return OperationScheduler(setup.warehouse, setup.table, step_budget=c.step_budget,
                                  step_iterations=c.step_iterations, seed=c.seed, motion=setup.motion, lanes=c.lanes)
    if c.lanes is not None:
        raise FleetError("lanes guide the anytime planner: give a step_budget or step_iterations too")
    return LifelongScheduler(setup.warehouse, setup.table, window=c.window, replan=c.replan, seed=c.seed,
                             motion=setup.motion)


#: Route learning a step with a 2024 problem (``RunConfig.learn_states``): about half its 1 s on two cores.
LEARN_STATES_2024 = 10_000_000


def _start(setup: Setup, policy: Policy | None) -> tuple[_Run, dict]:
    """The world reset, the policy ready, the first goals' routes learned."""
    c, w = setup.config, setup.warehouse
    source = setup.source
    if source == "pickpack":
        source = order_source(c.pick_time, c.drop_time, c.order_rate, c.backlog, c.step_seconds, c.assign,
                              setup.table)
    elif c.order_rate is not None or c.backlog is not None:
        raise EnvError(f"an order rate or backlog needs tasks='pickpack', not {setup.tasks!r}")
    world = World(w, setup.robots, tasks=source, starts=setup.starts, faults=setup.faults, motion=setup.motion,
                  agent_counter=setup.agent_counter, shelves="block", max_cycles=setup.steps, max_ticks=setup.ticks)
    world.reset(seed=c.seed)
    names = [f"robot_{i}" for i in range(setup.robots)]
    infos = world_infos(world, names)
    if policy is None:
        scheduler = _scheduler(setup)
        learn = c.learn_states
        if learn is None and getattr(setup.problem, "edition", None) == 2024:
            learn = LEARN_STATES_2024
        adapter: Any = SchedulerPolicy(w, scheduler, names, c.fault_response, setup.motion, ticks=setup.agent_counter,
                                       learn_states=learn)
        adapter.faults(world.fault_events, world.state)
        first = np.unique(world.goals[world.goals >= 0])
        t0 = time.perf_counter()
        if learn is None:  # learned ahead (else the first steps learn what fits in each)
            setup.table.learn(first)  # the routes to the goals the robots start with
            if scheduler.turn_table is not None:  # and the turn model's routes over headings
                scheduler.turn_table.learn(first)
        scheduler.reset(len(names))  # set up before the first step, which then only plans
        # the first tasks are known only at the first step (LoRR reveals them after the preprocessing):
        # learning their routes is that step's planning
        first_seconds = time.perf_counter() - t0
    else:
        scheduler, first_seconds = None, 0.0
        view = WorldView(w, len(names), setup.motion, c.seed, c.step_seconds)
        adapter = ExternalPolicy(policy, view, names, c.step_budget)
        adapter.faults(world.fault_events, world.state)
    metrics = FleetMetrics(w, names, c.step_seconds)
    return _Run(setup, world, source, scheduler, adapter, metrics, names, first_seconds=first_seconds), infos


_DOING = {FORWARD: "forward", CLOCKWISE: "clockwise", COUNTER: "counter"}  # an action under way, in infos


def world_infos(world: World, names: list[str]) -> dict[str, dict]:
    """The robots' infos, as the PettingZoo env gives them (without the action
    masks, which nobody in the loop reads), from the world's arrays."""
    out = infos_from_arrays(world.warehouse, names, world.info_arrays())
    if world.agent_counter > 1:
        for name, a, k in zip(names, world.doing.tolist(), world.counter.tolist(), strict=True):
            out[name]["doing"] = _DOING[a] if k > 0 else None
            out[name]["counter"] = k
    return out


def _observers(r: _Run, record: Path | None, record_process: bool, validate: bool, retable: Any) -> list:
    """fleet's own observers of the run: metrics, checks, recording, LoRR output, relearning."""
    setup, w, names = r.setup, r.setup.warehouse, r.names
    out: list = [MetricsObserver(r.metrics)]
    if validate:
        out.append(ValidationObserver(w, names))
        if r.env.fault_model is not None:
            out.append(FaultCheckObserver(w, names, setup.agent_counter))
    if record is not None:
        r.recorder = _recorder(r, record, record_process)
        orders = r.source if setup.tasks == "pickpack" else None
        out.append(RecordingObserver(r.recorder, r.env, w, names, orders, r.metrics,
                                     getattr(r.source, "errands_now", None)))
    if setup.config.lorr_output is not None:
        r.lorr = _lorr_output(r)
        out.append(LoRRObserver(r.lorr, r.env, names, r.errands))
    if retable is None and setup.config.learn_congestion and r.scheduler is not None:
        from fleet.planners.congestion import CongestionLearner

        retable = CongestionLearner(setup.table)
    if retable is not None:
        r.retable = retable
        out.append(RelearningObserver(retable, r.metrics, r.scheduler))
    return out


def _recorder(r: _Run, record: Path, record_process: bool):
    """The MCAP recorder of the run: in a second process, or in the loop's thread."""
    setup, c, w = r.setup, r.setup.config, r.setup.warehouse
    sched = r.scheduler
    meta = {"robots": setup.robots, "seed": c.seed, "steps": setup.steps, "tasks": _task_name(setup.source),
            "starts": setup.starts if isinstance(setup.starts, str) else "given",
            **({"orders": order_meta(r.source)} if setup.tasks == "pickpack" else {}),
            "scheduler": ({"window": c.window, "replan": c.replan, "contraflow": sched.contraflow,
                           "stuck_window": sched.stuck_window} if sched is not None else "outside"),
            "learn_congestion": bool(c.learn_congestion)}
    if record_process:  # the same file, written by a second process
        from fleet.logs.background import BackgroundRecorder

        return BackgroundRecorder(record, w, step_seconds=c.step_seconds, metadata=meta,
                                  builder=StepBuilder(w, r.names))
    from fleet.logs import Recorder

    return Recorder(record, w, step_seconds=c.step_seconds, metadata=meta)


def _lorr_output(r: _Run):
    """The Start-Kit's output file of the run (``fleet.logs.lorr``): a LoRR
    problem's in its edition's format; any other run's in the 2023 format,
    which PlanViz reads for grid and turning robots alike, with its map in
    PlanViz's letters beside it (``fleet.logs.planviz``)."""
    setup, c = r.setup, r.setup.config
    from fleet.logs.lorr import LoRROutput

    anytime = c.step_budget is not None or c.step_iterations is not None
    budget = {"seconds": c.step_budget, "iterations": c.step_iterations} if anytime else None
    if hasattr(r.source, "reveal_log"):  # a LoRR problem, of turning robots (RunConfig refuses grid ones)
        edition = f"{getattr(r.source.problem, 'edition', 2023)} LoRR"
        return LoRROutput(c.lorr_output, list(r.env.rc), r.env.headings.tolist(), setup.agent_counter, 1.0,
                          edition, budget=budget)
    from fleet.logs.planviz import ErrandLog, map_beside, planviz_map
    from fleet.outputs import write_safely

    model = "MAPF_T" if setup.motion == "turn" else "MAPF"
    headings = r.env.headings.tolist() if setup.motion == "turn" else [0] * setup.robots
    out = LoRROutput(c.lorr_output, list(r.env.rc), headings, setup.agent_counter, 1.0, "2023 LoRR", budget=budget,
                     action_model=model, problem=False)
    write_safely(map_beside(c.lorr_output), "--lorr-output", "the PlanViz map beside it",
                 lambda path: path.write_text(planviz_map(setup.warehouse), encoding="utf-8"))
    r.errands = ErrandLog()
    return out


def _task_name(tasks) -> str:
    return tasks if isinstance(tasks, str) else type(tasks).__name__


def run(setup: Setup, policy: Policy | None = None, observers: Sequence[Any] = (), *, record: Path | None = None,
        progress: Any = None, record_process: bool = True, validate: bool = True, retable: Any = None) -> SimResult:
    """Run ``setup`` to its end and measure it (see the module docstring).

    ``policy``: a ``fleet.policy.Policy`` (default: fleet's scheduler).
    ``observers``: more watchers of every step (``fleet.observers``), after
    fleet's own. ``record``: the MCAP file to write (in a second process
    unless ``record_process`` is False: the same bytes). ``progress(step,
    steps)`` is called after every step. ``retable(step, waits)`` may return
    a new route table for the scheduler (the learned-congestion hook).
    """
    r, infos = _start(setup, policy)
    watchers = _observers(r, record, record_process, validate, retable) + list(observers)
    first = StepOutcome(0, r.names, [], _cells(r.env), {}, infos, {}, 0.0, r.scheduler, r.env.fault_events,
                        frozenset(), r.policy.closed)
    t0 = time.perf_counter()
    # Everything set up so far (the map, the tables, the env) lives to the end:
    # out of the collector's sight, a full collection no longer walks it.
    gc.freeze()
    stop = None
    try:
        _steps(r, watchers, first, infos, progress)
    except BaseException as exc:
        stop = exc
        raise
    finally:
        _close(r, stop, t0)
    return _result(r, time.perf_counter() - t0)


def _cells(world: World) -> list[tuple[int, int]]:
    """Every robot's ``(row, col)``, in robot order."""
    return [(r, c) for r, c in world.rc.tolist()]


def _steps(r: _Run, watchers: list, first: StepOutcome, infos: dict, progress: Any) -> None:
    """The loop proper: policy, world, observers, step after step."""
    world, policy, names, steps = r.env, r.policy, r.names, r.setup.steps
    for o in watchers:
        o.start(first)
    before, step = first.after, 0
    while world.alive.any():
        s = time.perf_counter()
        actions = policy(world, infos)
        # the task assignment made at the end of the last step belongs to this step's planning (LoRR's
        # entry schedules, then plans, within one time limit)
        planned = time.perf_counter() - s + world.dispatch_seconds + (r.first_seconds if step == 0 else 0.0)
        old_infos, closed = infos, policy.closed
        result = world.step(actions)
        step += 1
        infos = world_infos(world, names)
        rewards = dict(zip([names[i] for i in result.robots.tolist()], result.rewards.tolist(), strict=True))
        policy.faults(world.fault_events, world.state)
        outcome = StepOutcome(step, names, before, _cells(world), old_infos, infos, rewards, planned,
                              r.scheduler, world.fault_events, closed, policy.closed)
        held = HeldSignals()  # every watcher sees the step, or none: a stop lands between steps
        try:
            for o in watchers:
                o.step(outcome)
        finally:
            held.release()
        before = outcome.after
        if progress is not None:
            progress(step, steps)
    for o in watchers:
        o.end()


def _close(r: _Run, stop: BaseException | None, t0: float) -> None:
    """The orders counted and the files closed, whatever stopped the loop;
    after a Ctrl-C (or a SIGTERM the command line turned into one), the
    figures of the steps done as ``stop.result``, a ``SimResult``."""
    # After a Ctrl-C a second one (or a SIGTERM) must not cut the files' closing
    # short: both are ignored until they are closed (and the caller's handlers
    # then restored).
    hold = isinstance(stop, KeyboardInterrupt) and threading.current_thread() is threading.main_thread()
    previous = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)} if hold else {}
    try:
        gc.unfreeze()
        if r.setup.tasks == "pickpack":
            r.metrics.add_orders(r.source.orders, r.source.waiting)
        if r.recorder is not None:  # closes the file, with an ``interrupted`` event if the loop failed
            r.recorder.__exit__(type(stop) if stop is not None else None, stop, None)
        if r.lorr is not None:
            write_lorr(r.lorr, r.source, r.env, r.errands)
        if hold:
            stop.result = _result(r, time.perf_counter() - t0)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _result(r: _Run, seconds: float) -> SimResult:
    """The run's figures."""
    setup, c, metrics, sched, retable = r.setup, r.setup.config, r.metrics, r.scheduler, r.retable
    sched_stats = dict(sched.stats) if sched is not None else {}
    if retable is not None and hasattr(retable, "history"):
        sched_stats["relearned"] = len(retable.history)
    if getattr(r.policy, "learn_states", None) is not None:  # robot-steps spent waiting for a goal's routes
        sched_stats["waited_for_routes"] = r.policy.held_back
    summary = metrics.summary()
    if sched is not None and (c.step_budget is not None or c.step_iterations is not None):
        took = np.array(metrics.planner_step_seconds)
        budget = c.step_budget
        summary["step_budget"] = {
            "seconds": budget, "iterations": c.step_iterations,
            "steps_over": int(np.count_nonzero(took > budget)) if budget else 0,
            "steps_over_10pct": int(np.count_nonzero(took > 1.1 * budget)) if budget else 0,
            "lns_neighbourhoods_per_step": sched.stats["lns_tried"] / max(1, metrics.steps)}
        summary["planner_ms"] = [round(1000.0 * v, 3) for v in metrics.planner_step_seconds]
        summary["guidance"] = {"lanes": sched.lane_cost}  # what a move against its lane cost (0: none)
    if getattr(getattr(r.source, "problem", None), "edition", None) in (2024, 2026):  # a pool of multi-errand tasks
        summary["pool"] = {"tasks_finished": r.source.finished, "errands": len(r.source.events),
                           "ticks": r.env.ticks, "ticks_per_action": setup.agent_counter}
    if r.lorr is not None:  # what the Start-Kit's file says of the planner's calls
        summary["lorr_output"] = r.lorr.timing()
    if r.env.fault_model is not None:
        f, ticked = r.env.faults, setup.agent_counter > 1
        span = r.env.ticks if ticked else metrics.steps  # with ticks per action, faults count ticks
        summary["faults"] = {"delays": f.delays, "breakdowns": f.breakdowns, "robot_steps_lost": f.lost,
                             "robot_steps_lost_share": f.lost / max(1, span * setup.robots),
                             "unit": "tick" if ticked else "step",
                             "unreachable_goals": sched_stats.get("unreachable", 0), "response": c.fault_response}
    deadlocks = sched_stats.get("deadlocks", 0)
    return SimResult(robots=setup.robots, steps=metrics.steps, seed=c.seed, tasks_completed=summary["tasks_completed"],
                     throughput=summary["throughput_per_step"], ms_per_step=summary["ms_per_step"],
                     collisions=metrics.collisions, stalled=deadlocks > 0, deadlocks_broken=deadlocks,
                     seconds=seconds, stats=sched_stats, metrics=summary)
