"""The PettingZoo environment: PettingZoo's own tests, determinism, the collision rules, errors."""

from __future__ import annotations

import functools
import types
import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, render_test

from fleet.envs import warehouse_v0
from fleet.envs.dynamics import WAIT
from fleet.envs.errors import EnvError, MapError
from fleet.envs.maps import load_map
from fleet.envs.warehouse_v0 import parallel_env
from fleet.planners.qlearning import train
from tests.oracle import grid_rows

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3
# PettingZoo suggests Box observations; ours are a documented Dict (cell, goal, window).
DICT_OBS_WARNINGS = ("Observation is not a NumPy array", "Observation space for each agent probably should be")


def _quiet(fn, *args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn(*args, **kwargs)
    other = [str(w.message) for w in caught if not str(w.message).startswith(DICT_OBS_WARNINGS)]
    assert not other, other


# -------------------------------------------------------- PettingZoo's tests
@pytest.mark.parametrize("tasks", ["single", "pickpack", "endpoints"])
def test_pettingzoo_api(tasks):
    _quiet(parallel_api_test, parallel_env(n_robots=6, tasks=tasks), num_cycles=1000)
    _quiet(api_test, warehouse_v0.env(n_robots=6, tasks=tasks), num_cycles=1000)


def test_pettingzoo_api_on_kiva_with_homes(shared_map):
    path = str(shared_map("kiva-33x46.map"))
    _quiet(parallel_api_test, parallel_env(map=path, n_robots=40, tasks="endpoints", starts="homes"), num_cycles=300)
    _quiet(api_test, warehouse_v0.env(map=path, n_robots=40, tasks="endpoints", starts="homes", shelves="block"),
           num_cycles=300)


def test_pettingzoo_seed_render_and_max_cycles():
    parallel_seed_test(lambda: parallel_env(n_robots=5))
    render_test(lambda render_mode=None: warehouse_v0.env(render_mode=render_mode))
    # max_cycles_test expects robots to survive random actions: shelves block them.
    mod = types.SimpleNamespace(
        parallel_env=functools.partial(warehouse_v0.parallel_env, shelves="block"),
        env=functools.partial(warehouse_v0.env, shelves="block"),
    )
    max_cycles_test(mod)


def test_spaces_are_the_same_objects():
    e = parallel_env(n_robots=3)
    assert e.observation_space("robot_1") is e.observation_space("robot_1")
    assert e.action_space("robot_2") is e.action_space("robot_2")
    assert e.possible_agents == ["robot_0", "robot_1", "robot_2"]


# ----------------------------------------------------------- determinism
def _rollout(seed: int, steps: int, action_seed: int = 99):
    e = parallel_env(n_robots=6, tasks="pickpack", shelves="block")
    obs, infos = e.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    trace = [(obs, infos)]
    for _ in range(steps):
        acts = dict(zip(e.agents, rng.integers(0, 5, len(e.agents)).tolist(), strict=True))
        trace.append(e.step(acts))
    return trace


def test_same_seed_same_run_for_300_steps():
    a, b = _rollout(3, 320), _rollout(3, 320)
    assert len(a) == len(b) == 321
    for x, y in zip(a, b, strict=True):
        assert data_equivalence(x, y)
    c = _rollout(4, 320)
    assert not all(data_equivalence(x, y) for x, y in zip(a, c, strict=True))


# -------------------------------------------------------- collision rules
def _one_step(grid: str, starts, actions, **kwargs):
    e = parallel_env(map=_inline(grid), n_robots=len(starts), starts=starts, tasks="endpoints", **kwargs)
    e.reset(seed=0)
    names = list(e.agents)
    obs, rew, term, trunc, info = e.step(dict(zip(names, actions, strict=True)))
    cells = [tuple(int(v) for v in obs[a]["cell"]) for a in names]
    # A robot that happened onto its random endpoint goal earned +100 instead of -1.
    arrived = [info[a]["tasks_completed"] > 0 for a in names]
    rewards = [rew[a] - (101.0 if got else 0.0) for a, got in zip(names, arrived, strict=True)]
    return e, cells, rewards, [info[a]["collided"] for a in names], [term[a] for a in names]


def _inline(grid: str):
    from fleet.envs.maps import parse_map

    return parse_map(grid)


CORRIDOR = "e......e\n"
CASES = [
    # name, grid, starts, actions, cells after, collided
    ("head-on swap", CORRIDOR, [(0, 2), (0, 3)], [RIGHT, LEFT], [(0, 2), (0, 3)], [True, True]),
    ("two into one cell", CORRIDOR, [(0, 2), (0, 4)], [RIGHT, LEFT], [(0, 2), (0, 4)], [True, True]),
    ("into a waiting robot", CORRIDOR, [(0, 2), (0, 3)], [RIGHT, WAIT], [(0, 2), (0, 3)], [True, False]),
    ("following", CORRIDOR, [(0, 2), (0, 3)], [RIGHT, RIGHT], [(0, 3), (0, 4)], [False, False]),
    ("blocked chain", CORRIDOR, [(0, 1), (0, 2), (0, 3), (0, 4)], [RIGHT, RIGHT, RIGHT, WAIT],
     [(0, 1), (0, 2), (0, 3), (0, 4)], [True, True, True, False]),
    ("chain behind a swap", CORRIDOR, [(0, 1), (0, 2), (0, 3)], [RIGHT, RIGHT, LEFT],
     [(0, 1), (0, 2), (0, 3)], [True, True, True]),
    ("rotation around a 2 x 2 block", "ee\nee\n", [(0, 0), (0, 1), (1, 1), (1, 0)], [RIGHT, DOWN, LEFT, UP],
     [(0, 1), (1, 1), (1, 0), (0, 0)], [False, False, False, False]),
    ("rotation around a 6-cycle", "eee\ne@e\neee\n", [(0, 0), (0, 1), (0, 2), (1, 2), (2, 2), (2, 1)],
     [RIGHT, RIGHT, DOWN, DOWN, LEFT, LEFT], [(0, 1), (0, 2), (1, 2), (2, 2), (2, 1), (2, 0)], [False] * 6),
    ("off the edge stays", CORRIDOR, [(0, 0)], [LEFT], [(0, 0)], [False]),
]


@pytest.mark.parametrize("name, grid, starts, actions, after, collided", CASES, ids=[c[0] for c in CASES])
def test_collision_rules(name, grid, starts, actions, after, collided):
    _, cells, rew, hit, term = _one_step(grid, starts, actions, collision_reward=-5.0)
    assert cells == after
    assert hit == collided
    assert rew == [-1.0 - 5.0 if c else -1.0 for c in collided]
    assert not any(term)


def test_collisions_terminate():
    e, cells, rew, hit, term = _one_step(CORRIDOR, [(0, 2), (0, 3), (0, 6)], [RIGHT, LEFT, RIGHT],
                                         collisions="terminate", collision_reward=-5.0)
    assert hit == [True, True, False] and term == [True, True, False] and rew[:2] == [-6.0, -6.0]
    assert e.agents == ["robot_2"]


def test_crash_into_a_shelf_and_block():
    e, cells, rew, hit, term = _one_step("e.@.e\n", [(0, 1), (0, 3)], [RIGHT, WAIT])
    assert cells[0] == (0, 2) and rew == [-100.0, -1.0] and term == [True, False] and hit == [False, False]
    assert e.agents == ["robot_1"]
    # The crashed robot's cell is free again: another robot may enter (0, 1) at once.
    _, cells, rew, hit, term = _one_step("e.@.e\n", [(0, 1), (0, 0)], [RIGHT, RIGHT])
    assert cells == [(0, 2), (0, 1)] and hit == [False, False] and term == [True, False]
    _, cells, rew, hit, term = _one_step("e.@.e\n", [(0, 1)], [RIGHT], shelves="block")
    assert cells == [(0, 1)] and rew == [-1.0] and not term[0] and not hit[0]


def test_single_trip_follows_the_learned_route_to_the_station():
    w = load_map("seed")
    table = train(w, until_optimal=True)
    route = table.route_to((9, 5))
    e = parallel_env(map=w, n_robots=1, starts=[(9, 5)], tasks="single")
    obs, infos = e.reset(seed=0)
    assert infos["robot_0"]["goal"] == (0, 5) and infos["robot_0"]["phase"] == "to_station"
    total = 0.0
    for here, there in zip(route, route[1:], strict=False):
        move = {(-1, 0): UP, (0, 1): RIGHT, (1, 0): DOWN, (0, -1): LEFT}[(there[0] - here[0], there[1] - here[1])]
        obs, rew, term, trunc, infos = e.step({"robot_0": move})
        total += rew["robot_0"]
        assert tuple(obs["robot_0"]["cell"]) == there
    assert total == -(len(route) - 2) + 100.0
    assert term["robot_0"] and infos["robot_0"]["phase"] == "done" and infos["robot_0"]["tasks_completed"] == 1
    assert e.agents == []


def test_pickpack_alternates_endpoint_and_station():
    e = parallel_env(n_robots=1, starts=[(1, 5)], tasks="pickpack")
    _, infos = e.reset(seed=1)
    w = e.warehouse
    goal = infos["robot_0"]["goal"]
    assert infos["robot_0"]["phase"] == "to_pick" and goal in w.endpoints
    table = train(w, [goal], mode="sweep", until_optimal=True)
    route = table.route_to((1, 5), goal)
    for here, there in zip(route, route[1:], strict=False):
        a = {(-1, 0): UP, (0, 1): RIGHT, (1, 0): DOWN, (0, -1): LEFT}[(there[0] - here[0], there[1] - here[1])]
        _, rew, _, _, infos = e.step({"robot_0": a})
    assert rew["robot_0"] == 100.0
    assert infos["robot_0"]["phase"] == "to_station" and infos["robot_0"]["goal"] == (0, 5)


# ----------------------------------------------------- observations, state
def test_observations_match_the_map_text():
    e = parallel_env(n_robots=3, view_radius=2, tasks="endpoints", starts=[(1, 1), (1, 2), (5, 0)])
    obs, infos = e.reset(seed=0)
    rows = grid_rows(e.warehouse.to_text())
    o = obs["robot_0"]
    assert o["cell"].dtype == np.int32 and o["window"].dtype == np.uint8 and o["window"].shape == (4, 5, 5)
    for dr in range(-2, 3):
        for dc in range(-2, 3):
            r, c = 1 + dr, 1 + dc
            outside = not (0 <= r < 11 and 0 <= c < 11)
            assert o["window"][0, dr + 2, dc + 2] == (outside or rows[r][c] == "@")
            assert o["window"][2, dr + 2, dc + 2] == (not outside and rows[r][c] == "P")
    assert o["window"][1].sum() == 1 and o["window"][1, 2, 3] == 1  # robot_1 to the right; not itself
    assert o["window"][3].sum() == 1
    assert obs["robot_2"]["window"][0, 2, 0] == 1  # (5, -2) is outside the map
    mask = infos["robot_2"]["action_mask"]
    assert mask.dtype == np.int8 and mask.tolist() == [0, 1, 0, 0, 1]  # (5, 0): up/down shelves, left off the map
    for a in e.agents:
        assert e.observation_space(a).contains(obs[a])
    s = e.state()
    assert s.shape == (3, 11, 11) and s[1].sum() == 3 and s[1, 5, 0] == 1 and e.state_space.contains(s)


def test_render_modes():
    e = parallel_env(n_robots=2, starts=[(1, 1), (9, 9)], render_mode="ansi")
    e.reset(seed=0)
    text = e.render()
    assert text.splitlines()[1][1] == "0" and text.splitlines()[9][9] == "1" and "@@@@@P@@@@@" in text
    e = parallel_env(n_robots=2, starts=[(1, 1), (9, 9)], render_mode="rgb_array")
    e.reset(seed=0)
    image = e.render()
    px = image.shape[0] // 11
    assert image.shape == (11 * px, 11 * px, 3) and image.dtype == np.uint8
    assert tuple(image[px // 2, px // 2]) == (60, 60, 70)  # (0, 0) is a shelf
    centre = image[px + px // 2, px + px // 2]
    assert tuple(centre) != (245, 245, 245) and tuple(centre) != (250, 236, 180)  # robot_0's colour


# ------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"n_robots": 57}, r"n_robots=57 is more than the 56 free cells of seed"),
        ({"n_robots": 0}, r"n_robots must be an integer >= 1, got 0"),
        ({"tasks": "deliveries"}, r"tasks must be one of single, pickpack, endpoints or a task source, got 'delive"),
        ({"n_robots": 2, "starts": [(1, 1), (2, 2)]}, r"start of robot_1 \(2, 2\) is on a shelf"),
        ({"n_robots": 2, "starts": [(1, 1), (1, 1)]}, r"starts: robot_1 and robot_0 both start on \(1, 1\)"),
        ({"n_robots": 2, "starts": [(1, 1)]}, r"starts lists 1 cells for n_robots=2"),
        ({"starts": "home"}, r"starts must be 'random', 'homes' or a list of \(row, col\), got 'home'"),
        ({"starts": "homes"}, r"starts='homes' but seed has no robot homes \('r' cells\)"),
        ({"collisions": "bounce"}, r"collisions must be 'block' or 'terminate', got 'bounce'"),
        ({"shelves": "fly"}, r"shelves must be 'crash' or 'block', got 'fly'"),
        ({"render_mode": "video"}, r"render_mode must be None or one of"),
    ],
)
def test_bad_arguments(kwargs, message):
    with pytest.raises(EnvError, match=message):
        parallel_env(**kwargs)


def test_bad_actions():
    e = parallel_env(n_robots=2)
    e.reset(seed=0)
    with pytest.raises(EnvError, match=r"robot_1: action 7 is outside Discrete\(5\)"):
        e.step({"robot_0": 0, "robot_1": 7})
    with pytest.raises(EnvError, match=r"robot_0: action 'up' is outside Discrete\(5\)"):
        e.step({"robot_0": "up"})
    with pytest.raises(EnvError, match=r"unknown agent 'robot_9'"):
        e.step({"robot_9": 0})


def test_map_errors_pass_through():
    with pytest.raises(MapError, match=r"no map 'nowhere'"):
        parallel_env(map="nowhere")
    with pytest.raises(MapError, match=r"no packaging station"):
        parallel_env(map=_inline("....\n....\n"), tasks="single").reset(seed=0)
