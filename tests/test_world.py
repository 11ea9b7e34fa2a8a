"""The world core: one seed and one action sequence give one trajectory, through
the ``World`` directly and through the PettingZoo env that wraps it, for grid
and turning moves, with faults and with the 2026 ticks; and the trajectories
are those the env gave before it was split into a world and an adapter (their
digests, pinned below, were taken from that env)."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from fleet.envs.dynamics import HEADINGS
from fleet.envs.errors import EnvError
from fleet.envs.faults import FaultModel
from fleet.envs.tasks import PHASES
from fleet.envs.warehouse_v0 import parallel_env
from fleet.envs.world import Rules, StepResult, World

FAULTS = FaultModel(delay_p=0.05, delay_steps=(1, 4), breakdown_mtbf=60, repair_steps=5,
                    closures=((10, 5, 40), (30, 0, None)), breakdowns=((1, 3),))

#: name -> (env keyword arguments, steps); every case runs on the built-in ``seed`` map
CASES = {
    "grid_pickpack": (dict(n_robots=4, tasks="pickpack", shelves="block"), 150),
    "grid_crash": (dict(n_robots=4, tasks="endpoints", shelves="crash"), 60),
    "grid_terminate": (dict(n_robots=6, tasks="endpoints", shelves="block", collisions="terminate"), 80),
    "grid_single": (dict(n_robots=5, tasks="single", shelves="block"), 200),
    "grid_faults": (dict(n_robots=4, tasks="endpoints", shelves="block", faults=FAULTS), 150),
    "turn_endpoints": (dict(n_robots=4, tasks="endpoints", shelves="block", motion="turn"), 150),
    "turn_crash": (dict(n_robots=4, tasks="pickpack", shelves="crash", motion="turn"), 80),
    "turn_faults": (dict(n_robots=4, tasks="pickpack", shelves="block", motion="turn", faults=FAULTS), 150),
    "ticks": (dict(n_robots=4, tasks="endpoints", shelves="block", motion="turn", agent_counter=3), 100),
    "ticks_faults": (dict(n_robots=4, tasks="pickpack", shelves="block", motion="turn", agent_counter=2,
                          faults=FAULTS, max_ticks=150), 100),
}

#: sha1 of ``_env_trace`` of each case, taken from the env before the split (seed 7, actions seed 11)
DIGESTS = {
    "grid_pickpack": "6eec2cf1ec9dd977087a3725a4b99749e3dfc035",
    "grid_crash": "33c30d1fa8c11c1a3e00ff8a6882e63f63230cc9",
    "grid_terminate": "3e7bd7ef3b1cd24ccdaddbabee392796cb53aa83",
    "grid_single": "95a182e57ed5ab61be772c01a40bfc635596ca71",
    "grid_faults": "378f0f0d6a0c2453a20ca0ddeb2afb38dbb08183",
    "turn_endpoints": "d856739c3a1d8d7dfbd89aceb9da3ed95e4cfeeb",
    "turn_crash": "24128aacc9d09e12fc1cb64c8f68cc858695b4be",
    "turn_faults": "a7c740736eb5b5500ca3d9bfacbb58864a1f2350",
    "ticks": "bff37848f74756d0ee70f366901c45fe118d5b31",
    "ticks_faults": "f37712f32781128209776250a6e7126d63bf0fda",
}


class _Steer:
    """Mostly towards the goal (a quarter of the actions random), so that tasks
    get finished, robots meet and crash: the actions of one step from the
    robots' cells, goals (-1: none) and headings, the same whoever reports them."""

    def __init__(self, warehouse, n_actions: int, seed: int) -> None:
        self.w, self.n_actions, self.rng, self.depth = warehouse, n_actions, np.random.default_rng(seed), {}

    def __call__(self, cells: np.ndarray, goals: np.ndarray, headings: np.ndarray) -> np.ndarray:
        w, n = self.w, len(cells)
        random, pick = self.rng.random(n) < 0.25, self.rng.integers(0, self.n_actions, n)
        out = pick.copy()
        for i in np.flatnonzero(~random & (goals >= 0)):
            g = int(goals[i])
            if g not in self.depth:
                self.depth[g] = np.append(w.reach([g]), -1)  # and -1 for the shelf
            depth, nbrs = self.depth[g], w.neighbors[cells[i], :4]
            closer = np.flatnonzero((nbrs != w.shelf) & (depth[nbrs] >= 0) & (depth[nbrs] < depth[cells[i]]))
            if closer.size:
                way = int(closer[0])
                out[i] = way if self.n_actions == 5 else (0 if headings[i] == way else 1)
        return out


def _env_trace(kwargs: dict, steps: int, seed: int = 7, action_seed: int = 11) -> list:
    """Each step's cells, headings, goals, phases, tasks, collisions, rewards and
    endings of the live robots, from the env's observations, infos and returns."""
    env = parallel_env(map="seed", max_cycles=steps, **kwargs)
    obs, infos = env.reset(seed=seed)
    steer, w, n = _Steer(env.warehouse, env.n_actions, action_seed), env.warehouse, env.n_robots
    trace = [_env_row(env.possible_agents, obs, infos, {}, {}, {}, env.fault_events)]
    while env.agents:
        cells, goals, heads = np.zeros(n, dtype=np.intp), np.full(n, -1), np.ones(n, dtype=np.intp)
        for a in env.agents:
            i = env.possible_agents.index(a)
            cells[i] = w.cell_id(tuple(int(v) for v in obs[a]["cell"]))
            goals[i] = -1 if infos[a]["goal"] is None else w.cell_id(infos[a]["goal"])
            heads[i] = HEADINGS.index(infos[a]["heading"]) if "heading" in infos[a] else 1
        act = steer(cells, goals, heads).tolist()
        live = list(env.agents)
        obs, rewards, terms, truncs, infos = env.step({a: act[env.possible_agents.index(a)] for a in live})
        trace.append(_env_row(live, obs, infos, rewards, terms, truncs, env.fault_events))
    return trace


def _env_row(names, obs, infos, rewards, terms, truncs, events) -> dict:
    return {
        "robots": [int(a.split("_")[1]) for a in names],
        "cells": [[int(v) for v in obs[a]["cell"]] for a in names],
        "headings": [HEADINGS.index(infos[a]["heading"]) if "heading" in infos[a] else 1 for a in names],
        "goals": [list(infos[a]["goal"]) if infos[a]["goal"] is not None else None for a in names],
        "phases": [infos[a]["phase"] for a in names],
        "tasks": [infos[a]["tasks_completed"] for a in names],
        "collided": [bool(infos[a]["collided"]) for a in names],
        "rewards": [float(rewards[a]) for a in names] if rewards else [],
        "terminated": [bool(terms[a]) for a in names] if terms else [],
        "truncated": [bool(truncs[a]) for a in names] if truncs else [],
        "events": [list(e) for e in events],
    }


def _world_trace(kwargs: dict, steps: int, seed: int = 7, action_seed: int = 11) -> list:
    """``_env_trace`` of the ``World`` stepped directly, from its arrays and ``StepResult``s."""
    kwargs = dict(kwargs)
    world_args = {k: kwargs.pop(k) for k in ("tasks", "faults") if k in kwargs}
    n = kwargs.pop("n_robots")
    world = World("seed", n, **world_args, rules=Rules(max_cycles=steps, **kwargs))
    world.reset(seed=seed)
    steer = _Steer(world.warehouse, world.n_actions, action_seed)
    trace = [_world_row(world, world.live, None)]
    while world.live.size:
        result = world.step(steer(world.cells, np.where(world.alive, world.goals, -1), world.headings))
        trace.append(_world_row(world, result.robots, result))
    return trace


def _world_row(world: World, live: np.ndarray, r: StepResult | None) -> dict:
    cells = world.warehouse.cells
    goals = world.goals[live]
    return {
        "robots": live.tolist(),
        "cells": world.rc[live].tolist(),
        "headings": world.headings[live].tolist(),
        "goals": [cells[g].tolist() if g >= 0 else None for g in goals.tolist()],
        "phases": [PHASES[p] for p in world.phases[live].tolist()],
        "tasks": world.tasks_completed[live].tolist(),
        "collided": world.collided[live].tolist(),
        "rewards": r.rewards.tolist() if r is not None else [],
        "terminated": r.terminated.tolist() if r is not None else [],
        "truncated": r.truncated.tolist() if r is not None else [],
        "events": [list(e) for e in world.fault_events],
    }


def _digest(trace: list) -> str:
    return hashlib.sha1(json.dumps(trace, sort_keys=True).encode()).hexdigest()


@pytest.mark.parametrize("name", CASES)
def test_the_world_and_the_env_walk_one_trajectory(name):
    kwargs, steps = CASES[name]
    env, world = _env_trace(kwargs, steps), _world_trace(kwargs, steps)
    assert len(env) == len(world)
    for t, (a, b) in enumerate(zip(env, world, strict=True)):
        assert a == b, f"step {t}: the env and the world differ"
    # the rules were exercised: tasks finished, collisions or crashes
    assert any(t > 0 for row in env for t in row["tasks"])
    assert any(c for row in env for c in row["collided"]) or any(p == "crashed" for row in env for p in row["phases"])


@pytest.mark.parametrize("name", CASES)
def test_the_trajectories_are_those_of_the_env_before_the_split(name):
    kwargs, steps = CASES[name]
    assert _digest(_env_trace(kwargs, steps)) == DIGESTS[name]


def test_the_world_is_stepped_by_arrays():
    world = World("seed", 3, tasks="endpoints", motion="turn", shelves="block")
    assert world.rules == Rules(motion="turn", shelves="block") and world.n_actions == 4 and world.wait == 3
    with pytest.raises(EnvError, match=r"step\(\) before reset\(\)"):
        world.step(np.zeros(3, dtype=int))
    world.reset(seed=0)
    start = world.cells.copy()
    r = world.step(np.array([3, 1, 2]))  # wait, turn clockwise, turn counter-clockwise
    assert r.robots.tolist() == [0, 1, 2] and r.rewards.tolist() == [-1.0] * 3
    assert world.cells.tolist() == start.tolist() and world.headings.tolist() == [1, 2, 0]
    assert world.t == 1 and world.ticks == 1 and not r.collided.any() and r.finished.tolist() == [0, 0, 0]
    with pytest.raises(ValueError, match="read-only"):
        world.cells[0] = 5


@pytest.mark.parametrize(("actions", "message"), [
    (np.zeros(2, dtype=int), r"actions must be 3 integers, one per robot, got shape \(2,\)"),
    (np.zeros(3), r"actions must be 3 integers, one per robot, got shape \(3,\) float64"),
    (np.array([0, 5, 0]), r"robot 1: action 5 is outside Discrete\(5\) \(0 up, 1 right, 2 down, 3 left, 4 wait\)"),
    (np.array([0, 0, -1]), r"robot 2: action -1 is outside Discrete\(5\)"),
])
def test_bad_actions_are_named(actions, message):
    world = World("seed", 3, tasks="endpoints")
    world.reset(seed=0)
    with pytest.raises(EnvError, match=message):
        world.step(actions)


@pytest.mark.parametrize(("settings", "message"), [
    (dict(motion="walk"), "motion must be 'grid' or 'turn', got 'walk'"),
    (dict(agent_counter=2), "agent_counter=2 .* needs motion='turn', got 'grid'"),
    (dict(collisions="bounce"), "collisions must be 'block' or 'terminate'"),
    (dict(shelves="fly"), "shelves must be 'crash' or 'block'"),
    (dict(max_cycles=0), "max_cycles must be an integer >= 1, got 0"),
    (dict(max_ticks=True), "max_ticks must be an integer >= 1, got True"),
])
def test_bad_rules_are_named(settings, message):
    with pytest.raises(EnvError, match=message):
        Rules(**settings)


def test_a_finished_world_steps_no_robot():
    world = World("seed", 2, tasks="single", max_cycles=1)
    world.reset(seed=0)
    assert world.step(np.full(2, 4)).truncated.tolist() == [True, True]
    r = world.step(np.full(2, 4))
    assert r.robots.size == 0 and world.live.size == 0 and world.t == 1
