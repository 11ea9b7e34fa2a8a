"""The anytime planner: EPIBT over operations, guided by the windowed plans, and windowed LNS.

Oracles: an enumeration of action sequences written here, networkx's
shortest paths on the heading graph (``tests/test_turn.py``), the plan
validator inside ``simulate``, and a conflict check of the whole window
written here from the cells alone.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from fleet.cli import main
from fleet.config import RunConfig
from fleet.envs.dynamics import turn_move
from fleet.envs.maps import parse_map
from fleet.planners.errors import SchedulerError
from fleet.planners.operations import OperationScheduler, operation_table
from fleet.planners.routes import RouteTable
from fleet.setup import prepare
from fleet.sim import simulate
from tests.test_turn import SMALL, assert_lone_trips_are_shortest

LORR = Path(__file__).resolve().parents[2] / "shared" / "lorr"
TR23_RANDOM = LORR / "2023-test" / "random.domain" / "TR23-random.json"

STEP = {0: (-1, 0), 1: (0, 1), 2: (1, 0), 3: (0, -1)}


@pytest.mark.parametrize("depth", [1, 2, 3])
def test_the_operations_are_every_distinct_sequence_of_turn_actions(depth):
    """Each (cells visited step by step, final heading) reachable by some
    sequence of forward / clockwise / counter / wait appears exactly once."""
    dirs, heads, first, count, wait = operation_table("turn", depth)
    for h0 in range(4):
        want = set()
        for seq in itertools.product("FCAW", repeat=depth):
            h, pos, cells = h0, (0, 0), []
            for a in seq:
                if a == "F":
                    pos = (pos[0] + STEP[h][0], pos[1] + STEP[h][1])
                h = (h + 1) % 4 if a == "C" else (h + 3) % 4 if a == "A" else h
                cells.append(pos)
            want.add((tuple(cells), h))
        got = set()
        for o in range(count[h0]):
            pos, cells = (0, 0), []
            for k in range(depth):
                d = dirs[h0, o, k]
                if d >= 0:
                    pos = (pos[0] + STEP[d][0], pos[1] + STEP[d][1])
                cells.append(pos)
            got.add((tuple(cells), int(heads[h0, o, depth - 1])))
        assert got == want and len(got) == count[h0]
        assert (dirs[h0, wait[h0]] < 0).all() and (heads[h0, wait[h0]] == h0).all()


def test_a_lone_turning_robot_takes_the_shortest_trip_with_turns():
    w = parse_map(SMALL)
    assert_lone_trips_are_shortest(w, lambda: OperationScheduler(w, RouteTable(w), motion="turn", step_iterations=5),
                                   seed=7)


def _window_conflicts(plan: np.ndarray) -> list[str]:
    """Vertex and swap conflicts anywhere in ``(robots, depth + 1)`` cell paths."""
    bad = []
    for k in range(1, plan.shape[1]):
        cells, counts = np.unique(plan[:, k], return_counts=True)
        bad += [f"step {k}: two robots on {c}" for c in cells[counts > 1]]
        before = {int(c): i for i, c in enumerate(plan[:, k - 1])}
        for i, (u, v) in enumerate(zip(plan[:, k - 1], plan[:, k], strict=True)):
            j = before.get(int(v))
            if u != v and j is not None and j != i and plan[j, k] == u:
                bad.append(f"step {k}: robots {i} and {j} swap")
    return bad


@pytest.mark.parametrize("rows, threads", [(9, 2), (23, 1), (23, 2)])
def test_the_planned_window_is_free_of_conflicts_and_the_actions_follow_it(rows, threads):
    """A dense fleet (half the cells) on a small map with random goals: at
    every step the whole window's paths are conflict-free, and the world's
    own move rule takes each robot where its plan says. On 24 rows the LNS
    works in two bands at once (two threads): their edges hold too."""
    text = "\n".join(["." * 12] + [".@..@...@@.." if r % 2 else "............" for r in range(rows)]) + "\n"
    w = parse_map(text)
    rng = np.random.default_rng(3)
    n = w.n_cells // 2
    cells = rng.choice(w.n_cells, n, replace=False).astype(np.int64)
    heads = rng.integers(0, 4, n)
    goals = rng.choice(w.n_cells, n)
    s = OperationScheduler(w, RouteTable(w), motion="turn", step_iterations=30, seed=1, threads=threads)
    assert len(s._bands(0)[0]) == (2 if rows == 23 and threads == 2 else 1)
    done = 0
    for _ in range(120):
        s.step(cells, goals, None, heads)
        assert _window_conflicts(s._ops_plan) == []
        nxt, heads, hit = turn_move(w, cells, heads, s.actions, shelves="crash")
        assert not hit.any() and (nxt == s._ops_plan[:, 1]).all()
        cells = nxt
        reached = cells == goals
        done += int(reached.sum())
        goals[reached] = rng.choice(w.n_cells, int(reached.sum()))
    assert done > n, done  # the fleet keeps flowing: more than a task per robot
    assert s.stats["lns_kept"] > 0 and s.stats["lns_saved"] > 0


def _dense(robots: int, steps: int, **kw):
    from fleet.envs.lorr import LoRRTasks, read_problem

    if not TR23_RANDOM.exists():
        pytest.skip(f"{TR23_RANDOM} is absent (the LoRR problems live in ../shared/lorr)")
    p = read_problem(TR23_RANDOM)
    starts = np.random.default_rng(0).choice(p.warehouse.n_cells, robots, replace=False)
    from dataclasses import replace

    p = replace(p, starts=starts, team_size=robots)
    setup = prepare(RunConfig(problem=TR23_RANDOM, steps=steps, **kw))
    return simulate(setup=setup.replace(problem=p, robots=robots, starts=p.start_cells, source=LoRRTasks(p)))


def test_a_dense_turning_fleet_never_collides_and_the_same_seed_gives_the_same_run():
    """400 turning robots on random-32-32-20's 819 cells: the validator
    passes every step (``simulate`` raises otherwise), no collision, no
    stall, and two runs with one seed and a count budget agree exactly."""
    a = _dense(400, 60, step_iterations=40)
    b = _dense(400, 60, step_iterations=40)
    assert a.collisions == 0 and a.deadlocks_broken == 0
    assert a.tasks_completed > 0
    assert a.stats == b.stats
    assert [r["tasks"] for r in a.metrics["robots"]] == [r["tasks"] for r in b.metrics["robots"]]
    assert a.metrics["step_budget"] == {**b.metrics["step_budget"]}
    assert a.metrics["step_budget"]["iterations"] == 40 and len(a.metrics["planner_ms"]) == 60


def test_budgets_are_checked():
    w = parse_map(SMALL)
    for kw, msg in (({"step_budget": 0}, "step_budget must be"), ({"step_iterations": -1}, "step_iterations"),
                    ({"step_iterations": 1.5}, "step_iterations"),
                    ({"step_budget": 1.0, "step_iterations": 3}, "not both"), ({"depth": 9}, "depth must be")):
        with pytest.raises(SchedulerError, match=msg):
            OperationScheduler(w, RouteTable(w), **kw)


def test_fleet_simulate_step_iterations_json(capsys):
    assert main(["simulate", "--robots", "6", "--steps", "30", "--step-iterations", "5", "--record", "none",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    m = out["metrics"]
    assert m["step_budget"]["iterations"] == 5 and m["step_budget"]["seconds"] is None
    assert len(m["planner_ms"]) == 30 and m["ms_per_step_p99"] <= m["ms_per_step_max"]
    assert out["collisions"] == 0


def test_the_lorr_output_records_the_budget_and_every_steps_planning_time(tmp_path, capsys):
    """``--lorr-output`` of an anytime run: the Start-Kit's ``plannerTimes``
    (one per step) and fleet's ``fleetStepBudget`` (the budget that ran)."""
    if not TR23_RANDOM.exists():
        pytest.skip(f"{TR23_RANDOM} is absent (the LoRR problems live in ../shared/lorr)")
    out = tmp_path / "run.json"
    assert main(["simulate", "--problem", str(TR23_RANDOM), "--steps", "12", "--step-iterations", "4", "--record",
                 "none", "--lorr-output", str(out), "--json"]) == 0
    capsys.readouterr()
    data = json.loads(out.read_text())
    assert data["fleetStepBudget"] == {"seconds": None, "iterations": 4, "stepsOver": 0, "stepsOver10pct": 0}
    assert len(data["plannerTimes"]) == 12 and all(t >= 0 for t in data["plannerTimes"])
    assert len(data["actualPaths"][0].split(",")) == 12
    plain = tmp_path / "plain.json"
    assert main(["simulate", "--problem", str(TR23_RANDOM), "--steps", "3", "--record", "none", "--lorr-output",
                 str(plain)]) == 0
    assert "fleetStepBudget" not in json.loads(plain.read_text())  # no budget ran: the Start-Kit's keys only


@pytest.mark.parametrize("argv, msg", [
    (["--step-budget", "0"], "--step-budget must be a number of seconds > 0, got 0.0"),
    (["--step-iterations", "-2"], "--step-iterations must be a whole number >= 0, got -2"),
    (["--step-budget", "0.5", "--step-iterations", "3"], "two budgets for the same planning"),
])
def test_fleet_simulate_bad_budgets(argv, msg, capsys):
    assert main(["simulate", "--record", "none", *argv]) == 2
    err = capsys.readouterr().err
    assert msg in err and "Traceback" not in err


def test_an_operation_that_turns_straight_back_costs_the_flip_cost_more():
    """A robot that turned last step commits to its heading: every operation
    whose first action turns it back to where it faced costs ``epibt.FLIP_COST``
    more, and no other operation's cost changes."""
    from fleet.planners import epibt

    w = parse_map(SMALL)
    s = OperationScheduler(w, RouteTable(w), motion="turn", step_iterations=0)
    cell, goal = w.cell_id((2, 4)), w.cell_id((4, 9))
    s.step([cell], [goal], None, [1])
    dirs, opheads, first, count, wait = s._table
    heads = np.array([1])
    rows = s._turn_rows(np.array([goal]), *s._rows(np.array([goal])))
    cpool, crows, cbig = rows
    path = np.empty(s.depth + 1, dtype=np.int64)
    checked = {True: 0, False: 0}
    for back in (0, 2):  # it faced north (or south) and turned east last step
        for o in range(count[1]):
            if not epibt.trace(0, o, np.array([cell]), heads, s._nbr, dirs, opheads, path):
                continue
            costs = []
            for turned_from in (-1, back):
                guide = np.array([[-1] * (s.depth + 1) + [turned_from]], dtype=np.int64)
                costs.append(epibt.op_cost(0, o, path, np.array([goal]), np.asarray(crows), cpool, cbig, 4, heads,
                                          opheads, dirs, s._op_costs, guide, 10.0))
            flips = opheads[1, o, 0] == back
            assert costs[1] - costs[0] == pytest.approx(epibt.FLIP_COST if flips else 0.0), (back, o)
            checked[bool(flips)] += 1
    assert epibt.FLIP_COST > 0 and checked[True] > 0 and checked[False] > 0


def test_under_a_budget_in_seconds_the_searches_stop_by_their_share_of_it():
    """The windowed searches may take ``_SEARCH_SHARE`` of a step's budget,
    by what a search has cost so far (set here: no clock is read for it
    beyond the step's start, which is now)."""
    import time

    from fleet.planners import operations as ops

    w = parse_map(SMALL)
    timed = OperationScheduler(w, RouteTable(w), motion="turn", step_budget=0.25)
    counted = OperationScheduler(w, RouteTable(w), motion="turn", step_iterations=3)
    for s in (timed, counted):
        s.reset(2)
        s._per_search = 0.01
    cap = int(ops._SEARCH_SHARE * 0.25 / 0.01)
    assert cap - 1 <= timed._search_budget(1000, time.perf_counter()) <= cap
    assert timed._search_budget(5, time.perf_counter()) == 5  # never more than the count allows
    assert timed._search_budget(1000, time.perf_counter() - 10.0) == 1  # past the share: one search still
    assert counted._search_budget(1000, time.perf_counter()) == 1000  # a count budget: as many as before


def test_the_anytime_planner_breaks_a_deadlock_only_where_the_fleet_stands_still():
    """The default planner breaks a deadlock whenever more than half the
    fleet made no progress for the stuck window; the anytime planner only
    where more than half has not moved for half of it, as the scheduler
    counted (a robot at work or at rest is not still)."""
    from fleet.planners.lifelong import LifelongScheduler

    w = parse_map(SMALL)
    s = OperationScheduler(w, RouteTable(w), motion="turn", step_iterations=0, stuck_window=20)
    cells = np.array([w.cell_id((0, c)) for c in range(4)])
    goals = np.array([w.cell_id((4, 9))] * 3 + [-1])  # robot 3 has nothing to do
    s.step(cells, goals, None, [1, 1, 1, 1])
    s._moved_at[:] = 0
    assert not s._deadlocked(9)  # nobody still for 10 steps yet
    s._moved_at[:] = [0, 0, 5, 0]
    assert s._deadlocked(10)  # three of four still for 10 steps
    s._moved_at[:] = [0, 5, 5, 0]
    assert not s._deadlocked(10)  # two of four: not more than half
    assert LifelongScheduler(w, RouteTable(w), motion="turn")._deadlocked(10)  # the default planner: always
    # The scheduler's own count: a robot that moved, or is at rest, is not still.
    s.reset(4)
    s.step(cells, goals, None, [1, 1, 1, 1])
    moved = cells.copy()
    moved[0] = w.cell_id((1, 0))
    s._t = 15
    s.step(moved, goals, None, [1, 1, 1, 1])
    assert s._moved_at.tolist() == [15, 0, 0, 15]
