"""PettingZoo parallel environment: many robots in one warehouse.

``parallel_env(**kwargs)`` is the native ``ParallelEnv``; ``raw_env(**kwargs)``
its AEC conversion (``parallel_to_aec``) and ``env(**kwargs)`` that conversion
with PettingZoo's usual wrappers. The rules live in ``fleet.envs.dynamics`` (the
same ``move`` that Q-learning trains on, and ``resolve`` for conflicts between
robots) and ``fleet.envs.tasks``; this module adapts them to PettingZoo.

>>> e = parallel_env(map="seed", n_robots=2, tasks="single")
>>> obs, infos = e.reset(seed=0)
>>> sorted(obs["robot_0"]), infos["robot_0"]["phase"]
(['cell', 'goal', 'window'], 'to_station')
"""

from __future__ import annotations

import colorsys
import functools
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from pettingzoo import ParallelEnv
from pettingzoo.utils import conversions, wrappers

from fleet.envs.dynamics import (
    CLOCKWISE,
    COUNTER,
    CRASH_REWARD,
    FORWARD,
    GOAL_REWARD,
    HEADINGS,
    STEP_REWARD,
    TURN_WAIT,
    WAIT,
    resolve,
    resolve_targets,
    resolve_ticks,
    turn_move,
)
from fleet.envs.errors import EnvError, FleetError
from fleet.envs.faults import FOREVER, FaultModel, Faults
from fleet.envs.maps import OFFSETS, Cell, Kind, Warehouse, load_map
from fleet.envs.tasks import DROPPING, IDLE, PHASES, PICKING, TO_PICK, TaskSource, make_tasks

__all__ = ["WarehouseEnv", "env", "infos_from_arrays", "parallel_env", "raw_env"]

DONE, CRASHED, COLLIDED = PHASES.index("done"), PHASES.index("crashed"), PHASES.index("collided")
_HELD = np.array([0, 0, 0, 0, 1], dtype=np.int8)  # the action mask of a robot at work: wait only
_HELD_TURN = np.array([0, 0, 0, 1], dtype=np.int8)  # the same in the turn model
MOTIONS = ("grid", "turn")
OBSERVATIONS = ("dict", "flat")
_DOING = {FORWARD: "forward", CLOCKWISE: "clockwise", COUNTER: "counter"}  # an action under way, in infos
_ARROWS = "^>v<"  # a robot's heading in ansi renders of the turn model
_CELL_COLOURS = {  # RGB of each cell kind in rgb_array renders
    Kind.AISLE: (245, 245, 245),
    Kind.SHELF: (60, 60, 70),
    Kind.ENDPOINT: (250, 236, 180),
    Kind.HOME: (205, 225, 250),
    Kind.STATION: (90, 190, 110),
}


class WarehouseEnv(ParallelEnv):
    """Robots moving on a warehouse grid, all at once.

    ## Action Space
    ``Discrete(5)`` per robot: 0 up, 1 right, 2 down, 3 left (the tutorial's
    codes), 4 wait. An action outside the space is an ``EnvError``; a live
    robot missing from the actions dict waits.

    With ``motion="turn"`` (the League of Robot Runners' model) every robot
    has a heading, ``N``, ``E``, ``S`` or ``W`` (0..3, the directions of the
    grid moves 0..3), and ``Discrete(4)`` actions: 0 forward (one cell the
    way it faces), 1 turn clockwise, 2 turn counter-clockwise, 3 wait. Every
    robot starts facing east, as LoRR's robots do. A turn keeps the robot in
    its cell, so for the conflict rules below it stays; a forward drive is a
    move.

    ## Observation Space
    A ``Dict`` per robot:

    ========== ============================== ==================================
    key        space                          content
    ========== ============================== ==================================
    ``cell``   ``Box(int32, (2,))``           the robot's ``(row, col)``
    ``goal``   ``Box(int32, (2,))``           its goal's ``(row, col)`` (its own
                                              cell when it has none)
    ``heading`` ``Discrete(4)``                   turn model only: the robot's heading
    ``window`` ``Box(uint8, (4, 2k+1, 2k+1))`` the ``view_radius`` k window
                                              around it, channels: 0 shelves
                                              (and outside the map), 1 other
                                              robots, 2 packaging stations, 3
                                              the goal, or where the line to it
                                              leaves the window (its clamped
                                              offset)
    ========== ============================== ==================================

    ``observation="flat"`` (for RL libraries and SuperSuit's wrappers, which
    want one array per agent): a ``Box(float32, (D,))`` per robot holding the
    parts above end to end, each flattened, and then the action mask of the
    infos (its last ``n_actions`` entries). ``flat_slices`` names each part's
    slice. For SuperSuit's vector environments every robot must stay in the
    run: use ``shelves="block"``, or wrap the env in ``black_death_v3``.

    ``state()`` is the global picture for centralised planners,
    ``Box(uint8, (3, H, W))``: shelves, robots, goals; with a fault model,
    ``(5, H, W)``: also robots that cannot move this step (delayed or
    stopped) and closed cells; in the turn model one more, last, layer: each
    robot's heading plus one (0 where there is no robot).

    ``infos[agent]`` holds ``goal`` (``(row, col)`` or ``None``), ``phase``
    (``to_pick``, ``to_station``, ``picking``, ``dropping``, ``idle``,
    ``done``, ``crashed``, ``collided``), ``tasks_completed`` (goals
    reached), ``collided`` (this step), ``busy`` (steps of work left where it
    stands: picking or dropping), ``delayed`` and ``stopped`` (steps it still
    cannot move for a delay or a breakdown, this one included; -1: broken
    for good), ``heading`` in the turn model, and ``action_mask`` (``int8``, 5 entries: 0
    for a move into a shelf or off the map; wait is always allowed, and is
    the only action of a busy robot).

    ## Faults
    ``faults``: an ``fleet.envs.faults.FaultModel`` (delays, breakdowns, closed
    cells). The faults of a step are drawn when the step before it ends (at
    reset for the first) and reported in the infos and the state before the
    policy acts; a delayed or stopped robot waits whatever it is told (its
    mask allows only waiting), and a move into a closed cell is a wait (not
    a collision), so a robot in a cell when it closes may still leave it.
    ``fault_events`` lists the step's ``(kind, robot or cell id, steps)``
    events. A stopped robot's work (picking, dropping) waits too.

    ## Work and orders
    A task source may keep a robot at the goal it reached (``dwell``): it is
    ``picking`` or ``dropping`` and ``busy`` for that many steps, and any
    move it is given is a wait. A source may also answer "nothing to do" (the
    robot is ``idle``, with no goal, and is asked again every step, or handed
    with the other idle robots to the source's ``dispatch`` once per step) and
    be told each step has begun (``tick``: orders arrive). See ``fleet.envs.tasks``.

    ## Rewards
    The tutorial's: -1 for each step, +100 for reaching the current goal (a
    delivery), -100 for driving into a shelf under ``shelves="crash"`` (the
    robot is terminated, as the tutorial's black squares are terminal), and
    ``collision_reward`` added for a move that failed on a collision.

    ## Episode End
    ``single``: a robot is terminated when it reaches its station. Lifelong
    tasks (``pickpack``, ``endpoints``) never terminate a robot on their own.
    A crash terminates the robot, and so does a collision under
    ``collisions="terminate"``. Every robot still live is truncated after
    ``max_cycles`` steps. Terminated and truncated robots leave ``agents``
    after the step that reports them.

    ## Arguments
    ``map``: a built-in name (``seed``), a ``.map`` path or a ``Warehouse``;
    ``n_robots``; ``max_cycles`` (default 500); ``tasks``: ``single``,
    ``pickpack`` (default), ``endpoints`` or a ``TaskSource``; ``starts``:
    ``random`` (distinct random passable cells of the largest connected part, not stations), ``homes``
    (random distinct ``r`` cells; robots beyond the number of homes start on
    random free cells) or a list of ``(row, col)``; ``collisions``:
    ``block`` (default) or ``terminate``; ``shelves``: ``crash`` (default, the
    tutorial's rule) or ``block`` (the robot stays put); ``collision_reward``
    (default -10); ``view_radius`` (default 5); ``stations``: cells to add as
    packaging stations; ``render_mode``: ``None``, ``ansi``, ``rgb_array``,
    ``human`` (needs matplotlib); ``faults``: an ``fleet.envs.faults.FaultModel``;
    ``motion``: ``grid`` (default) or ``turn`` (headings, see Action Space);
    ``agent_counter`` (turn model only, default 1): execution ticks a forward
    drive or a turn takes, the League of Robot Runners 2026 model (see
    Ticks); ``max_ticks``: truncate after that many ticks.

    ## Ticks
    With ``agent_counter`` k > 1 a step is k ticks. Each robot's action
    begins at the first tick it can and takes k ticks; a drive moves the
    robot's square a k-th of a cell a tick and changes its cell on the last,
    and advances only as ``fleet.envs.dynamics.resolve_ticks`` allows (into a free
    cell nobody else is driving into, or behind a robot driving out the same
    way, never closing the gap below a cell); a refused drive waits and
    tries again next tick, and one not begun when the step ends is dropped.
    Faults count ticks: a delayed robot pauses part way through its action
    and goes on when the delay ends, so a robot may be part way through an
    action when a step ends (``counter`` in its observation, ``doing`` and
    ``counter`` in its infos); it then goes on whatever it is told. A drive
    refused for any reason but a delayed or stopped robot in the way is a
    collision. ``tick_actions`` and ``tick_commands`` hold what each robot
    did and tried in each tick of the last step; goals are checked after
    every tick, and the task source's ``tick`` is called every tick.

    ## Collision rules
    Moves are resolved simultaneously (``fleet.envs.dynamics.resolve``):

    ======================================== ==================================
    case                                     outcome
    ======================================== ==================================
    two robots enter one cell                both collide and stay
    a robot enters the cell of one that      the mover collides and stays; the
    stays (waits, or is blocked)             other is not penalised
    two robots exchange cells (head-on swap) both collide and stay
    a robot follows one that leaves its cell allowed
    a chain follows a robot that is blocked  the whole chain collides and stays
    three or more robots rotate on a cycle   allowed
    a robot drives into a shelf, ``crash``   -100, terminated; its cell is free
    a robot drives into a shelf, ``block``   it stays put (not a collision)
    ======================================== ==================================

    Under ``collisions="block"`` colliding robots stay where they were and get
    ``collision_reward``; under ``terminate`` they get it and are terminated.
    """

    metadata = {
        "name": "warehouse_v0",
        "render_modes": ["ansi", "rgb_array", "human"],
        "render_fps": 4,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        map: str | Warehouse = "seed",
        n_robots: int = 4,
        max_cycles: int = 500,
        tasks: str | TaskSource = "pickpack",
        starts: str | Sequence[Cell] = "random",
        collisions: str = "block",
        shelves: str = "crash",
        collision_reward: float = -10.0,
        view_radius: int = 5,
        stations: Sequence[Cell] | None = None,
        render_mode: str | None = None,
        faults: FaultModel | None = None,
        motion: str = "grid",
        agent_counter: int = 1,
        max_ticks: int | None = None,
        observation: str = "dict",
    ) -> None:
        super().__init__()
        self.warehouse = w = load_map(map, stations=stations)
        self.n_robots = _positive_int(n_robots, "n_robots")
        self.max_cycles = _positive_int(max_cycles, "max_cycles")
        self.view_radius = _positive_int(view_radius, "view_radius", minimum=0)
        if collisions not in ("block", "terminate"):
            raise EnvError(f"collisions must be 'block' or 'terminate', got {collisions!r}")
        if shelves not in ("crash", "block"):
            raise EnvError(f"shelves must be 'crash' or 'block', got {shelves!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if motion not in MOTIONS:
            raise EnvError(f"motion must be 'grid' or 'turn', got {motion!r}")
        if observation not in OBSERVATIONS:
            raise EnvError(f"observation must be 'dict' or 'flat', got {observation!r}")
        self.observation = observation
        self.motion = motion
        self.agent_counter = _positive_int(agent_counter, "agent_counter")
        if self.agent_counter > 1 and motion != "turn":
            raise EnvError(f"agent_counter={agent_counter} (ticks per action) needs motion='turn', got {motion!r}")
        self.max_ticks = None if max_ticks is None else _positive_int(max_ticks, "max_ticks")
        self.collisions, self.shelves, self.render_mode = collisions, shelves, render_mode
        self.collision_reward = float(collision_reward)
        self.tasks = make_tasks(tasks)
        if faults is not None and not isinstance(faults, FaultModel):
            raise EnvError(f"faults must be an fleet.envs.faults.FaultModel, got {faults!r}")
        self.fault_model = faults if faults is not None and faults.active else None
        self._faults: Faults | None = None
        self.fault_events: list[tuple[str, int, int]] = []
        self._starts = self._check_starts(starts)
        self.possible_agents = [f"robot_{i}" for i in range(self.n_robots)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []

        h, wd, d = w.height, w.width, 2 * self.view_radius + 1
        high = np.array([h - 1, wd - 1], dtype=np.int32)
        turn = motion == "turn"
        self._observation_spaces = {
            a: gymnasium.spaces.Dict({
                "cell": gymnasium.spaces.Box(0, high, shape=(2,), dtype=np.int32),
                "goal": gymnasium.spaces.Box(0, high, shape=(2,), dtype=np.int32),
                **({"heading": gymnasium.spaces.Discrete(4)} if turn else {}),
                **({"counter": gymnasium.spaces.Discrete(self.agent_counter)} if self.agent_counter > 1 else {}),
                "window": gymnasium.spaces.Box(0, 1, shape=(4, d, d), dtype=np.uint8),
            })
            for a in self.possible_agents
        }
        self.n_actions = 4 if turn else 5
        if observation == "flat":
            self.flat_slices = self._flat_slices()
            self._observation_spaces = {a: self._flat_space(self._observation_spaces[a]) for a in self.possible_agents}
        self._action_spaces = {a: gymnasium.spaces.Discrete(self.n_actions) for a in self.possible_agents}
        layers = (3 if self.fault_model is None else 5) + turn
        top = np.ones((layers, h, wd), dtype=np.uint8)
        if turn:
            top[-1] = 4  # heading + 1
        self.state_space = gymnasium.spaces.Box(np.zeros_like(top), top, dtype=np.uint8)

        # Static layers, padded by the view radius: shelves (and outside) and stations.
        k = self.view_radius
        self._static = np.zeros((2, h + 2 * k, wd + 2 * k), dtype=np.uint8)
        self._static[0] = 1
        self._static[0, k:k + h, k:k + wd] = w.kinds == Kind.SHELF
        self._static[1, k:k + h, k:k + wd] = w.kinds == Kind.STATION
        mask = np.ones((w.n_cells, 5), dtype=np.int8)
        mask[:, :4] = (w.neighbors != w.shelf) & (w.neighbors != np.arange(w.n_cells)[:, None])
        self._mask = mask
        self._rng: np.random.Generator | None = None
        self._fig = None

    # ------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> gymnasium.spaces.Space:
        return self._observation_spaces[agent]

    def _flat_slices(self) -> dict[str, slice]:
        """Where each part of a flat observation lies, in ``flat_slices``' order."""
        d = 2 * self.view_radius + 1
        sizes = {"cell": 2, "goal": 2}
        if self.motion == "turn":
            sizes["heading"] = 1
        if self.agent_counter > 1:
            sizes["counter"] = 1
        sizes["window"] = 4 * d * d
        sizes["action_mask"] = self.n_actions
        out, at = {}, 0
        for key, size in sizes.items():
            out[key] = slice(at, at + size)
            at += size
        return out

    def _flat_space(self, space: gymnasium.spaces.Dict) -> gymnasium.spaces.Box:
        """The ``Box`` of a flat observation: the ``Dict``'s bounds, part by part, then the mask's."""
        size = self.flat_slices["action_mask"].stop
        low, high = np.zeros(size, dtype=np.float32), np.ones(size, dtype=np.float32)
        for key, where in self.flat_slices.items():
            part = space.spaces.get(key)
            if isinstance(part, gymnasium.spaces.Box):
                high[where] = np.asarray(part.high, dtype=np.float32).ravel()
            elif isinstance(part, gymnasium.spaces.Discrete):
                high[where] = part.n - 1
        return gymnasium.spaces.Box(low, high, dtype=np.float32)

    def action_space(self, agent: str) -> gymnasium.spaces.Space:
        return self._action_spaces[agent]

    # ------------------------------------------------------------- checks
    def _check_starts(self, starts: str | Sequence[Cell]) -> str | np.ndarray:
        w, n = self.warehouse, self.n_robots
        if isinstance(starts, str):
            if starts == "random":
                free = len(np.setdiff1d(w.largest_component(), w.station_ids))
                if n > free:
                    where = "" if free == w.n_cells - len(w.station_ids) else " in its largest connected part"
                    raise EnvError(f"n_robots={n} is more than the {free} free cells of {w.name}{where} "
                                   "(stations excluded)")
            elif starts == "homes":
                if len(w.home_ids) == 0:
                    raise EnvError(f"starts='homes' but {w.name} has no robot homes ('r' cells)")
                free = w.n_cells - len(w.station_ids)
                if n > free:
                    raise EnvError(f"n_robots={n} is more than the {free} free cells of {w.name} (stations excluded)")
            else:
                raise EnvError(f"starts must be 'random', 'homes' or a list of (row, col), got {starts!r}")
            return starts
        cells = list(starts)
        if len(cells) != n:
            raise EnvError(f"starts lists {len(cells)} cells for n_robots={n}")
        ids = []
        for i, cell in enumerate(cells):
            try:
                ids.append(w.cell_id(tuple(cell), what=f"start of robot_{i}"))
            except FleetError as exc:
                raise EnvError(str(exc)) from None
        first: dict[int, int] = {}
        for i, cid in enumerate(ids):
            if cid in first:
                raise EnvError(f"starts: robot_{i} and robot_{first[cid]} both start on {w.cell(cid)}")
            first[cid] = i
        return np.array(ids, dtype=np.intp)

    # -------------------------------------------------------------- reset
    @property
    def faults(self) -> Faults | None:
        """This episode's fault state (delays, breakdowns, robot-steps lost,
        the delay log), or None without a fault model or before ``reset``."""
        return self._faults

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        w, n, rng = self.warehouse, self.n_robots, self._rng
        if isinstance(self._starts, np.ndarray):
            pos = self._starts.copy()
        elif self._starts == "homes":
            k = min(n, len(w.home_ids))
            pos = rng.choice(w.home_ids, size=k, replace=False).astype(np.intp)
            if k < n:  # more robots than homes: the rest start on random free cells
                free = np.setdiff1d(np.arange(w.n_cells), np.concatenate([w.station_ids, w.home_ids]))
                pos = np.concatenate([pos, rng.choice(free, size=n - k, replace=False)]).astype(np.intp)
        else:  # in the largest part of the map: closed-off pockets are not where the fleet works
            free = np.setdiff1d(w.largest_component(), w.station_ids)
            pos = rng.choice(free, size=n, replace=False).astype(np.intp)
        self._pos = pos
        self._rc = w.cells[pos].astype(np.int32)
        self._heading = np.ones(n, dtype=np.intp)  # everybody faces east (the turn model)
        self._alive = np.ones(n, dtype=bool)
        self._goal = np.full(n, -1, dtype=np.intp)
        self._phase = np.full(n, DONE, dtype=np.int64)
        self._done_tasks = np.zeros(n, dtype=np.int64)
        self._collided = np.zeros(n, dtype=bool)
        self._busy = np.zeros(n, dtype=np.int64)
        self._count = np.zeros(n, dtype=np.int64)  # ticks done of the action under way (agent_counter > 1)
        self._doing = np.full(n, -1, dtype=np.intp)  # that action (-1: none)
        self._started = np.zeros(n, dtype=bool)  # this step's command has begun
        #: ``(ticks, n_robots)`` int8: what each robot did in each tick of the last step (the turn
        #: model's action codes; a paused, refused or idle tick is a wait), and what it tried to do
        #: (the same but for a refused drive that no delayed or stopped robot explains: a collision)
        self.tick_actions = self.tick_commands = np.zeros((0, n), dtype=np.int8)
        self._t = 0
        self.ticks = 0  # execution ticks so far (agent_counter per step)
        self._dwell = getattr(self.tasks, "dwell", None)
        self._tick = getattr(self.tasks, "tick", None)
        self._dispatch = getattr(self.tasks, "dispatch", None)
        self.tasks.reset(w, n, rng)
        for i in range(n):
            self._assign(i)
        self._give_orders(np.arange(n))
        self.agents = self.possible_agents[:]
        idx = np.arange(n)
        if self.fault_model is not None:
            # the faults' own stream, from the seed: the tasks are those of the same run without faults
            rng = None if seed is not None or self._faults is None else self._faults.rng
            self._faults = Faults(self.fault_model, n, w.n_cells, seed=seed, rng=rng)
            self.fault_events = self._faults.advance(1, idx)
        return self._observe(idx)

    def _assign(self, i: int) -> bool:
        """Give robot i its next task; False when the source says it is done."""
        task = self.tasks.assign(i, int(self._pos[i]), self._rng)
        if task is None:
            self._goal[i], self._phase[i] = -1, DONE
            return False
        goal, phase = task
        self._goal[i], self._phase[i] = int(goal), int(phase)
        return True

    def _give_orders(self, idx: np.ndarray) -> None:
        """Let a dispatching source hand work to the idle robots among ``idx``."""
        if self._dispatch is None:
            return
        idle = idx[self._phase[idx] == IDLE]
        if idle.size:
            for i, (goal, phase) in self._dispatch(idle.tolist(), self._pos[idle].tolist(), self._rng).items():
                self._goal[i], self._phase[i] = int(goal), int(phase)

    # --------------------------------------------------------------- step
    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            return {}, {}, {}, {}, {}
        live = np.fromiter((self._index[a] for a in self.agents), dtype=np.intp, count=len(self.agents))
        turn = self.motion == "turn"
        wait = TURN_WAIT if turn else WAIT
        act = np.full(self.n_robots, wait, dtype=np.intp)
        for agent, a in actions.items():
            i = self._index.get(agent)
            if i is None:
                raise EnvError(f"unknown agent {agent!r} (agents are robot_0 .. robot_{self.n_robots - 1})")
            if a is None:
                continue
            if not self._alive[i]:
                raise EnvError(f"{agent} is no longer active (terminated or truncated) but was given action {a!r}")
            try:
                ok = float(a) == int(a) and 0 <= int(a) < 5
            except (TypeError, ValueError):
                ok = False
            ok = ok and int(a) < self.n_actions
            if not ok:
                what = ("Discrete(4) (0 forward, 1 turn clockwise, 2 turn counter-clockwise, 3 wait)"
                        if self.motion == "turn" else "Discrete(5) (0 up, 1 right, 2 down, 3 left, 4 wait)")
                raise EnvError(f"{agent}: action {a!r} is outside {what}")
            act[i] = int(a)

        w = self.warehouse
        held = self._busy[live] > 0  # at work: stays put whatever it was told
        act[live[held]] = wait
        f = self._faults
        if self.agent_counter > 1:
            return self._step_ticks(live, act, held)
        if f is not None:
            act[live[f.frozen[live]]] = wait  # delayed or stopped: does not move
            way = self._heading[live] if turn else np.minimum(act[live], 3)
            into = w.neighbors[self._pos[live], way]
            moving = act[live] == FORWARD if turn else act[live] != WAIT
            shut = moving & (into != w.shelf) & f.closed[np.minimum(into, w.n_cells - 1)]
            act[live[shut]] = wait  # nobody enters a closed cell
        if turn:
            target, heads, hit = turn_move(w, self._pos[live], self._heading[live], act[live], shelves=self.shelves)
            crashed = hit if self.shelves == "crash" else np.zeros(len(live), dtype=bool)
            nxt, collided, crashed = resolve_targets(w, self._pos[live], target, crashed)
            self._heading[live] = heads  # turns never collide; a blocked drive keeps its heading anyway
        else:
            nxt, collided, crashed = resolve(w, self._pos[live], act[live], shelves=self.shelves)
        self._t += 1
        self.ticks += 1
        if self._tick is not None:
            self._tick(self._t, self._rng)
        self._collided[:] = False
        self._collided[live] = collided
        reward = np.full(len(live), STEP_REWARD)
        reward[collided] += self.collision_reward
        terminated = np.zeros(len(live), dtype=bool)
        if crashed.any():
            hit = live[crashed]
            off = np.array(OFFSETS, dtype=np.int32)[self._heading[hit] if turn else act[hit]]
            self._rc[hit] += off  # the shelf cell it drove into
            reward[crashed] = CRASH_REWARD
            terminated |= crashed
            self._phase[hit] = CRASHED
            self._goal[hit] = -1
        moved = ~crashed
        self._pos[live[moved]] = nxt[moved]
        self._rc[live[moved]] = w.cells[nxt[moved]]
        if self.collisions == "terminate" and collided.any():
            terminated |= collided
            self._phase[live[collided]] = COLLIDED
            self._goal[live[collided]] = -1
        arrived = moved & (nxt == self._goal[live]) & ~terminated & ~held
        self._work(live, held, terminated)
        self._arrive(live, arrived, collided, reward, terminated)
        return self._finish(live, reward, terminated)

    def _step_ticks(self, live: np.ndarray, act: np.ndarray, held: np.ndarray):
        """A step of ``agent_counter`` execution ticks (the LoRR 2026 model).

        Each robot's command (``act``) begins at the first tick it can (not
        while delayed or stopped, not while an earlier action is still under
        way) and takes ``agent_counter`` ticks; the robot's cell or heading
        changes on the last. A delayed or stopped robot pauses, its action's
        progress kept, and goes on when it can: so a robot may be part way
        through an action when a step ends, and it then goes on with it
        whatever it is told next. Drives advance tick by tick as
        ``fleet.envs.dynamics.resolve_ticks`` allows; a refused drive waits and
        tries again next tick, and one that has not begun when the step ends
        is dropped. A drive refused for a reason other than a delayed or
        stopped robot in the way (one that would have been refused with
        nobody paused) is a collision. Goals are checked after every tick.
        """
        w, k_ticks, f = self.warehouse, self.agent_counter, self._faults
        n_live = len(live)
        cnt, doing, started = self._count, self._doing, self._started
        started[live] = False
        cmd = act[live]
        ticks = np.full((k_ticks, self.n_robots), TURN_WAIT, dtype=np.int8)
        asked = ticks.copy()
        collided = np.zeros(n_live, dtype=bool)
        terminated = np.zeros(n_live, dtype=bool)
        reward = np.full(n_live, STEP_REWARD)
        self._t += 1
        self._work(live, held, terminated)
        events: list[tuple[str, int, int]] = []
        none = np.zeros(n_live, dtype=bool)
        ran = 0
        for k in range(k_ticks):
            if self.max_ticks is not None and self.ticks >= self.max_ticks:
                break
            self.ticks += 1
            ran += 1
            frozen = f.frozen[live] if f is not None else none
            begin = (doing[live] < 0) & ~started[live] & (cmd != TURN_WAIT) & ~frozen & ~terminated
            doing[live[begin]] = cmd[begin]
            started[live[begin]] = True
            d = doing[live]
            fw = d == FORWARD
            pos, head, c = self._pos[live], self._heading[live], cnt[live]
            closed = f.closed if f is not None and f.closed.any() else None
            go = resolve_ticks(w, pos, head, c, fw, k_ticks, fw & ~frozen, closed)
            would = resolve_ticks(w, pos, head, c, fw, k_ticks, fw, closed) if frozen.any() else go
            into = w.neighbors[pos, head]
            open_ = (into != w.shelf) & (into != pos)
            if closed is not None:
                open_ &= ~closed[np.minimum(into, w.n_cells - 1)]
            collided |= fw & ~frozen & ~would & open_
            turning = ((d == CLOCKWISE) | (d == COUNTER)) & ~frozen
            adv = go | turning
            cnt[live[adv]] += 1
            ticks[k, live[adv]] = d[adv]
            tried = (d >= 0) & ~frozen & ~(fw & ~go & would)  # what it tried: held back by a fault, a wait
            asked[k, live[tried]] = d[tried]
            done = adv & (cnt[live] >= k_ticks)
            moved = done & fw
            self._pos[live[moved]] = into[moved]
            self._rc[live[moved]] = w.cells[into[moved]]
            turned = done & turning
            self._heading[live[turned]] = (head[turned] + np.where(d[turned] == CLOCKWISE, 1, 3)) % 4
            cnt[live[done]] = 0
            doing[live[done]] = -1
            if self._tick is not None:
                self._tick(self.ticks, self._rng)
            arrived = (self._pos[live] == self._goal[live]) & ~terminated & (self._busy[live] == 0)
            self._arrive(live, arrived, none, reward, terminated)
            if f is not None:  # the faults of the next tick
                events += f.advance(self.ticks + 1, live[~terminated])
        waiting = (doing[live] >= 0) & (cnt[live] == 0)  # never began: dropped
        doing[live[waiting]] = -1
        self.tick_actions, self.tick_commands = ticks[:ran], asked[:ran]
        self._collided[:] = False
        self._collided[live] = collided
        reward[collided] += self.collision_reward
        if f is not None:
            self.fault_events = events
        return self._finish(live, reward, terminated)

    def _work(self, live: np.ndarray, held: np.ndarray, terminated: np.ndarray) -> None:
        """Work goes on (not on a broken robot); when it is done, the next task."""
        f = self._faults
        for j in np.flatnonzero(held):
            i = int(live[j])
            if f is not None and f.stop_left[i] > 0:
                continue
            self._busy[i] -= 1
            if self._busy[i] == 0 and not self._assign(i):
                terminated[j] = True

    def _arrive(self, live: np.ndarray, arrived: np.ndarray, collided: np.ndarray, reward: np.ndarray,
                terminated: np.ndarray) -> None:
        """The robots ``live[arrived]`` reached their goals: reward, work or the next task."""
        for j in np.flatnonzero(arrived):
            i = int(live[j])
            reward[j] = GOAL_REWARD + (self.collision_reward if collided[j] else 0.0)
            self._done_tasks[i] += 1
            stay = self._dwell(i, int(self._phase[i])) if self._dwell is not None else 0
            if stay > 0:
                self._busy[i] = stay
                self._phase[i] = PICKING if self._phase[i] == TO_PICK else DROPPING
            elif not self._assign(i):
                terminated[j] = True

    def _finish(self, live: np.ndarray, reward: np.ndarray, terminated: np.ndarray):
        """The end of a step: new work for idle robots, truncation, the faults
        of the next step, and the step's returns."""
        f = self._faults
        if self._dispatch is not None:
            self._give_orders(live[~terminated])
        else:
            for j in np.flatnonzero(self._phase[live] == IDLE):  # nothing to do: is there now?
                if not terminated[j] and not self._assign(int(live[j])):
                    terminated[j] = True
        last = self._t >= self.max_cycles or (self.max_ticks is not None and self.ticks >= self.max_ticks)
        truncated = last & ~terminated
        self._alive[live[terminated | truncated]] = False
        if f is not None and self.agent_counter == 1:  # the faults of the next step, reported now
            self.fault_events = f.advance(self._t + 1, np.flatnonzero(self._alive))

        obs, infos = self._observe(live)
        names = self.agents
        rewards = dict(zip(names, reward.tolist(), strict=True))
        terms = dict(zip(names, terminated.tolist(), strict=True))
        truncs = dict(zip(names, np.broadcast_to(truncated, len(live)).tolist(), strict=True))
        self.agents = [a for a, gone in zip(names, (terminated | truncated).tolist(), strict=True) if not gone]
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terms, truncs, infos

    # ------------------------------------------------------- observations
    def _observe(self, idx: np.ndarray) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """The observations and infos of robots ``idx``, in the ``observation`` form asked for."""
        obs, infos = self._observations(idx), self._infos(idx)
        if self.observation == "dict":
            return obs, infos
        names = [self.possible_agents[i] for i in idx.tolist()]
        flat = np.empty((len(names), self.flat_slices["action_mask"].stop), dtype=np.float32)
        for key, where in self.flat_slices.items():
            if key == "action_mask":
                part = [infos[a]["action_mask"] for a in names]
            else:
                part = [obs[a][key] for a in names]
            flat[:, where] = np.asarray(part, dtype=np.float32).reshape(len(names), -1)
        return {a: flat[j] for j, a in enumerate(names)}, infos

    def _observations(self, idx: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        k = self.view_radius
        d = 2 * k + 1
        rc = self._rc[idx]
        grid = np.empty((3,) + self._static.shape[1:], dtype=np.uint8)
        grid[:2] = self._static
        if self._faults is not None and self._faults.closed.any():
            c = self.warehouse.cells[np.flatnonzero(self._faults.closed)]
            grid[0, c[:, 0] + k, c[:, 1] + k] = 1  # a closed cell is an obstacle
        grid[2] = 0
        alive_rc = self._rc[self._alive]
        grid[2, alive_rc[:, 0] + k, alive_rc[:, 1] + k] = 1
        windows = np.empty((len(idx), 4, d, d), dtype=np.uint8)
        view = sliding_window_view(grid, (d, d), axis=(1, 2))  # (3, H, W, d, d)
        win = view[:, rc[:, 0], rc[:, 1]]  # (3, n, d, d): the window centred on each robot
        windows[:, 0] = win[0]
        windows[:, 1] = win[2]
        windows[:, 2] = win[1]
        windows[:, 1, k, k] = 0  # the robot itself
        goal_rc = np.where((self._goal[idx] >= 0)[:, None], self.warehouse.cells[self._goal[idx]], rc)
        goal_rc = goal_rc.astype(np.int32)
        off = np.clip(goal_rc - rc, -k, k) + k
        windows[:, 3] = 0
        windows[np.arange(len(idx)), 3, off[:, 0], off[:, 1]] = 1
        if self.agent_counter > 1:
            heads, counts = self._heading[idx].tolist(), self._count[idx].tolist()
            return {
                self.possible_agents[i]: {"cell": rc[j], "goal": goal_rc[j], "heading": heads[j],
                                          "counter": counts[j], "window": windows[j]}
                for j, i in enumerate(idx.tolist())
            }
        if self.motion == "turn":
            heads = self._heading[idx].tolist()
            return {
                self.possible_agents[i]: {"cell": rc[j], "goal": goal_rc[j], "heading": heads[j], "window": windows[j]}
                for j, i in enumerate(idx.tolist())
            }
        return {
            self.possible_agents[i]: {"cell": rc[j], "goal": goal_rc[j], "window": windows[j]}
            for j, i in enumerate(idx.tolist())
        }

    def _infos(self, idx: np.ndarray) -> dict[str, dict[str, Any]]:
        w = self.warehouse
        pos = np.minimum(self._pos[idx], w.n_cells - 1)
        busy = self._busy[idx]
        f = self._faults
        frozen = f.frozen[idx] if f is not None else np.zeros(len(idx), dtype=bool)
        turn = self.motion == "turn"
        if turn:  # forward where the grid move of the heading is allowed; turns and waiting always
            masks = np.ones((len(idx), 4), dtype=np.int8)
            masks[:, 0] = self._mask[pos, self._heading[idx]]
        else:
            masks = self._mask[pos]
        if busy.any() or frozen.any() or (f is not None and f.closed.any()):
            masks = masks.copy()
            if f is not None and f.closed.any():
                if turn:
                    into = w.neighbors[pos, self._heading[idx]]
                    masks[:, 0] &= ~f.closed[np.minimum(into, w.n_cells - 1)] | (into == w.shelf)
                else:
                    into = w.neighbors[pos, :4]
                    masks[:, :4] &= ~f.closed[np.minimum(into, w.n_cells - 1)] | (into == w.shelf)
            masks[(busy > 0) | frozen] = _HELD_TURN if turn else _HELD
        names = [self.possible_agents[i] for i in idx.tolist()]
        out = infos_from_arrays(w, names, self._info_arrays(idx), masks)
        if self.agent_counter > 1:
            doing, counts = self._doing[idx].tolist(), self._count[idx].tolist()
            for name, a, c in zip(names, doing, counts, strict=True):
                out[name]["doing"] = _DOING[a] if c > 0 else None
                out[name]["counter"] = c
        return out

    def info_arrays(self, agents: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """The cells and the infos a recording uses of ``agents`` (default: the
        live ones; after the last step, the robots of its infos), as arrays in
        that order: ``rc`` ``(n, 2)``, ``goal`` (cell id, -1 for none),
        ``phase`` (index into ``fleet.envs.tasks.PHASES``), ``tasks_completed``,
        ``collided``, ``busy``, ``delayed``, ``stopped`` (-1: for good) and, in
        the turn model, ``heading`` (index into ``HEADINGS``). A few numpy
        calls, where the infos dict costs a Python loop over the robots; for
        the whole fleet they are views of the env's own arrays, valid until the
        next ``step``. ``infos_from_arrays`` turns them back into those infos."""
        agents = self.agents if agents is None else agents
        if len(agents) == self.n_robots:  # every robot, in their order: views, no copies
            return self._info_arrays(slice(None))
        return self._info_arrays(np.fromiter((self._index[a] for a in agents), dtype=np.intp, count=len(agents)))

    def _info_arrays(self, idx: np.ndarray | slice) -> dict[str, np.ndarray]:
        f = self._faults
        out = {"rc": self._rc[idx], "goal": self._goal[idx], "phase": self._phase[idx],
               "tasks_completed": self._done_tasks[idx], "collided": self._collided[idx], "busy": self._busy[idx]}
        if f is not None:
            out["delayed"] = f.delay_left[idx]
            out["stopped"] = np.where(f.stop_left[idx] >= FOREVER, -1, f.stop_left[idx])
        if self.motion == "turn":
            out["heading"] = self._heading[idx]
        return out

    def state(self) -> np.ndarray:
        """``(3, H, W)`` uint8: shelves, robots, goals of the live robots."""
        w = self.warehouse
        out = np.zeros(self.state_space.shape, dtype=np.uint8)
        out[0] = w.kinds == Kind.SHELF
        if hasattr(self, "_alive"):
            rc = self._rc[self._alive]
            out[1, rc[:, 0], rc[:, 1]] = 1
            goals = self._goal[self._alive]
            g = w.cells[goals[goals >= 0]]
            out[2, g[:, 0], g[:, 1]] = 1
            f = self._faults
            if f is not None:
                rc = self._rc[self._alive & f.frozen]
                out[3, rc[:, 0], rc[:, 1]] = 1
                c = w.cells[np.flatnonzero(f.closed)]
                out[4, c[:, 0], c[:, 1]] = 1
            if self.motion == "turn":
                rc = self._rc[self._alive]
                out[-1, rc[:, 0], rc[:, 1]] = self._heading[self._alive] + 1
        return out

    # ------------------------------------------------------------ render
    @functools.cached_property
    def _palette(self) -> np.ndarray:
        """One colour per robot, hues spread by the golden ratio."""
        hues = (np.arange(self.n_robots) * 0.618033988749895) % 1.0
        return (np.array([colorsys.hsv_to_rgb(h, 0.85, 0.9) for h in hues]) * 255).astype(np.uint8)

    def render(self) -> str | np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() needs a render_mode: pass render_mode='ansi', 'rgb_array' or 'human'")
            return None
        if self.render_mode == "ansi":
            return self._ansi()
        image = self._rgb()
        if self.render_mode == "rgb_array":
            return image
        self._show(image)
        return None

    def _ansi(self) -> str:
        w = self.warehouse
        marks: dict[Cell, str] = {}
        if hasattr(self, "_alive"):
            for i in np.flatnonzero(self._alive):
                if self._goal[i] >= 0:
                    marks[w.cell(int(self._goal[i]))] = "+"
            for i in np.flatnonzero(self._alive):
                mark = _ARROWS[self._heading[i]] if self.motion == "turn" else str(i % 10)
                marks[tuple(int(v) for v in self._rc[i])] = mark
        return w.show(marks) + "\n"

    def _rgb(self) -> np.ndarray:
        w = self.warehouse
        px = max(3, min(16, 640 // max(w.height, w.width)))
        colours = np.zeros((len(Kind), 3), dtype=np.uint8)
        for kind, rgb in _CELL_COLOURS.items():
            colours[kind] = rgb
        image = np.repeat(np.repeat(colours[w.kinds], px, axis=0), px, axis=1)
        if hasattr(self, "_alive"):
            m = max(1, px // 5)
            for i in np.flatnonzero(self._alive):
                colour = self._palette[i]
                if self._goal[i] >= 0:  # goal: a small square in the robot's colour
                    gr, gc = w.cells[self._goal[i]] * px
                    image[gr + 2 * m:gr + px - 2 * m, gc + 2 * m:gc + px - 2 * m] = colour
                r, c = self._rc[i] * px
                image[r + m:r + px - m, c + m:c + px - m] = colour
                if self.motion == "turn":  # the front: a dark strip on the side it faces
                    dr, dc = OFFSETS[self._heading[i]]
                    r0, c0 = r + m + (px - 2 * m - m) * (dr > 0), c + m + (px - 2 * m - m) * (dc > 0)
                    rows = slice(r0, r0 + m) if dr else slice(r + m, r + px - m)
                    cols = slice(c0, c0 + m) if dc else slice(c + m, c + px - m)
                    image[rows, cols] = colour // 3
        return image

    def _show(self, image: np.ndarray) -> None:
        try:
            import matplotlib.pyplot as plt
        except ImportError:
            raise FleetError(
                "render_mode='human' needs matplotlib: pip install matplotlib (or pip install 'fleet-planner[render]')"
            ) from None
        if self._fig is None:
            self._fig, ax = plt.subplots()
            ax.set_axis_off()
            self._im = ax.imshow(image)
        else:
            self._im.set_data(image)
        self._fig.canvas.draw_idle()
        if plt.get_backend().lower() != "agg":
            plt.pause(1.0 / self.metadata["render_fps"])

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None


def _positive_int(value: Any, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise EnvError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def infos_from_arrays(warehouse: Warehouse, names: Sequence[str], arrays: dict[str, np.ndarray],
                      masks: np.ndarray | None = None) -> dict[str, dict]:
    """The infos ``info_arrays`` came from: ``goal``, ``phase``,
    ``tasks_completed``, ``collided``, ``busy``, ``delayed``, ``stopped``,
    ``heading`` in the turn model and, given ``masks``, ``action_mask`` (the
    env builds its own infos here, from the same arrays)."""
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


def parallel_env(**kwargs: Any) -> WarehouseEnv:
    """The native parallel environment (see ``WarehouseEnv`` for the arguments)."""
    return WarehouseEnv(**kwargs)


def raw_env(**kwargs: Any):
    """The AEC version, unwrapped: ``parallel_to_aec(parallel_env(**kwargs))``."""
    return conversions.parallel_to_aec(parallel_env(**kwargs))


def env(**kwargs: Any):
    """The AEC version with PettingZoo's usual wrappers."""
    aec = raw_env(**kwargs)
    aec = wrappers.AssertOutOfBoundsWrapper(aec)
    return wrappers.OrderEnforcingWrapper(aec)
