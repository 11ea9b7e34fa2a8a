"""``observation="flat"``: one ``Box`` per robot, the action mask at its end,
for RL libraries. Oracles: PettingZoo's own tests (with no warning at all:
the observation is the array PettingZoo asks for), the ``Dict`` observation of
the same run packed by hand, and SuperSuit's vector environments."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from supersuit import black_death_v3, concat_vec_envs_v1, pettingzoo_env_to_vec_env_v1

from fleet.envs import warehouse_v0
from fleet.envs.errors import EnvError
from fleet.envs.warehouse_v0 import parallel_env

MODES = {
    "grid": {},
    "turn": {"motion": "turn"},
    "ticks": {"motion": "turn", "agent_counter": 3},
}


def _no_warnings(fn, *args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn(*args, **kwargs)
    assert not [str(w.message) for w in caught]


@pytest.mark.parametrize("mode", MODES)
def test_pettingzoo_api_without_a_warning(mode):
    _no_warnings(parallel_api_test, parallel_env(n_robots=6, observation="flat", **MODES[mode]), num_cycles=300)
    _no_warnings(api_test, warehouse_v0.env(n_robots=6, observation="flat", **MODES[mode]), num_cycles=300)
    parallel_seed_test(lambda: parallel_env(n_robots=6, observation="flat", **MODES[mode]))


def packed(obs, info, keys):
    """The Dict observation and the info's mask, laid end to end as the docstring says."""
    return np.concatenate([np.ravel(obs[k]) for k in keys] + [info["action_mask"]]).astype(np.float32)


@pytest.mark.parametrize("mode", MODES)
def test_the_flat_observation_is_the_dict_one_packed_with_the_mask(mode):
    kw = dict(map="seed", n_robots=5, tasks="endpoints", max_cycles=80, **MODES[mode])
    flat, plain = parallel_env(observation="flat", **kw), parallel_env(**kw)
    fo, fi = flat.reset(seed=4)
    do, di = plain.reset(seed=4)
    keys = ["cell", "goal"] + (["heading"] if mode != "grid" else []) + (["counter"] if mode == "ticks" else []) \
        + ["window"]
    assert list(flat.flat_slices) == keys + ["action_mask"]
    rng = np.random.default_rng(1)
    for _ in range(80):
        assert sorted(fo) == sorted(do)
        for a in fo:
            space = flat.observation_space(a)
            assert space.shape == fo[a].shape and space.dtype == np.float32 and space.contains(fo[a])
            np.testing.assert_array_equal(fo[a], packed(do[a], di[a], keys))
            np.testing.assert_array_equal(fo[a][flat.flat_slices["action_mask"]], di[a]["action_mask"])
        if not flat.agents:
            break
        acts = {a: int(rng.integers(flat.n_actions)) for a in flat.agents}
        fo, fr, ft, fu, fi = flat.step(acts)
        do, dr, dt, du, di = plain.step(acts)
        assert (fr, ft, fu) == (dr, dt, du)


def _rollout(venv, steps, seed=0):
    obs, _ = venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    seen = [obs]
    for _ in range(steps):
        # a masked random policy: the mask is the last n_actions entries of each row
        mask = obs[:, -venv.action_space.n:]
        acts = np.array([rng.choice(np.flatnonzero(m)) for m in mask])
        obs, rewards, terms, truncs, _ = venv.step(acts)
        assert obs.shape == seen[0].shape and rewards.shape == (len(obs),)
        seen.append(obs)
    return np.stack(seen)


def test_supersuit_vectorises_the_flat_env_when_no_robot_leaves():
    # shelves="block": a robot that drives into a shelf stays put, so every robot is there every step
    def make():
        return parallel_env(map="seed", n_robots=4, tasks="endpoints", max_cycles=40, shelves="block",
                            observation="flat")
    venv = concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(make()), 2, num_cpus=0, base_class="gymnasium")
    assert venv.num_envs == 8  # 2 copies x 4 robots
    seen = _rollout(venv, 100)  # past two episode ends: the copies reset themselves
    assert seen.shape == (101, 8, make().flat_slices["action_mask"].stop)
    assert (seen[:, :, -5:].sum(axis=2) >= 1).all()  # wait is always allowed


def test_supersuit_needs_black_death_when_robots_crash_into_shelves():
    def make():
        return parallel_env(map="seed", n_robots=4, tasks="endpoints", max_cycles=40, observation="flat")
    random_moves = concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(black_death_v3(make())), 2,
                                         num_cpus=0, base_class="gymnasium")
    obs, _ = random_moves.reset(seed=0)
    rng = np.random.default_rng(0)
    dead = 0
    for _ in range(100):  # unmasked random moves: robots drive into shelves and leave
        obs, *_ = random_moves.step(rng.integers(0, 5, size=random_moves.num_envs))
        dead = max(dead, int((~obs.any(axis=1)).sum()))  # black death: a departed robot's row is zeros
    assert dead > 0
    # Without black_death_v3 SuperSuit refuses the same env once a robot has left.
    bare = pettingzoo_env_to_vec_env_v1(make())
    bare.reset(seed=0)
    with pytest.raises(AssertionError):
        for _ in range(100):
            bare.step(rng.integers(0, 5, size=bare.num_envs))


def test_a_bad_observation_setting_is_named():
    with pytest.raises(EnvError, match=r"^observation must be 'dict' or 'flat', got 'box'$"):
        parallel_env(observation="box")
