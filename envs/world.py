"""The world: robots, their tasks and faults, and the rules that step them.

``World`` is the state of one warehouse run as numpy arrays, one entry per
robot (cell ids, headings, goals, phases, work left, tasks finished), and the
rules that step it: moves resolved all at once (``fleet.envs.dynamics``), tasks
handed out by a task source (``fleet.envs.tasks``), faults drawn by a fault
model (``fleet.envs.faults``). It knows nothing of PettingZoo, spaces or
observations: the PettingZoo env (``fleet.envs.warehouse_v0``) is a thin
adapter that builds those from the world's arrays, and a simulation loop can
run on the world directly.

The motion model is fixed when the world is built (``Rules.motion``): ``grid``
moves (0 up, 1 right, 2 down, 3 left, 4 wait), or the League of Robot
Runners' ``turn`` model (0 forward, 1 clockwise, 2 counter-clockwise, 3 wait,
every robot starting east), and with ``agent_counter`` k > 1 the 2026 model of
k execution ticks a step. The step engines are ``fleet.envs.engines``'s. ``WarehouseEnv``'s docstring
states every rule.

>>> w = World("seed", 2, tasks="single", motion="turn")
>>> w.reset(seed=0)
>>> r = w.step(np.array([0, 1]))  # robot 0 drives forward, robot 1 turns clockwise
>>> r.robots.tolist(), r.rewards.tolist(), w.headings.tolist()
([0, 1], [-1.0, -1.0], [1, 2])
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fleet.envs.dynamics import GOAL_REWARD, HEADINGS, TURN_WAIT, WAIT
from fleet.envs.engines import step_moves, step_ticks
from fleet.envs.errors import EnvError
from fleet.envs.faults import FOREVER, FaultModel, Faults
from fleet.envs.maps import Cell, Kind, Warehouse, load_map
from fleet.envs.starts import check_starts, draw_starts
from fleet.envs.tasks import DROPPING, IDLE, PHASES, PICKING, TO_PICK, TaskSource, make_tasks

__all__ = [
    "ACTION_SPACES", "MOTIONS", "RobotState", "Rules", "StepResult", "World", "infos_from_arrays", "positive_int",
]

DONE = PHASES.index("done")
MOTIONS = ("grid", "turn")
_HELD = np.array([0, 0, 0, 0, 1], dtype=np.int8)  # the action mask of a robot at work: wait only
_HELD_TURN = np.array([0, 0, 0, 1], dtype=np.int8)  # the same in the turn model
#: each motion model's action space, for error messages
ACTION_SPACES = {"grid": "Discrete(5) (0 up, 1 right, 2 down, 3 left, 4 wait)",
                 "turn": "Discrete(4) (0 forward, 1 turn clockwise, 2 turn counter-clockwise, 3 wait)"}


def positive_int(value: Any, name: str, minimum: int = 1) -> int:
    """``value`` as an int, or an ``EnvError`` naming ``name`` unless it is a whole number ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise EnvError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class Rules:
    """The rules of a world, fixed when it is built (each checked, an ``EnvError`` otherwise).

    Args:
        motion: ``grid`` (four moves and wait) or ``turn`` (headings: forward, turn, wait).
        agent_counter: execution ticks a forward drive or a turn takes (turn model only; LoRR 2026).
        collisions: ``block`` (colliding robots stay) or ``terminate`` (they leave the run).
        shelves: ``crash`` (a drive into a shelf terminates the robot) or ``block`` (it stays put).
        collision_reward: added to the reward of a move that failed on a collision.
        max_cycles: every live robot is truncated after this many steps.
        max_ticks: truncate after this many ticks (None: no tick limit).
    """

    motion: str = "grid"
    agent_counter: int = 1
    collisions: str = "block"
    shelves: str = "crash"
    collision_reward: float = -10.0
    max_cycles: int = 500
    max_ticks: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "max_cycles", positive_int(self.max_cycles, "max_cycles"))
        if self.collisions not in ("block", "terminate"):
            raise EnvError(f"collisions must be 'block' or 'terminate', got {self.collisions!r}")
        if self.shelves not in ("crash", "block"):
            raise EnvError(f"shelves must be 'crash' or 'block', got {self.shelves!r}")
        if self.motion not in MOTIONS:
            raise EnvError(f"motion must be 'grid' or 'turn', got {self.motion!r}")
        object.__setattr__(self, "agent_counter", positive_int(self.agent_counter, "agent_counter"))
        if self.agent_counter > 1 and self.motion != "turn":
            raise EnvError(f"agent_counter={self.agent_counter} (ticks per action) needs motion='turn', "
                           f"got {self.motion!r}")
        if self.max_ticks is not None:
            object.__setattr__(self, "max_ticks", positive_int(self.max_ticks, "max_ticks"))
        object.__setattr__(self, "collision_reward", float(self.collision_reward))

    @property
    def n_actions(self) -> int:
        """Actions per robot: 5 grid moves (wait last) or 4 turn-model actions."""
        return 4 if self.motion == "turn" else 5

    @property
    def wait(self) -> int:
        """The code of the wait action: ``WAIT`` (4) or ``TURN_WAIT`` (3)."""
        return TURN_WAIT if self.motion == "turn" else WAIT


@dataclass(frozen=True, eq=False, slots=True)
class StepResult:
    """What one ``World.step`` did, one entry per robot that was live when it began.

    Attributes:
        robots: ``(k,)`` the ids of those robots, ascending.
        rewards: ``(k,)`` float, the step's reward of each (see ``WarehouseEnv``).
        terminated: ``(k,)`` bool, left the run for good (crash, done, collision under ``terminate``).
        truncated: ``(k,)`` bool, left the run at ``max_cycles`` or ``max_ticks``.
        collided: ``(k,)`` bool, a move failed on a collision.
        finished: ``(k,)`` int, tasks finished this step (goals reached).
    """

    robots: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    collided: np.ndarray
    finished: np.ndarray


_NO_ROBOTS = StepResult(*(np.zeros(0, dtype=d) for d in (np.intp, float, bool, bool, bool, np.int64)))


@dataclass(eq=False)
class RobotState:
    """Everything about the robots that a step changes, one entry per robot: what
    the step engines (``fleet.envs.engines``) work on; ``World`` shows it read-only."""

    pos: np.ndarray  #: cell ids (a crashed robot keeps the cell it left)
    rc: np.ndarray  #: ``(n, 2)`` int32 ``(row, col)`` (a crashed robot's: the shelf it drove into)
    heading: np.ndarray  #: 0 N, 1 E, 2 S, 3 W
    alive: np.ndarray  #: bool, still in the run
    goal: np.ndarray  #: goal cell id, -1 for none
    phase: np.ndarray  #: index into ``PHASES``
    done_tasks: np.ndarray  #: goals reached
    collided: np.ndarray  #: bool, the last step's move failed on a collision
    busy: np.ndarray  #: steps of work left where it stands
    count: np.ndarray  #: ticks done of the action under way (``agent_counter`` > 1)
    doing: np.ndarray  #: that action, -1 for none
    started: np.ndarray  #: bool, this step's command has begun (``agent_counter`` > 1)
    #: ``(ticks, n)`` int8: what each robot did in each tick of the last step (the turn
    #: model's action codes; a paused, refused or idle tick is a wait), and what it tried to do
    #: (the same but for a refused drive that no delayed or stopped robot explains: a collision)
    tick_actions: np.ndarray
    tick_commands: np.ndarray
    t: int = 0  #: steps so far
    ticks: int = 0  #: execution ticks so far (``agent_counter`` a step)

    @classmethod
    def at(cls, warehouse: Warehouse, pos: np.ndarray) -> RobotState:
        """Robots on cells ``pos``, facing east, with no goal (``done``), no work and nothing under way."""
        n = len(pos)
        no_ticks = np.zeros((0, n), dtype=np.int8)
        return cls(pos=pos, rc=warehouse.cells[pos].astype(np.int32), heading=np.ones(n, dtype=np.intp),
                   alive=np.ones(n, dtype=bool), goal=np.full(n, -1, dtype=np.intp),
                   phase=np.full(n, DONE, dtype=np.int64), done_tasks=np.zeros(n, dtype=np.int64),
                   collided=np.zeros(n, dtype=bool), busy=np.zeros(n, dtype=np.int64),
                   count=np.zeros(n, dtype=np.int64), doing=np.full(n, -1, dtype=np.intp),
                   started=np.zeros(n, dtype=bool), tick_actions=no_ticks, tick_commands=no_ticks)


_ARRAYS = ("pos", "rc", "heading", "alive", "goal", "phase", "done_tasks", "collided", "busy", "count", "doing")


def _view(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a``."""
    v = a.view()
    v.flags.writeable = False
    return v


class World:
    """Robots on one warehouse map, their tasks and faults, stepped by the rules.

    Args:
        warehouse: a ``Warehouse`` (or anything ``load_map`` takes: a built-in name, a ``.map`` path).
        n_robots: how many robots.
        tasks: ``single``, ``pickpack`` (default), ``endpoints`` or a ``TaskSource``.
        starts: ``random``, ``homes`` or a list of ``(row, col)`` (see ``WarehouseEnv``).
        faults: a ``FaultModel`` (None, or one that can do nothing: no faults).
        rules: the ``Rules``; keyword ``settings`` (``motion="turn"``, ...) build them, or replace
            fields of ``rules``.

    Raises:
        EnvError: a bad setting, naming it.
    """

    def __init__(self, warehouse: str | Warehouse, n_robots: int, *, tasks: str | TaskSource = "pickpack",
                 starts: str | Sequence[Cell] = "random", faults: FaultModel | None = None,
                 rules: Rules | None = None, **settings: Any) -> None:
        self.warehouse = w = load_map(warehouse)
        self.n_robots = positive_int(n_robots, "n_robots")
        self.rules = dataclasses.replace(rules, **settings) if rules is not None else Rules(**settings)
        self.motion, self.agent_counter = self.rules.motion, self.rules.agent_counter
        self.n_actions, self.wait = self.rules.n_actions, self.rules.wait
        self.tasks = make_tasks(tasks)
        if faults is not None and not isinstance(faults, FaultModel):
            raise EnvError(f"faults must be an fleet.envs.faults.FaultModel, got {faults!r}")
        self.fault_model = faults if faults is not None and faults.active else None
        self._faults: Faults | None = None
        #: the ``(kind, robot or cell id, steps)`` fault events of the coming step (``Faults.advance``)
        self.fault_events: list[tuple[str, int, int]] = []
        #: wall seconds the task source's ``dispatch`` took at the end of the last step (or at reset): the
        #: assignment the next step's planning starts from (part of that step's time in the LoRR rules)
        self.dispatch_seconds = 0.0
        self._starts = check_starts(w, self.n_robots, starts)
        mask = np.ones((w.n_cells, 5), dtype=np.int8)
        mask[:, :4] = (w.neighbors != w.shelf) & (w.neighbors != np.arange(w.n_cells)[:, None])
        self._mask = mask  # the grid moves each cell allows (wait always)
        self._rng: np.random.Generator | None = None
        self._s: RobotState | None = None
        self._ro: dict[str, np.ndarray] = {}  # read-only views of the state's arrays, made at reset
        self._engine = step_ticks if self.agent_counter > 1 else step_moves

    # ------------------------------------------------------------ reading
    @property
    def faults(self) -> Faults | None:
        """This run's fault state (delays, breakdowns, robot-steps lost, the
        delay log), or None without a fault model or before ``reset``."""
        return self._faults

    @property
    def np_random(self) -> np.random.Generator | None:
        """The generator tasks and starts are drawn from (None before the first ``reset``)."""
        return self._rng

    @property
    def ready(self) -> bool:
        """True once ``reset`` has run (before it the arrays below do not exist)."""
        return self._s is not None

    @property
    def cells(self) -> np.ndarray:
        """``(n,)`` each robot's cell id (a crashed robot keeps the cell it left)."""
        return self._ro["pos"]

    @property
    def rc(self) -> np.ndarray:
        """``(n, 2)`` int32 each robot's ``(row, col)`` (a crashed robot's: the shelf it drove into)."""
        return self._ro["rc"]

    @property
    def headings(self) -> np.ndarray:
        """``(n,)`` each robot's heading, 0 N, 1 E, 2 S, 3 W (all 1 in the grid model)."""
        return self._ro["heading"]

    @property
    def alive(self) -> np.ndarray:
        """``(n,)`` bool, the robots still in the run."""
        return self._ro["alive"]

    @property
    def live(self) -> np.ndarray:
        """The ids of the robots still in the run, ascending."""
        return np.flatnonzero(self._s.alive)

    @property
    def goals(self) -> np.ndarray:
        """``(n,)`` each robot's goal cell id, -1 for none."""
        return self._ro["goal"]

    @property
    def phases(self) -> np.ndarray:
        """``(n,)`` each robot's phase, an index into ``fleet.envs.tasks.PHASES``."""
        return self._ro["phase"]

    @property
    def tasks_completed(self) -> np.ndarray:
        """``(n,)`` goals each robot reached so far."""
        return self._ro["done_tasks"]

    @property
    def collided(self) -> np.ndarray:
        """``(n,)`` bool, the robots whose move failed on a collision in the last step."""
        return self._ro["collided"]

    @property
    def busy(self) -> np.ndarray:
        """``(n,)`` steps of work (picking, dropping) each robot has left where it stands."""
        return self._ro["busy"]

    @property
    def counter(self) -> np.ndarray:
        """``(n,)`` ticks done of each robot's action under way (``agent_counter`` > 1; else 0)."""
        return self._ro["count"]

    @property
    def doing(self) -> np.ndarray:
        """``(n,)`` each robot's action under way (``FORWARD``, ``CLOCKWISE``, ``COUNTER``), -1 for none."""
        return self._ro["doing"]

    @property
    def frozen(self) -> np.ndarray:
        """``(n,)`` bool, the robots a delay or a breakdown keeps from moving this step."""
        return self._faults.frozen if self._faults is not None else np.zeros(self.n_robots, dtype=bool)

    @property
    def closed(self) -> np.ndarray | None:
        """``(n_cells,)`` bool, the cells closed now; None without a fault model."""
        return self._ro.get("closed")

    @property
    def t(self) -> int:
        """Steps so far."""
        return self._s.t

    @property
    def ticks(self) -> int:
        """Execution ticks so far (``agent_counter`` a step)."""
        return self._s.ticks

    @property
    def tick_actions(self) -> np.ndarray:
        """``(ticks, n)`` int8: what each robot did in each tick of the last step
        (the turn model's action codes; a paused, refused or idle tick is a wait)."""
        return self._s.tick_actions

    @property
    def tick_commands(self) -> np.ndarray:
        """``(ticks, n)`` int8: what each robot tried in each tick of the last step
        (``tick_actions`` but for a refused drive no fault explains: a collision)."""
        return self._s.tick_commands

    # -------------------------------------------------------------- reset
    def reset(self, seed: int | None = None) -> None:
        """Start a run: starts, first tasks and the first step's faults, from ``seed``
        (None: go on with the generator of the last run, or fresh entropy)."""
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        w, n = self.warehouse, self.n_robots
        self._s = RobotState.at(w, draw_starts(w, n, self._starts, self._rng))
        self._dwell = getattr(self.tasks, "dwell", None)
        self._tick = getattr(self.tasks, "tick", None)
        self._dispatch = getattr(self.tasks, "dispatch", None)
        self.tasks.reset(w, n, self._rng)
        for i in range(n):
            self._assign(i)
        self._give_orders(np.arange(n))
        if self.fault_model is not None:
            # the faults' own stream, from the seed: the tasks are those of the same run without faults
            rng = None if seed is not None or self._faults is None else self._faults.rng
            self._faults = Faults(self.fault_model, n, w.n_cells, seed=seed, rng=rng)
            self.fault_events = self._faults.advance(1, np.arange(n))
        self._ro = {name: _view(getattr(self._s, name)) for name in _ARRAYS}
        if self._faults is not None:
            self._ro["closed"] = _view(self._faults.closed)

    def _assign(self, i: int) -> bool:
        """Give robot i its next task; False when the source says it is done."""
        task = self.tasks.assign(i, int(self._s.pos[i]), self._rng)
        if task is None:
            self._s.goal[i], self._s.phase[i] = -1, DONE
            return False
        goal, phase = task
        self._s.goal[i], self._s.phase[i] = int(goal), int(phase)
        return True

    def _give_orders(self, idx: np.ndarray) -> None:
        """Let a dispatching source hand work to the idle robots among ``idx``
        (every robot among them, for a source that may reassign tasks)."""
        self.dispatch_seconds = 0.0
        if self._dispatch is None:
            return
        t0 = time.perf_counter()
        idle = idx if getattr(self.tasks, "reassigns", False) else idx[self._s.phase[idx] == IDLE]
        if idle.size:
            for i, (goal, phase) in self._dispatch(idle.tolist(), self._s.pos[idle].tolist(), self._rng).items():
                self._s.goal[i], self._s.phase[i] = int(goal), int(phase)
        self.dispatch_seconds = time.perf_counter() - t0

    # --------------------------------------------------------------- step
    def step(self, actions: np.ndarray) -> StepResult:
        """One step of every live robot.

        Args:
            actions: ``(n_robots,)`` integer actions (``n_actions`` of them, see the
                module docstring), one per robot; the entries of robots no longer
                in the run are ignored.

        Returns:
            A ``StepResult`` of the robots that were live (empty when none is).

        Raises:
            EnvError: before ``reset``, or an action of the wrong shape or outside the action space.
        """
        if self._s is None:
            raise EnvError("step() before reset(): reset the world first")
        live = np.flatnonzero(self._s.alive)
        if live.size == 0:
            return _NO_ROBOTS
        act = self._check_actions(actions, live)
        held = self._s.busy[live] > 0  # at work: stays put whatever it was told
        act[live[held]] = self.wait
        before = self._s.done_tasks[live]
        reward, terminated, collided = self._engine(self, self._s, live, act, held)
        truncated = self._finish(live, terminated)
        return StepResult(live, reward, terminated, truncated, collided, self._s.done_tasks[live] - before)

    def _check_actions(self, actions: np.ndarray, live: np.ndarray) -> np.ndarray:
        a = np.asarray(actions)
        if a.shape != (self.n_robots,) or a.dtype.kind not in "iub":
            raise EnvError(f"actions must be {self.n_robots} integers, one per robot, got shape {a.shape} {a.dtype}")
        if a.min() < 0 or a.max() >= self.n_actions:  # somebody's is out: a live robot's?
            bad = (a[live] < 0) | (a[live] >= self.n_actions)
            if bad.any():
                i = int(live[bad.argmax()])
                raise EnvError(f"robot {i}: action {int(a[i])} is outside {ACTION_SPACES[self.motion]}")
        return a.astype(np.intp)

    # The three below are the task bookkeeping the step engines (``fleet.envs.engines``) call.
    def tick_tasks(self, t: int) -> None:
        """Tell the task source that step (or, with ticks, tick) ``t`` has begun: orders arrive."""
        if self._tick is not None:
            self._tick(t, self._rng)

    def work(self, live: np.ndarray, held: np.ndarray, terminated: np.ndarray) -> None:
        """Work goes on (not on a broken robot); when it is done, the next task."""
        f = self._faults
        for j in np.flatnonzero(held):
            i = int(live[j])
            if f is not None and f.stop_left[i] > 0:
                continue
            self._s.busy[i] -= 1
            if self._s.busy[i] == 0 and not self._assign(i):
                terminated[j] = True

    def arrive(self, live: np.ndarray, arrived: np.ndarray, collided: np.ndarray, reward: np.ndarray,
               terminated: np.ndarray) -> None:
        """The robots ``live[arrived]`` reached their goals: reward, work or the next task."""
        for j in np.flatnonzero(arrived):
            i = int(live[j])
            reward[j] = GOAL_REWARD + (self.rules.collision_reward if collided[j] else 0.0)
            self._s.done_tasks[i] += 1
            stay = self._dwell(i, int(self._s.phase[i])) if self._dwell is not None else 0
            if stay > 0:
                self._s.busy[i] = stay
                self._s.phase[i] = PICKING if self._s.phase[i] == TO_PICK else DROPPING
            elif not self._assign(i):
                terminated[j] = True

    def _finish(self, live: np.ndarray, terminated: np.ndarray) -> np.ndarray:
        """The end of a step: new work for idle robots, truncation and the
        faults of the next step; returns who was truncated."""
        f = self._faults
        if self._dispatch is not None:
            self._give_orders(live[~terminated])
        else:
            for j in np.flatnonzero(self._s.phase[live] == IDLE):  # nothing to do: is there now?
                if not terminated[j] and not self._assign(int(live[j])):
                    terminated[j] = True
        r = self.rules
        last = self._s.t >= r.max_cycles or (r.max_ticks is not None and self._s.ticks >= r.max_ticks)
        truncated = last & ~terminated  # (k,): a bool and an array
        self._s.alive[live[terminated | truncated]] = False
        if f is not None and self.agent_counter == 1:  # the faults of the next step, reported now
            self.fault_events = f.advance(self._s.t + 1, np.flatnonzero(self._s.alive))
        return truncated

    # ----------------------------------------------------------- arrays out
    def info_arrays(self, idx: np.ndarray | slice | None = None) -> dict[str, np.ndarray]:
        """The cells and infos of robots ``idx`` (default: all, as views of the
        world's own arrays, valid until the next ``step``): ``rc`` ``(n, 2)``,
        ``goal`` (cell id, -1 for none), ``phase`` (index into
        ``fleet.envs.tasks.PHASES``), ``tasks_completed``, ``collided``,
        ``busy``; with a fault model ``delayed`` and ``stopped`` (-1: for
        good); in the turn model ``heading`` (index into ``HEADINGS``)."""
        idx = slice(None) if idx is None else idx
        f = self._faults
        out = {"rc": self._s.rc[idx], "goal": self._s.goal[idx], "phase": self._s.phase[idx],
               "tasks_completed": self._s.done_tasks[idx], "collided": self._s.collided[idx], "busy": self._s.busy[idx]}
        if f is not None:
            out["delayed"] = f.delay_left[idx]
            out["stopped"] = np.where(f.stop_left[idx] >= FOREVER, -1, f.stop_left[idx])
        if self.motion == "turn":
            out["heading"] = self._s.heading[idx]
        return out

    def action_masks(self, idx: np.ndarray) -> np.ndarray:
        """``(len(idx), n_actions)`` int8: 1 for each action robots ``idx`` may take
        now (no drive into a shelf, off the map or into a closed cell; a busy,
        delayed or stopped robot may only wait). May be a view of a shared table."""
        w, f = self.warehouse, self._faults
        pos = np.minimum(self._s.pos[idx], w.n_cells - 1)
        busy = self._s.busy[idx]
        frozen = f.frozen[idx] if f is not None else np.zeros(len(idx), dtype=bool)
        turn = self.motion == "turn"
        if turn:  # forward where the grid move of the heading is allowed; turns and waiting always
            masks = np.ones((len(idx), 4), dtype=np.int8)
            masks[:, 0] = self._mask[pos, self._s.heading[idx]]
        else:
            masks = self._mask[pos]
        if busy.any() or frozen.any() or (f is not None and f.closed.any()):
            masks = masks.copy()
            if f is not None and f.closed.any():
                if turn:
                    into = w.neighbors[pos, self._s.heading[idx]]
                    masks[:, 0] &= ~f.closed[np.minimum(into, w.n_cells - 1)] | (into == w.shelf)
                else:
                    into = w.neighbors[pos, :4]
                    masks[:, :4] &= ~f.closed[np.minimum(into, w.n_cells - 1)] | (into == w.shelf)
            masks[(busy > 0) | frozen] = _HELD_TURN if turn else _HELD
        return masks

    @property
    def state_layers(self) -> int:
        """Layers of ``state()``: 3, 5 with a fault model, one more in the turn model."""
        return (3 if self.fault_model is None else 5) + (self.motion == "turn")

    def state(self) -> np.ndarray:
        """``(state_layers, H, W)`` uint8, the global picture: shelves, live robots,
        their goals; with a fault model robots that cannot move this step and
        closed cells; in the turn model each live robot's heading plus one."""
        w = self.warehouse
        out = np.zeros((self.state_layers, w.height, w.width), dtype=np.uint8)
        out[0] = w.kinds == Kind.SHELF
        if self._s is not None:
            rc = self._s.rc[self._s.alive]
            out[1, rc[:, 0], rc[:, 1]] = 1
            goals = self._s.goal[self._s.alive]
            g = w.cells[goals[goals >= 0]]
            out[2, g[:, 0], g[:, 1]] = 1
            f = self._faults
            if f is not None:
                rc = self._s.rc[self._s.alive & f.frozen]
                out[3, rc[:, 0], rc[:, 1]] = 1
                c = w.cells[np.flatnonzero(f.closed)]
                out[4, c[:, 0], c[:, 1]] = 1
            if self.motion == "turn":
                rc = self._s.rc[self._s.alive]
                out[-1, rc[:, 0], rc[:, 1]] = self._s.heading[self._s.alive] + 1
        return out


def infos_from_arrays(warehouse: Warehouse, names: Sequence[str], arrays: dict[str, np.ndarray],
                      masks: np.ndarray | None = None) -> dict[str, dict]:
    """The infos ``info_arrays`` came from: ``goal``, ``phase``,
    ``tasks_completed``, ``collided``, ``busy``, ``delayed``, ``stopped``,
    ``heading`` in the turn model and, given ``masks``, ``action_mask``: the
    infos of ``fleet.envs.warehouse_v0``'s env, which builds its own here, from
    ``World.info_arrays`` and ``World.action_masks``."""
    n = len(names)
    goals = arrays["goal"]
    goal_rc = warehouse.cells[np.maximum(goals, 0)].tolist()
    has = (goals >= 0).tolist()
    phases = arrays["phase"].tolist()
    done, hit, busy = arrays["tasks_completed"].tolist(), arrays["collided"].tolist(), arrays["busy"].tolist()
    zeros = [0] * n
    delayed = arrays["delayed"].tolist() if "delayed" in arrays else zeros
    stopped = arrays["stopped"].tolist() if "stopped" in arrays else zeros
    out = {}
    for j, name in enumerate(names):
        out[name] = {"goal": tuple(goal_rc[j]) if has[j] else None, "phase": PHASES[phases[j]],
                     "tasks_completed": done[j], "collided": hit[j], "busy": busy[j], "delayed": delayed[j],
                     "stopped": stopped[j]}
        if masks is not None:
            out[name]["action_mask"] = masks[j]
    if "heading" in arrays:
        for name, h in zip(names, arrays["heading"].tolist(), strict=True):
            out[name]["heading"] = HEADINGS[h]
    return out
