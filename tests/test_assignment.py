"""Task assignment: the greedy and matching assigners against brute force."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from fleet.planners.assignment import Assigner, GreedyAssigner, MatchingAssigner, make_assigner


def _instance(seed: int, n: int, m: int):
    rng = np.random.default_rng(seed)
    return (rng.integers(0, 30, (n, 2)), rng.integers(0, 30, (m, 2)), rng.integers(0, 10, m))


def _cost(robots, tasks, chain, pairs) -> int:
    return int(sum(np.abs(robots[r] - tasks[t]).sum() + chain[t] for r, t in pairs))


def _dense_greedy(robots, tasks, chain):
    """Every pair by cost (ties: robot, then task), best first: written out plainly."""
    pairs = sorted((int(np.abs(robots[r] - tasks[t]).sum() + chain[t]), r, t)
                   for r in range(len(robots)) for t in range(len(tasks)))
    took_r, took_t, out = set(), set(), []
    for _, r, t in pairs:
        if r not in took_r and t not in took_t:
            took_r.add(r)
            took_t.add(t)
            out.append((r, t))
    return out


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize(("n", "m"), [(5, 8), (8, 5), (12, 12)])
def test_greedy_takes_the_least_cost_pairs_first_dense_and_sparse(seed, n, m):
    robots, tasks, chain = _instance(seed, n, m)
    want = _dense_greedy(robots, tasks, chain)
    assert GreedyAssigner().pairs(robots, tasks, chain) == want  # every pair ranked
    assert GreedyAssigner(k=m, dense_pairs=0).pairs(robots, tasks, chain) == want  # k-d tree candidates, all


@pytest.mark.parametrize("seed", range(6))
def test_matching_is_the_least_total_cost_when_every_task_is_a_candidate(seed):
    robots, tasks, chain = _instance(seed, 5, 7)
    got = MatchingAssigner(k=7).pairs(robots, tasks, chain)
    best = min(_cost(robots, tasks, chain, list(zip(range(5), perm, strict=True)))
               for perm in itertools.permutations(range(7), 5))
    assert len(got) == 5 and len({t for _, t in got}) == 5
    assert _cost(robots, tasks, chain, got) == best
    assert best <= _cost(robots, tasks, chain, GreedyAssigner().pairs(robots, tasks, chain))


def test_matching_with_few_candidates_leaves_a_robot_free_rather_than_fail():
    robots = np.array([[0, 0], [0, 1], [0, 2]])
    tasks, chain = np.array([[0, 0], [9, 9]]), np.array([0, 0])
    got = MatchingAssigner(k=1).pairs(robots, tasks, chain)  # all three want task 0
    assert len(got) == 1 and got[0][1] == 0


def test_the_assigners_meet_the_protocol_and_are_named():
    for name in ("greedy", "matching"):
        assert isinstance(make_assigner(name), Assigner)
    with pytest.raises(ValueError, match="assign must be one of greedy, matching"):
        make_assigner("auction")
