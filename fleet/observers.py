"""What watches the simulation loop: one step's outcome and its observers.

The loop (``fleet.loop``) hands every step to its observers as a
``StepOutcome``; each observer does one job: the metrics (one definition of
every figure, ``fleet.metrics``), the independent plan validator, the fault
check, the LoRR output's ticks, the route relearner. The recorder's observer
is in ``fleet.recording``. Anything with ``start``, ``step`` and ``end`` can
watch a run: pass it in ``fleet.simulate(config, observers=[...])``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from fleet.envs.dynamics import CLOCKWISE, COUNTER, FORWARD, HEADINGS, TURN_WAIT
from fleet.envs.maps import Warehouse
from fleet.logs.planviz import mapf_codes
from fleet.metrics import FleetMetrics, is_waiting
from fleet.planners.validate import PlanError, StepValidator

__all__ = ["FaultCheckObserver", "LoRRObserver", "MetricsObserver", "Observer", "ObserverProtocol",
           "RelearningObserver", "StepOutcome", "ValidationObserver", "write_lorr"]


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
    scheduler: Any  # the policy's scheduler (None for a policy without one)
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


class Observer:
    """Something that watches the loop: ``start`` with the first
    observations (step 0), ``step`` after every step, ``end`` when the run is
    done (not called when it stops on an error)."""

    def start(self, first: StepOutcome) -> None:
        pass

    def step(self, outcome: StepOutcome) -> None:
        pass

    def end(self) -> None:
        pass


@runtime_checkable
class ObserverProtocol(Protocol):
    """What ``fleet.simulate`` accepts as an observer: ``start`` with step 0's
    outcome, ``step`` after every step, ``end`` when the run is done (not
    called when it stops on an error). ``Observer`` is a base class with all
    three doing nothing."""

    def start(self, first: StepOutcome) -> None: ...

    def step(self, outcome: StepOutcome) -> None: ...

    def end(self) -> None: ...


class MetricsObserver(Observer):
    def __init__(self, metrics: FleetMetrics) -> None:
        self.metrics = metrics

    def step(self, o: StepOutcome) -> None:
        self.metrics.observe(o.before, o.after, o.infos, o.rewards, o.planner_seconds)


class ValidationObserver(Observer):
    """The plan validator (``fleet.planners.validate``, no code shared with the
    scheduler) on every step as it happens."""

    def __init__(self, warehouse: Warehouse, names: list[str]) -> None:
        self.check = StepValidator(warehouse, names).check

    def start(self, first: StepOutcome) -> None:
        self.check(0, first.after)

    def step(self, o: StepOutcome) -> None:
        self.check(o.step, o.after)


class FaultCheckObserver(Observer):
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


class LoRRObserver(Observer):
    """The ticks of each step, for the LoRR output (``fleet.logs.lorr``): from the
    env's tick record, or, with one tick per action, from each robot's
    action and how its cell and heading changed; for a grid run, from how its
    cell changed. ``errands`` (a ``fleet.logs.planviz.ErrandLog``) collects
    the tasks of a run that is not a LoRR problem's."""

    def _headings(self, infos: dict) -> np.ndarray:
        return np.array([HEADINGS.index(infos[a]["heading"]) for a in self.names], dtype=np.int64)

    def __init__(self, out, env, names: list[str], errands=None) -> None:
        self.out, self.env, self.names, self.errands = out, env, names, errands

    def start(self, first: StepOutcome) -> None:
        if self.errands is not None:
            self.errands.start([first.infos[a]["goal"] for a in self.names])

    def step(self, o: StepOutcome) -> None:
        if self.errands is not None:
            self.errands.step(o.step, o.after, [o.infos[a]["goal"] for a in self.names],
                              [o.infos[a]["tasks_completed"] for a in self.names],
                              [o.old_infos[a]["tasks_completed"] for a in self.names])
        env = self.env
        busy = np.array([o.old_infos[a]["goal"] is not None for a in self.names], dtype=bool)
        if self.out.action_model == "MAPF":
            codes = mapf_codes(np.array(o.before), np.array(o.after))
            self.out.step(codes[None], codes[None], busy, o.planner_seconds)
            return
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


def write_lorr(out, source, env, errands=None) -> None:
    """Write the LoRR output of the run so far (tasks, events, delays from the
    source and the env, or, for a run that is not a LoRR problem's, from
    ``errands``)."""
    f = env.faults
    if errands is not None:
        out.write(tasks_finished=errands.finished, events=errands.events,
                  tasks=[(k, 0, [(r, c)]) for k, r, c in errands.tasks],
                  delays=f.delay_log if f is not None else [], schedule=errands.schedule)
        return
    p = source.problem
    cells = env.warehouse.cells
    tasks = [(k, t, [tuple(int(v) for v in cells[c]) for c in p.task_cells(line)]) for k, t, line in source.reveal_log]
    out.write(tasks_finished=source.finished, events=source.events, tasks=tasks,
              delays=f.delay_log if f is not None else [], schedule=source.schedule_log)


class RelearningObserver(Observer):
    """``retable(step, waits)`` after every step; a table it returns routes the
    scheduler from the next step on."""

    def __init__(self, retable, metrics: FleetMetrics, scheduler) -> None:
        self.retable, self.metrics, self.scheduler = retable, metrics, scheduler

    def step(self, o: StepOutcome) -> None:
        new = self.retable(o.step, self.metrics.waits)
        if new is not None:
            self.scheduler.set_table(new)
