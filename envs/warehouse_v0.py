"""PettingZoo parallel environment: many robots in one warehouse.

``parallel_env(**kwargs)`` is the native ``ParallelEnv``; ``raw_env(**kwargs)``
its AEC conversion (``parallel_to_aec``) and ``env(**kwargs)`` that conversion
with PettingZoo's usual wrappers. The rules live in ``fleet.envs.world.World``
(state, steps, tasks, faults; its moves are ``fleet.envs.dynamics``'s, the same
``move`` that Q-learning trains on, and ``resolve`` for conflicts between
robots); this module adapts a world to PettingZoo: spaces, observations,
infos and rewards built from the world's arrays.

>>> e = parallel_env(map="seed", n_robots=2, tasks="single")
>>> obs, infos = e.reset(seed=0)
>>> sorted(obs["robot_0"]), infos["robot_0"]["phase"]
(['cell', 'goal', 'window'], 'to_station')
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from pettingzoo import ParallelEnv
from pettingzoo.utils import conversions, wrappers

from fleet.envs.dynamics import CLOCKWISE, COUNTER, FORWARD
from fleet.envs.errors import EnvError
from fleet.envs.faults import FaultModel
from fleet.envs.maps import Cell, Kind, Warehouse, load_map
from fleet.envs.render import ansi, palette, rgb, show
from fleet.envs.tasks import TaskSource
from fleet.envs.world import ACTION_SPACES, MOTIONS, Rules, World, infos_from_arrays, positive_int

__all__ = ["MOTIONS", "OBSERVATIONS", "WarehouseEnv", "env", "infos_from_arrays", "parallel_env", "raw_env"]

OBSERVATIONS = ("dict", "flat")
_DOING = {FORWARD: "forward", CLOCKWISE: "clockwise", COUNTER: "counter"}  # an action under way, in infos


def _of_world(name: str, doc: str) -> property:
    """A read-only property that is the world's attribute ``name``."""
    return property(lambda self: getattr(self.world, name), doc=doc)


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
        rules = Rules(motion=motion, agent_counter=agent_counter, collisions=collisions, shelves=shelves,
                      collision_reward=collision_reward, max_cycles=max_cycles, max_ticks=max_ticks)
        #: the world this env adapts: its state, rules, tasks and faults
        self.world = world = World(load_map(map, stations=stations), n_robots, tasks=tasks, starts=starts,
                                   faults=faults, rules=rules)
        self.view_radius = positive_int(view_radius, "view_radius", minimum=0)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if observation not in OBSERVATIONS:
            raise EnvError(f"observation must be 'dict' or 'flat', got {observation!r}")
        self.warehouse, self.n_robots, self.tasks = world.warehouse, world.n_robots, world.tasks
        self.motion, self.agent_counter, self.n_actions = world.motion, world.agent_counter, world.n_actions
        self.max_cycles, self.max_ticks = rules.max_cycles, rules.max_ticks
        self.collisions, self.shelves, self.collision_reward = rules.collisions, rules.shelves, rules.collision_reward
        self.fault_model, self.render_mode, self.observation = world.fault_model, render_mode, observation
        self.possible_agents = [f"robot_{i}" for i in range(self.n_robots)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self._make_spaces()
        self._static = self._static_layers()
        self._figure: tuple | None = None

    # ------------------------------------------------------------ spaces
    def _make_spaces(self) -> None:
        w, turn = self.warehouse, self.motion == "turn"
        d = 2 * self.view_radius + 1
        high = np.array([w.height - 1, w.width - 1], dtype=np.int32)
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
        if self.observation == "flat":
            self.flat_slices = self._flat_slices()
            self._observation_spaces = {a: self._flat_space(self._observation_spaces[a]) for a in self.possible_agents}
        self._action_spaces = {a: gymnasium.spaces.Discrete(self.n_actions) for a in self.possible_agents}
        top = np.ones((self.world.state_layers, w.height, w.width), dtype=np.uint8)
        if turn:
            top[-1] = 4  # heading + 1
        self.state_space = gymnasium.spaces.Box(np.zeros_like(top), top, dtype=np.uint8)

    def _static_layers(self) -> np.ndarray:
        """The layers that never change, padded by the view radius: shelves (and outside) and stations."""
        w, k = self.warehouse, self.view_radius
        static = np.zeros((2, w.height + 2 * k, w.width + 2 * k), dtype=np.uint8)
        static[0] = 1
        static[0, k:k + w.height, k:k + w.width] = w.kinds == Kind.SHELF
        static[1, k:k + w.height, k:k + w.width] = w.kinds == Kind.STATION
        return static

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

    # ------------------------------------------------------- world state
    faults = _of_world("faults", """This episode's fault state (delays, breakdowns, robot-steps lost,
        the delay log), or None without a fault model or before ``reset``.""")
    fault_events = _of_world("fault_events", "The ``(kind, robot or cell id, steps)`` fault events of the coming step.")
    ticks = _of_world("ticks", "Execution ticks so far (``agent_counter`` a step).")
    tick_actions = _of_world("tick_actions", "``(ticks, n_robots)`` int8: what each robot did in each tick of the last "
                             "step.")
    tick_commands = _of_world("tick_commands", "``(ticks, n_robots)`` int8: what each robot tried in each tick of the "
                              "last step.")

    # -------------------------------------------------------------- reset
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        self.world.reset(seed)
        self.agents = self.possible_agents[:]
        return self._observe(np.arange(self.n_robots))

    # --------------------------------------------------------------- step
    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            return {}, {}, {}, {}, {}
        alive = self.world.alive
        act = np.full(self.n_robots, self.world.wait, dtype=np.intp)
        for agent, a in actions.items():
            i = self._index.get(agent)
            if i is None:
                raise EnvError(f"unknown agent {agent!r} (agents are robot_0 .. robot_{self.n_robots - 1})")
            if a is None:
                continue
            if not alive[i]:
                raise EnvError(f"{agent} is no longer active (terminated or truncated) but was given action {a!r}")
            try:
                ok = float(a) == int(a) and 0 <= int(a) < 5
            except (TypeError, ValueError):
                ok = False
            if not (ok and int(a) < self.n_actions):
                raise EnvError(f"{agent}: action {a!r} is outside {ACTION_SPACES[self.motion]}")
            act[i] = int(a)
        r = self.world.step(act)
        obs, infos = self._observe(r.robots)
        names = self.agents
        rewards = dict(zip(names, r.rewards.tolist(), strict=True))
        terms = dict(zip(names, r.terminated.tolist(), strict=True))
        truncs = dict(zip(names, r.truncated.tolist(), strict=True))
        gone = (r.terminated | r.truncated).tolist()
        self.agents = [a for a, out in zip(names, gone, strict=True) if not out]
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
        world, k = self.world, self.view_radius
        d = 2 * k + 1
        all_rc, goals = world.rc, world.goals
        rc = all_rc[idx]
        grid = np.empty((3,) + self._static.shape[1:], dtype=np.uint8)
        grid[:2] = self._static
        closed = world.closed
        if closed is not None and closed.any():
            c = self.warehouse.cells[np.flatnonzero(closed)]
            grid[0, c[:, 0] + k, c[:, 1] + k] = 1  # a closed cell is an obstacle
        grid[2] = 0
        alive_rc = all_rc[world.alive]
        grid[2, alive_rc[:, 0] + k, alive_rc[:, 1] + k] = 1
        windows = np.empty((len(idx), 4, d, d), dtype=np.uint8)
        view = sliding_window_view(grid, (d, d), axis=(1, 2))  # (3, H, W, d, d)
        win = view[:, rc[:, 0], rc[:, 1]]  # (3, n, d, d): the window centred on each robot
        windows[:, 0] = win[0]
        windows[:, 1] = win[2]
        windows[:, 2] = win[1]
        windows[:, 1, k, k] = 0  # the robot itself
        goal_rc = np.where((goals[idx] >= 0)[:, None], self.warehouse.cells[goals[idx]], rc)
        goal_rc = goal_rc.astype(np.int32)
        off = np.clip(goal_rc - rc, -k, k) + k
        windows[:, 3] = 0
        windows[np.arange(len(idx)), 3, off[:, 0], off[:, 1]] = 1
        names = self.possible_agents
        if self.agent_counter > 1:
            heads, counts = world.headings[idx].tolist(), world.counter[idx].tolist()
            return {
                names[i]: {"cell": rc[j], "goal": goal_rc[j], "heading": heads[j], "counter": counts[j],
                           "window": windows[j]}
                for j, i in enumerate(idx.tolist())
            }
        if self.motion == "turn":
            heads = world.headings[idx].tolist()
            return {
                names[i]: {"cell": rc[j], "goal": goal_rc[j], "heading": heads[j], "window": windows[j]}
                for j, i in enumerate(idx.tolist())
            }
        return {names[i]: {"cell": rc[j], "goal": goal_rc[j], "window": windows[j]} for j, i in enumerate(idx.tolist())}

    def _infos(self, idx: np.ndarray) -> dict[str, dict[str, Any]]:
        world = self.world
        names = [self.possible_agents[i] for i in idx.tolist()]
        out = infos_from_arrays(self.warehouse, names, world.info_arrays(idx), world.action_masks(idx))
        if self.agent_counter > 1:
            doing, counts = world.doing[idx].tolist(), world.counter[idx].tolist()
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
        the whole fleet they are views of the world's own arrays, valid until the
        next ``step`` (``World.info_arrays``). ``infos_from_arrays`` turns them back into those infos."""
        agents = self.agents if agents is None else agents
        if len(agents) == self.n_robots:  # every robot, in their order: views, no copies
            return self.world.info_arrays()
        return self.world.info_arrays(np.fromiter((self._index[a] for a in agents), dtype=np.intp, count=len(agents)))

    def state(self) -> np.ndarray:
        """``(3, H, W)`` uint8: shelves, robots, goals of the live robots (``World.state``)."""
        return self.world.state()

    # ------------------------------------------------------------ render
    @functools.cached_property
    def _palette(self) -> np.ndarray:
        return palette(self.n_robots)

    def render(self) -> str | np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() needs a render_mode: pass render_mode='ansi', 'rgb_array' or 'human'")
            return None
        if self.render_mode == "ansi":
            return ansi(self.world)
        image = rgb(self.world, self._palette)
        if self.render_mode == "rgb_array":
            return image
        self._figure = show(image, self._figure, self.metadata["render_fps"])
        return None

    def close(self) -> None:
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure[0])
            self._figure = None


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
