"""Guidance for flow: the crisscross lanes, and the anytime planner that keeps to them.

Oracles: the map text read here (row and column parities, which cells are
free), the planner's own plan read back cell by cell, and the simulation's
plan validator.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from fleet.config import RunConfig
from fleet.envs.maps import parse_map
from fleet.planners.errors import SchedulerError
from fleet.planners.guidance import DENSE, LANE_COST, crisscross
from fleet.planners.operations import OperationScheduler
from fleet.planners.routes import RouteTable
from fleet.sim import simulate

OPEN = "\n".join(["." * 10] * 5) + "\n"  # 5 rows of 10 free cells
STEP = {0: (-1, 0), 1: (0, 1), 2: (1, 0), 3: (0, -1)}


def test_every_pair_of_opposite_moves_has_one_priced_by_the_parity_of_its_lane():
    text = "..@...\n......\n.@....\n......\n"
    w = parse_map(text)
    lanes = crisscross(w, 2.5).reshape(-1, 4)
    free = {(r, c) for r, line in enumerate(text.splitlines()) for c, ch in enumerate(line) if ch == "."}
    pairs = 0
    for (r, c) in free:
        for d, (dr, dc) in STEP.items():
            if (r + dr, c + dc) not in free:
                continue
            here, there = lanes[w.cell_id((r, c)), d], lanes[w.cell_id((r + dr, c + dc)), (d + 2) % 4]
            assert sorted([here, there]) == [0.0, 2.5], ((r, c), d)
            if d == 1:  # east: free along even rows
                assert here == (0.0 if r % 2 == 0 else 2.5)
            if d == 2:  # south: free along even columns
                assert here == (0.0 if c % 2 == 0 else 2.5)
            pairs += 1
    assert pairs > 20


@pytest.mark.parametrize("cost", [-1, float("nan"), "1", True])
def test_a_bad_lane_cost_is_refused_by_name(cost):
    w = parse_map(OPEN)
    with pytest.raises(SchedulerError, match="lanes"):
        OperationScheduler(w, RouteTable(w), lanes=cost)
    if not isinstance(cost, bool) and isinstance(cost, (int, float)):
        with pytest.raises(ValueError, match="lane's cost"):
            crisscross(w, cost)


@pytest.mark.parametrize("lanes", [0.0, 1.0])
def test_a_robot_against_its_lane_plans_round_it_and_with_none_straight_on(lanes):
    """Row 1 runs west: a robot sent east along it keeps to row 0 or 2 with
    lanes (two steps more, nine against the lane saved), and stays on its
    row without."""
    w = parse_map(OPEN)
    s = OperationScheduler(w, RouteTable(w), lanes=lanes, step_iterations=0, seed=0)
    start, goal = w.cell_id((1, 0)), w.cell_id((1, 9))
    s.step([start], [goal])
    rows = [w.cell(c)[0] for c in [start] + s.plan_of(0)]
    assert w.cell(s.plan_of(0)[-1]) == (1, 9)
    if lanes:
        assert s.lane_cost == lanes and set(rows[2:-2]) <= {0, 2}, rows
    else:
        assert set(rows) == {1}, rows


def test_lanes_are_laid_by_default_only_on_a_dense_floor():
    w = parse_map(OPEN)
    n_dense = int(np.ceil(DENSE * w.n_cells))
    for n, lanes, want in ((n_dense, None, LANE_COST), (n_dense - 1, None, 0.0), (n_dense, 0, 0.0), (3, 2.0, 2.0)):
        s = OperationScheduler(w, RouteTable(w), lanes=lanes, step_iterations=0, motion="turn")
        s.reset(n)
        assert s.lane_cost == want, (n, lanes)


def test_a_dense_turning_fleet_on_lanes_moves_without_collision_and_the_same_way_twice():
    """Half the open map's cells hold robots: the lanes are on by default, the
    simulation's validator finds no collision, robots finish tasks, and the
    same seed gives the same run."""
    w = parse_map(OPEN.replace(".", "e"))  # every cell a pick endpoint
    n = int(np.ceil(DENSE * w.n_cells))
    runs = [simulate(RunConfig(map=w, robots=n, steps=60, tasks="endpoints", motion="turn", step_iterations=20, seed=3,
                               starts="random"))
            for _ in range(2)]
    assert runs[0].collisions == 0 and runs[0].tasks_completed > 0
    assert runs[0].tasks_completed == runs[1].tasks_completed
    assert runs[0].metrics.get("guidance", {}).get("lanes") == LANE_COST


def test_the_command_line_and_a_config_file_set_the_lanes_and_the_json_says_which_ran(capsys, tmp_path):
    from fleet.cli import main

    argv = ["simulate", "--robots", "4", "--steps", "20", "--motion", "turn", "--record", "none", "--json"]
    assert main([*argv, "--step-iterations", "3", "--lanes", "0.5"]) == 0
    assert json.loads(capsys.readouterr().out)["metrics"]["guidance"] == {"lanes": 0.5}
    cfg = tmp_path / "run.toml"
    cfg.write_text("step_iterations = 3\nlanes = 2\n")
    assert main([*argv, "--config", str(cfg)]) == 0
    assert json.loads(capsys.readouterr().out)["metrics"]["guidance"] == {"lanes": 2.0}
    assert main([*argv, "--lanes", "1"]) == 2  # lanes guide the anytime planner only
    err = capsys.readouterr().err
    assert "--lanes guides the anytime planner" in err and "Traceback" not in err
    assert main([*argv, "--step-iterations", "3", "--lanes", "-1"]) == 2
    assert "--lanes must be a cost in steps >= 0, got -1.0" in capsys.readouterr().err
