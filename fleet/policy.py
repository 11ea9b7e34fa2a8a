"""Policies: what decides every robot's action, step by step.

The simulation loop (``fleet.loop``) asks a policy for the robots' actions
and validates, measures and records what they do, whoever planned it. A
policy is anything that meets the ``Policy`` protocol:

- ``reset(world)`` once, before the first step, with the ``WorldView``: the
  map (``world.warehouse``: cells, neighbours, stations), the number of
  robots, their motion model and the seed;
- ``act(state, deadline)`` every step, with the ``State`` (each robot's
  cell, goal, heading and how many steps it must stay) and the
  ``time.perf_counter()`` value by which the actions are due (``math.inf``
  without a step budget); it returns one action code per robot, in robot
  order: with grid moves 0 up, 1 right, 2 down, 3 left, 4 wait; with
  turning robots (``fleet.envs.dynamics``) 0 forward, 1 clockwise, 2
  counter-clockwise, 3 wait.

Moves into an occupied cell or a swap are not carried out: the robot stays
and the step counts a collision (``SimResult.collisions``).

``SchedulerPolicy`` is fleet's own: the reservation scheduler
(``fleet.planners``) behind the same seam, adapted to the environment's
observations.

>>> import fleet, numpy as np
>>> class Stay:
...     def reset(self, world): self.n = world.robots
...     def act(self, state, deadline): return np.full(self.n, 4)
>>> fleet.simulate(fleet.RunConfig(robots=3, steps=20), policy=Stay()).tasks_completed
0
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from fleet.config import FAULT_RESPONSES
from fleet.envs.dynamics import CLOCKWISE, COUNTER, FORWARD, TURN_WAIT, resolve_targets
from fleet.envs.errors import EnvError, FleetError
from fleet.envs.faults import FOREVER
from fleet.envs.maps import Warehouse
from fleet.planners.scheduler import LifelongScheduler

__all__ = ["ExternalPolicy", "Policy", "SchedulerPolicy", "State", "WorldView"]



@dataclass(frozen=True)
class WorldView:
    """What a policy knows of the world before the first step."""

    warehouse: Warehouse
    robots: int
    motion: str  # grid or turn
    seed: int
    step_seconds: float


@dataclass(frozen=True)
class State:
    """The robots at the start of a step, in robot order (arrays of ``robots`` rows).

    ``cells`` and ``goals`` are ``(row, col)``; a robot without a task has
    goal ``(-1, -1)``. ``headings`` (turning robots only; 0 north, 1 east,
    2 south, 3 west) is None with grid moves. ``busy`` is how many more
    steps a robot must stay where it is (at work, delayed or broken down;
    ``fleet.envs.faults.FOREVER`` for a robot broken for good).
    ``closed`` holds the cells closed now."""

    step: int
    cells: np.ndarray
    goals: np.ndarray
    headings: np.ndarray | None
    busy: np.ndarray
    closed: frozenset


@runtime_checkable
class Policy(Protocol):
    """The seam between fleet's loop and a planner (see the module docstring)."""

    def reset(self, world: WorldView) -> None: ...

    def act(self, state: State, deadline: float) -> Sequence[int] | np.ndarray: ...


class SchedulerPolicy:
    """The adapter between the world and the scheduler: the world's arrays
    (``fleet.envs.world.World``) to cell ids, goals and work left; the
    scheduler's next cells to actions (0 up, 1 right, 2 down, 3 left, 4
    wait). Robots keep their index in ``names``; a robot with no task has
    goal -1 and waits where it is unless pushed aside.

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
                 fault_response: str = "robust", motion: str = "grid", ticks: int = 1,
                 learn_states: int | None = None) -> None:
        if fault_response not in FAULT_RESPONSES:
            raise EnvError(f"fault response must be one of {', '.join(FAULT_RESPONSES)}, got {fault_response!r}")
        if motion not in ("grid", "turn"):
            raise EnvError(f"motion must be 'grid' or 'turn', got {motion!r}")
        self.motion, self.warehouse = motion, warehouse
        self.index, self.scheduler, self.names = warehouse.index, scheduler, names
        self.position = {a: k for k, a in enumerate(names)}
        self._nbrs = warehouse.neighbors  # action a leads from cell c to neighbors[c, a]
        self.response = fault_response
        self.closed = frozenset()  # cell ids closed now
        self.ticks = int(ticks)  # execution ticks per action (the env's agent_counter)
        #: route learning a step, in states (None: no cap); robots whose goals do not fit wait (``_within_learning``)
        self.learn_states = learn_states
        self.held_back = 0  # robot-steps spent waiting for routes to be learned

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

    def _within_learning(self, goals: np.ndarray) -> np.ndarray:
        """``goals`` with the goals whose routes are not held, and do not fit in
        ``learn_states`` this step, taken away (-1: the robot waits a step):
        the goals wanted by the most robots first, then in robot order. The
        scheduler learns the rest as it plans."""
        tables = [t for t in (getattr(self.scheduler, "table", None), getattr(self.scheduler, "turn_table", None))
                  if t is not None and hasattr(t, "held_slots")]
        wanted, first, counts = np.unique(goals[goals >= 0], return_index=True, return_counts=True)
        if not tables or wanted.size == 0:
            return goals
        cost = np.zeros(wanted.size, dtype=np.int64)
        for t in tables:
            cost += (t.held_slots(wanted)[1] < 0) * t.n_states
        if cost.sum() <= self.learn_states:
            return goals
        order = np.lexsort((first, -counts))
        fits = np.zeros(wanted.size, dtype=bool)
        fits[order] = np.cumsum(cost[order]) <= self.learn_states
        fits |= cost == 0
        out = goals.copy()
        wait = (goals >= 0) & ~fits[np.searchsorted(wanted, np.maximum(goals, 0))]
        out[wait] = -1
        self.held_back += int(wait.sum())
        return out

    def env_actions(self, env) -> dict[str, int]:
        """The actions of the robots still in a PettingZoo ``env``'s run
        (``fleet.envs.warehouse_v0``), by agent name: the same planning, for
        code that steps the env itself."""
        live = np.array([self.position[a] for a in env.agents], dtype=np.intp)
        return dict(zip(env.agents, self(env.world, live=live).tolist(), strict=True))

    def __call__(self, world, infos: dict | None = None, live: np.ndarray | None = None) -> np.ndarray:
        """The actions of robots ``live`` (default: all) for the coming step,
        from the world's arrays (``fleet.envs.world.World``)."""
        started = time.perf_counter()  # a step budget counts from here
        idx = slice(None) if live is None else live
        cells = world.cells[idx].astype(np.int64)
        goals = world.goals[idx].astype(np.int64)  # -1: no task
        busy = world.busy[idx].astype(np.int64)
        # Delayed or stopped: held where it stands for as long as the world says
        # (broken for good: for ever), like a robot at work.
        f = world.faults
        if f is not None:
            late = f.delay_left[idx].astype(np.int64)
            stop = np.minimum(f.stop_left[idx], FOREVER).astype(np.int64)
        else:
            late = stop = np.zeros(len(cells), dtype=np.int64)
        frozen = (late > 0) | (stop > 0)
        turn = self.motion == "turn"
        if frozen.any() and self.response == "wait":  # lockstep: nobody moves, the plans wait too
            return np.full(len(cells), TURN_WAIT if turn else 4, dtype=np.int64)
        heading = world.headings[idx].astype(np.int64) if turn else None
        ticks = self.ticks
        if ticks > 1:  # the env counts delays in ticks; a robot part way through an action goes on with it
            late = -(-late // ticks)
            stop = np.where(stop >= FOREVER, FOREVER, -(-stop // ticks))
            env_cells, env_heading = cells.copy(), heading.copy()
            doing = np.where(world.counter[idx] > 0, world.doing[idx], -1).astype(np.int64)
            driving = doing == FORWARD
            cells[driving] = self._nbrs[cells[driving], heading[driving]]  # planned from where it will be
            turning = (doing == CLOCKWISE) | (doing == COUNTER)
            heading[turning] = (heading[turning] + np.where(doing[turning] == CLOCKWISE, 1, 3)) % 4
            busy = np.where(doing >= 0, np.maximum(busy, 1), busy)
            if len(np.unique(cells)) < len(cells):  # (never expected) two robots on one cell: as they stand
                cells[:] = env_cells
        busy = np.maximum(busy, np.maximum(late, stop))
        if self.learn_states is not None:
            goals = self._within_learning(goals)
        if self.scheduler.plans_actions:  # the world's actions come from the planner
            nxt = np.asarray(self.scheduler.step(cells, goals, busy, heading, started=started), dtype=np.int64)
            if turn and self.scheduler.motion == "turn":
                act = self.scheduler.actions.copy()
                if ticks > 1:
                    act = self._tick_safe(env_cells, env_heading, driving, act)
                return act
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
        return act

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


class ExternalPolicy:
    """A ``Policy`` in the loop: the world's arrays turned into its
    ``State``, its actions checked (one code per robot, each one the motion
    model has) and handed to the world."""

    scheduler = None  # no reservation scheduler: no planned routes to record

    def __init__(self, policy: Policy, world: WorldView, names: list[str], step_budget: float | None = None) -> None:
        if not isinstance(policy, Policy):
            raise FleetError(f"the policy {type(policy).__name__} has no reset(world) and act(state, deadline): "
                             "see fleet.policy.Policy")
        self.policy, self.names, self.budget = policy, names, step_budget
        self.index, self.cell_rc = world.warehouse.index, world.warehouse.cells
        self.motion = world.motion
        self.codes = 4 if world.motion == "turn" else 5
        self.closed: frozenset = frozenset()  # cell ids closed now
        self.step = 0
        policy.reset(world)

    def faults(self, events: list, state: Callable[[], np.ndarray]) -> None:
        if any(kind in ("closed", "reopened") for kind, _, _ in events):
            rows, cols = np.nonzero(state()[4])
            self.closed = frozenset(self.index[rows, cols].tolist())

    def state(self, world) -> State:
        """The ``State`` the policy sees, from the world's arrays."""
        cells = world.rc.astype(np.int64)
        goals = np.where((world.goals >= 0)[:, None], self.cell_rc[np.maximum(world.goals, 0)], -1).astype(np.int64)
        headings = world.headings.astype(np.int64) if self.motion == "turn" else None
        busy = world.busy.astype(np.int64)
        f = world.faults
        if f is not None:
            busy = np.maximum.reduce([busy, f.delay_left.astype(np.int64), np.minimum(f.stop_left, FOREVER)])
        closed = frozenset(tuple(rc) for rc in self.cell_rc[sorted(self.closed)].tolist())
        return State(self.step, cells, goals, headings, busy, closed)

    def __call__(self, world, infos: dict | None = None) -> np.ndarray:
        started = time.perf_counter()
        deadline = started + self.budget if self.budget is not None else math.inf
        state = self.state(world)
        act = np.asarray(self.policy.act(state, deadline))
        names = self.names
        if act.shape != (len(names),) or not np.issubdtype(act.dtype, np.integer):
            raise FleetError(f"step {self.step}: the policy's act() returned {act.dtype} of shape {act.shape}; "
                             f"expected {len(names)} whole action codes, one per robot")
        bad = np.flatnonzero((act < 0) | (act >= self.codes))
        if bad.size:
            k = int(bad[0])
            raise FleetError(f"step {self.step}: the policy gave robot {k} ({names[k]}) the action {int(act[k])}; "
                             f"{self.motion} moves take 0..{self.codes - 1}")
        self.step += 1
        return act
