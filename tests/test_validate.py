"""The plan validator against hand-made plans: one case per rule, messages pinned.

Every plan here is written out by hand on a tiny inline map, so the expected
verdict (and makespan) is read off the plan itself, not computed by project code.
"""

from __future__ import annotations

import numpy as np
import pytest

from fleet.envs.maps import parse_map
from fleet.planners.validate import PlanError, validate_paths

# (0, 1) is a shelf; everything else is aisle.
MAP = parse_map(
    """
.@..
....
....
"""
)


# ------------------------------------------------------------ valid plans
@pytest.mark.parametrize(
    "paths, makespan",
    [
        ([[(1, 0)]], 0),  # one robot, never moves
        ([[(1, 0), (1, 1), (1, 2), (1, 3)]], 3),
        ([[(1, 0), (1, 0), (1, 0)]], 2),  # waits count as steps
        # two robots, disjoint rows, different lengths: the makespan is the longest path's last step
        ([[(2, 0), (2, 1)], [(0, 0), (1, 0), (1, 1), (1, 2), (0, 2)]], 4),
        # following: robot 1 enters the cell robot 0 leaves at the same step
        ([[(1, 1), (1, 2), (1, 3)], [(1, 0), (1, 1), (1, 2)]], 2),
        # a rotation of four robots around the 2 x 2 block (1..2, 2..3): no swap, allowed
        ([[(1, 2), (1, 3)], [(1, 3), (2, 3)], [(2, 3), (2, 2)], [(2, 2), (1, 2)]], 1),
        # robot 0 arrives at (1, 1) after robot 1 has left it for good
        ([[(1, 0), (1, 0), (1, 0), (1, 1)], [(1, 1), (1, 2)]], 3),
    ],
)
def test_valid_plan_returns_its_makespan(paths, makespan):
    assert validate_paths(MAP, paths) == makespan


def test_a_shorter_path_stays_at_its_last_cell():
    # Robot 0 stops at (1, 2) at t=1. Robot 1 later walks along row 1 towards
    # (1, 2): entering it at t=3 is a conflict with the parked robot 0 ...
    parked = [(1, 1), (1, 2)]
    with pytest.raises(PlanError, match=r"^robots 0 and 1 are both at \(1, 2\) at t=3$"):
        validate_paths(MAP, [parked, [(2, 0), (1, 0), (1, 1), (1, 2)]])
    # ... while stopping one cell short of it is fine, and the makespan is robot 1's.
    assert validate_paths(MAP, [parked, [(2, 0), (1, 0), (1, 1)]]) == 2
    # The same holds with a wait written out: the parked cell is still occupied.
    with pytest.raises(PlanError, match=r"^robots 0 and 1 are both at \(1, 2\) at t=3$"):
        validate_paths(MAP, [[(1, 1), (1, 2), (1, 2), (1, 2)], [(2, 0), (1, 0), (1, 1), (1, 2)]])


# ------------------------------------------------------------ broken rules
@pytest.mark.parametrize(
    "paths, message",
    [
        # a jump of two cells in one step
        ([[(1, 0), (1, 2)]], r"^robot 0 jumps from \(1, 0\) to \(1, 2\) between t=0 and t=1$"),
        # a diagonal move is a jump too (Manhattan distance 2)
        ([[(1, 0), (1, 1), (2, 2)]], r"^robot 0 jumps from \(1, 1\) to \(2, 2\) between t=1 and t=2$"),
        # off the map on each side
        ([[(0, 0), (-1, 0)]], r"^robot 0 is off the map at t=1: \(-1, 0\)$"),
        ([[(2, 3), (2, 4)]], r"^robot 0 is off the map at t=1: \(2, 4\)$"),
        ([[(2, 0), (3, 0)]], r"^robot 0 is off the map at t=1: \(3, 0\)$"),
        ([[(1, 0)], [(0, -1)]], r"^robot 1 is off the map at t=0: \(0, -1\)$"),
        # into the shelf, and starting on it
        ([[(1, 1), (0, 1)]], r"^robot 0 is on a shelf at t=1: \(0, 1\)$"),
        ([[(2, 2)], [(0, 1), (1, 1)]], r"^robot 1 is on a shelf at t=0: \(0, 1\)$"),
        # vertex conflicts: two robots enter one cell; two robots start on one cell
        ([[(1, 0), (1, 1)], [(1, 2), (1, 1)]], r"^robots 0 and 1 are both at \(1, 1\) at t=1$"),
        ([[(2, 2)], [(2, 2), (2, 3)]], r"^robots 0 and 1 are both at \(2, 2\) at t=0$"),
        # a robot that arrived early and is parked, and another passing its cell later
        (
            [[(2, 1), (2, 2)], [(0, 2), (0, 3), (1, 3), (2, 3), (2, 2), (2, 1)]],
            r"^robots 0 and 1 are both at \(2, 2\) at t=4$",
        ),
        # the same with the passer listed first: robots are named in index order
        (
            [[(0, 2), (0, 3), (1, 3), (2, 3), (2, 2), (2, 1)], [(2, 1), (2, 2)]],
            r"^robots 0 and 1 are both at \(2, 2\) at t=4$",
        ),
        # swaps (head-on exchange of cells): at the first step, and after some waiting
        (
            [[(1, 0), (1, 1)], [(1, 1), (1, 0)]],
            r"^robots 0 and 1 swap cells \(1, 0\) and \(1, 1\) between t=0 and t=1$",
        ),
        (
            [[(2, 0), (2, 0), (2, 1), (2, 2)], [(2, 3), (2, 2), (2, 2), (2, 1)]],
            r"^robots 0 and 1 swap cells \(2, 1\) and \(2, 2\) between t=2 and t=3$",
        ),
        # robots 1 and 2 swap, robot 0 is uninvolved
        (
            [[(0, 0)], [(2, 0), (2, 1)], [(2, 1), (2, 0)]],
            r"^robots 1 and 2 swap cells \(2, 0\) and \(2, 1\) between t=0 and t=1$",
        ),
        # an empty path
        ([[(1, 0)], []], r"^robot 1 has an empty path$"),
    ],
)
def test_broken_rule(paths, message):
    with pytest.raises(PlanError, match=message):
        validate_paths(MAP, paths)


@pytest.mark.parametrize(
    "paths, message",
    [
        ([[(1, 0), (1, 2)]], r"^alpha jumps from \(1, 0\) to \(1, 2\) between t=0 and t=1$"),
        ([[(1, 0)], [(0, 1)]], r"^beta is on a shelf at t=0: \(0, 1\)$"),
        ([[(1, 0)], [(1, 0), (5, 5)]], r"^beta is off the map at t=1: \(5, 5\)$"),
        ([[(1, 0), (1, 1)], [(1, 2), (1, 1)]], r"^alpha and beta are both at \(1, 1\) at t=1$"),
        (
            [[(1, 0), (1, 1)], [(1, 1), (1, 0)]],
            r"^alpha and beta swap cells \(1, 0\) and \(1, 1\) between t=0 and t=1$",
        ),
        ([[(1, 0)], []], r"^beta has an empty path$"),
    ],
)
def test_names_appear_in_messages(paths, message):
    with pytest.raises(PlanError, match=message):
        validate_paths(MAP, paths, names=["alpha", "beta"])


def test_cells_may_be_lists_or_numpy_values():
    paths = [[np.array([1, 0]), [1, 1], (np.int64(1), np.int32(2))]]
    assert validate_paths(MAP, paths) == 2
    with pytest.raises(PlanError, match=r"^robot 0 is on a shelf at t=1: \(0, 1\)$"):
        validate_paths(MAP, [[np.array([1, 1]), np.array([0, 1])]])


# ------------------------------------------- the vectorised checks, step by step
def _first_error(paths):
    """The rules applied one robot, then one step, at a time, in plain Python: the
    message validate_paths must give (None for a valid plan)."""
    rows = ["....", "....", "...."]  # MAP's text, (0, 1) the shelf
    rows[0] = ".@.."
    for i, p in enumerate(paths):
        for t, (r, c) in enumerate(p):
            if not (0 <= r < 3 and 0 <= c < 4):
                return f"robot {i} is off the map at t={t}: {(r, c)}"
            if rows[r][c] == "@":
                return f"robot {i} is on a shelf at t={t}: {(r, c)}"
            if t and abs(r - p[t - 1][0]) + abs(c - p[t - 1][1]) > 1:
                return f"robot {i} jumps from {p[t - 1]} to {(r, c)} between t={t - 1} and t={t}"
    horizon = max(len(p) for p in paths)
    for t in range(horizon):
        now = [p[min(t, len(p) - 1)] for p in paths]
        for i in range(len(now)):
            for j in range(i):
                if now[i] == now[j]:
                    return f"robots {j} and {i} are both at {now[i]} at t={t}"
        if t:
            was = [p[min(t - 1, len(p) - 1)] for p in paths]
            for i in range(len(now)):
                for j in range(i + 1, len(now)):
                    if was[i] != now[i] and was[i] == now[j] and was[j] == now[i]:
                        return f"robots {i} and {j} swap cells {was[i]} and {now[i]} between t={t - 1} and t={t}"
    return None


def _random_plan(rng: np.random.Generator, seed: int) -> list[list[tuple[int, int]]]:
    """A few robots walking at random, mostly on the map (sometimes off it, on the shelf or jumping)."""
    paths = []
    for _ in range(int(rng.integers(1, 5))):
        r, c = int(rng.integers(0, 3)), int(rng.integers(0, 4))
        path = [(r, c)]
        for _ in range(int(rng.integers(0, 8))):
            moves = [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)]
            if rng.random() < 0.9:  # mostly moves that stay on the map and off the shelf
                moves = [(dr, dc) for dr, dc in moves
                         if 0 <= r + dr < 3 and 0 <= c + dc < 4 and (r + dr, c + dc) != (0, 1)]
            elif seed % 7 == 0:
                moves.append((0, 2))  # a jump
            dr, dc = moves[int(rng.integers(0, len(moves)))]
            r, c = r + dr, c + dc
            path.append((r, c))
        paths.append(path)
    return paths


@pytest.mark.parametrize("seed", range(300))
def test_random_plans_agree_with_the_plain_rules(seed):
    paths = _random_plan(np.random.default_rng(seed), seed)
    want = _first_error(paths)
    if want is None:
        assert validate_paths(MAP, paths) == max(len(p) for p in paths) - 1
    else:
        with pytest.raises(PlanError) as err:
            validate_paths(MAP, paths)
        assert str(err.value) == want


def _first_error_by_step(paths):
    """The plain rules step by step (StepValidator's order): at each step, each
    robot's own rules, then two robots in one cell, then swaps."""
    horizon = max(len(p) for p in paths)
    full = [list(p) + [p[-1]] * (horizon - len(p)) for p in paths]
    for t in range(horizon):
        for i, p in enumerate(full):
            r, c = p[t]
            if not (0 <= r < 3 and 0 <= c < 4):
                return f"robot {i} is off the map at t={t}: {(r, c)}"
            if (r, c) == (0, 1):
                return f"robot {i} is on a shelf at t={t}: {(r, c)}"
            if t and abs(r - p[t - 1][0]) + abs(c - p[t - 1][1]) > 1:
                return f"robot {i} jumps from {p[t - 1]} to {(r, c)} between t={t - 1} and t={t}"
        one_step = _first_error([[p[max(t - 1, 0)], p[t]] if t else [p[0]] for p in full])
        if one_step is not None:
            return one_step.replace("t=0 and t=1", f"t={t - 1} and t={t}").replace(" at t=1", f" at t={t}")
    return None


@pytest.mark.parametrize("seed", range(300))
def test_the_step_validator_agrees_with_the_plain_rules(seed):
    from fleet.planners.validate import StepValidator

    paths = _random_plan(np.random.default_rng(seed), seed)
    want = _first_error_by_step(paths)
    horizon = max(len(p) for p in paths)
    v = StepValidator(MAP)
    try:
        for t in range(horizon):
            v.check(t, [p[min(t, len(p) - 1)] for p in paths])
        got = None
    except PlanError as exc:
        got = str(exc)
    assert got == want
