"""The repair path of one-shot planning: the soft-constraint search
(``fleet.planners.soft``), the table's ``path_free``, the batched SIPP of
every core, and the plan's array-backed paths, against oracles written here.

* The soft search's cost is checked against networkx Dijkstra on a
  time-expanded graph built here from the map text and the other robots'
  paths, each collision weighted as the module says.
* The robots a path collides with, and whether it collides at all, are
  recounted here from the paths, not from the reservation table.
"""

from __future__ import annotations

import networkx as nx
import numba
import numpy as np
import pytest
from hypothesis import given, settings

from fleet.envs.maps import parse_map
from fleet.planners import soft
from fleet.planners.intervals import IntervalTable, path_free
from fleet.planners.oneshot import PlanPaths, Scheduler, _compact_neighbors
from fleet.planners.routes import RouteTable
from fleet.planners.sipp import FOUND, GROW, NO_BOUND, SippBatchSpace, SippSpace, sipp, sipp_batch
from fleet.planners.validate import validate_paths
from tests.oracle import grid_graph
from tests.test_oneshot import check_plan, joint_optimum, reserved_worlds

PENALTY = 5.0


def _at(p, t):
    return p[min(t, len(p) - 1)]


def collisions(path, others) -> list[int]:
    """The robots ``path`` (parked at its end for ever) meets among ``others``
    (each parked at its end for ever), each once, in the order met."""
    out: list[int] = []
    end = len(path) - 1
    for t in range(end):
        for q, p in enumerate(others):
            if _at(p, t + 1) == path[t + 1] or (
                    path[t] != path[t + 1] and _at(p, t) == path[t + 1] and _at(p, t + 1) == path[t]):
                if q not in out:
                    out.append(q)
    horizon = end + max((len(p) for p in others), default=0) + 1
    for q, p in enumerate(others):
        if any(_at(p, t) == path[end] for t in range(end + 1, horizon)) and q not in out:
            out.append(q)
    return out


def soft_optimum(text: str, others, start, goal, penalty: float, horizon: int) -> float:
    """The least ``arrival + penalty * collisions`` by networkx Dijkstra on a
    time-expanded graph: a step to ``(d, t + 1)`` costs 1, plus ``penalty``
    for a robot at ``d`` then and for one coming the other way; ending at the
    goal at ``t`` costs ``penalty`` for every run of time steps another robot
    spends there after ``t``."""
    g = grid_graph(text)
    tg = nx.DiGraph()
    for t in range(horizon):
        for c in g.nodes:
            for d in [c, *g.neighbors(c)]:
                w = 1.0
                w += penalty * sum(_at(p, t + 1) == d for p in others)
                if d != c:
                    w += penalty * sum(_at(p, t) == d and _at(p, t + 1) == c for p in others)
                tg.add_edge((c, t), (d, t + 1), weight=w)
    for t in range(horizon + 1):
        runs = 0
        for p in others:
            last = len(p) - 1
            inside = [k for k in range(len(p)) if p[k] == goal]
            # runs of the padded path at the goal that end after t (the parked one never ends)
            for k in inside:
                if (k == last or p[k + 1] != goal) and (k > t or k == last):
                    runs += 1
        tg.add_edge((goal, t), "end", weight=penalty * runs)
    return nx.dijkstra_path_length(tg, (start, 0), "end")


def _search(w, res, start, goal, penalty, horizon, weight=None):
    table = RouteTable(w)
    pool, rows = table.rows([w.cell_id(goal)])
    nb, deg = _compact_neighbors(w)
    tie = np.random.default_rng(0).random(w.n_cells)
    weight = np.ones(max(8, 1), dtype=np.float64) if weight is None else weight
    space = soft.SoftSpace(nodes=2)  # tiny: the search has to ask for more room
    while True:
        status, path = soft.soft_path(res.view, nb, deg, w.cell_id(start), w.cell_id(goal), pool, int(rows[0]),
                                      weight, penalty, 1.0, tie, horizon, 1 << 22, space.work)
        if status != soft.GROW:
            return status, path
        space.grow()


@settings(max_examples=120, deadline=None)
@given(reserved_worlds())
def test_the_soft_search_finds_the_cheapest_path_and_names_whom_it_meets(world):
    text, others, start, goal = world
    w = parse_map(text)
    res = IntervalTable(w.n_cells, capacity=4)
    for j, p in enumerate(others):
        res.reserve_path(j, [w.cell_id(c) for c in p], park=True)
    horizon = max((len(p) for p in others), default=1) + w.n_cells + 2  # room to go round every robot parked
    status, path = _search(w, res, start, goal, PENALTY, horizon)
    assert status == soft.FOUND  # collisions are allowed: there is always a path within the horizon
    mine = [w.cell(int(c)) for c in path]
    assert mine[0] == start and mine[-1] == goal
    assert all(b == a or b in grid_graph(text).neighbors(a) for a, b in zip(mine, mine[1:], strict=False))
    met = collisions(mine, others)
    cost = len(mine) - 1 + PENALTY * _weighted_count(mine, others)
    assert cost == pytest.approx(soft_optimum(text, others, start, goal, PENALTY, horizon))
    assert sorted(soft.victims(res.view, np.asarray(path, dtype=np.int32)).tolist()) == sorted(met)
    assert bool(path_free(res.view, np.asarray(path, dtype=np.int32))) == (not met)
    # lift the robots it meets: the path then keeps clear of everybody left
    rest = [p for q, p in enumerate(others) if q not in met]
    span = max([len(mine), *(len(p) for p in rest)])
    validate_paths(w, [mine + [mine[-1]] * (span - len(mine))] + [list(p) + [p[-1]] * (span - len(p)) for p in rest])


def _weighted_count(path, others) -> int:
    """Collisions as ``soft_optimum`` counts them, for one path."""
    n = 0
    end = len(path) - 1
    for t in range(end):
        n += sum(_at(p, t + 1) == path[t + 1] for p in others)
        if path[t] != path[t + 1]:
            n += sum(_at(p, t) == path[t + 1] and _at(p, t + 1) == path[t] for p in others)
    for p in others:
        last = len(p) - 1
        n += sum(1 for k in range(len(p)) if p[k] == path[end] and (k == last or p[k + 1] != path[end])
                 and (k > end or k == last))
    return n


def test_a_robot_hit_before_weighs_more():
    """Two ways round a ring, each through one parked robot: the search goes
    through the one whose weight is lower."""
    text = "...\n.@.\n..."
    w = parse_map(text)
    res = IntervalTable(w.n_cells)
    res.reserve_path(0, [w.cell_id((0, 1))], park=True)  # on the top way
    res.reserve_path(1, [w.cell_id((2, 1))], park=True)  # on the bottom way
    for heavy, way in ((0, (2, 1)), (1, (0, 1))):
        weight = np.ones(2)
        weight[heavy] = 3.0
        status, path = _search(w, res, (1, 0), (1, 2), 100.0, 12, weight)
        assert status == soft.FOUND
        assert way in [w.cell(int(c)) for c in path]
        assert soft.victims(res.view, path).tolist() == [1 - heavy]


def test_the_batched_search_finds_what_one_search_does_on_any_number_of_threads_and_bounds_hold():
    w = parse_map("\n".join(["." * 12] * 8))
    rng = np.random.default_rng(5)
    cells = rng.permutation(w.n_cells)
    starts, goals = cells[:24], cells[24:48]
    res = IntervalTable(w.n_cells)
    nb, deg = _compact_neighbors(w)
    table = RouteTable(w)
    pool, rows = table.rows(goals.tolist())
    tie = rng.random(w.n_cells)
    # the first eight robots planned one by one form the table the rest search against
    space = SippSpace()
    for i in range(8):
        st, p = sipp(res.view, nb, deg, int(starts[i]), int(goals[i]), pool, int(rows[i]), 1.0, tie, 1 << 16,
                     space.work)
        assert st == FOUND
        res.reserve_path(i, p, park=True)
    ids = np.arange(8, 24)
    caps = np.full(len(ids), 1 << 16, dtype=np.int64)
    # every third robot must arrive a step before its fastest arrival, every third at it (bounds)
    fastest = []
    for i in ids:
        st, p = sipp(res.view, nb, deg, int(starts[i]), int(goals[i]), pool, int(rows[i]), 1.0, tie, 1 << 16,
                     space.work)
        assert st == FOUND
        fastest.append(len(p) - 1)
    bounds = np.array([(f - 1, f, NO_BOUND)[b % 3] for b, f in enumerate(fastest)], dtype=np.int64)
    want = []
    for b, i in enumerate(ids):
        st, p = sipp(res.view, nb, deg, int(starts[i]), int(goals[i]), pool, int(rows[i]), 1.0, tie, 1 << 16,
                     space.work, bounds[b])
        assert (st == FOUND) == (b % 3 != 0) and (st != FOUND or len(p) - 1 == fastest[b])
        want.append((st, p.tolist()))
    before = numba.get_num_threads()
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            bs = SippBatchSpace(threads, len(ids), nodes=2)
            while True:
                sipp_batch(res.view, nb, deg, starts[ids], goals[ids], pool, np.asarray(rows)[ids], 1.0, tie, caps,
                           bs.work, bs.paths, bs.lens, bs.status, bounds)
                if (bs.status != GROW).all():
                    break
                bs.grow()
            got = [(int(bs.status[b]), bs.paths[b, : bs.lens[b]].tolist()) for b in range(len(ids))]
            assert got == [(int(s), p) for s, p in want]
    finally:
        numba.set_num_threads(before)


def test_a_robot_parked_across_a_corridor_is_lifted_and_the_plan_is_optimal():
    """Shortest trip first parks robot 0 in the corridor robot 1 must cross
    to its pocket: the repair lifts it, lets 1 through and plans it again."""
    text = "........\n@@@@@.@@"
    w = parse_map(text)
    starts, goals = [(0, 7), (0, 0)], [(0, 5), (1, 5)]
    plan = Scheduler(w, RouteTable(w)).solve(starts, goals)
    assert plan.solved and plan.stats["method"] == "prioritised" and plan.stats["repairs"] >= 1
    assert check_plan(w, text, plan, starts, goals) == plan.sum_of_costs
    assert plan.sum_of_costs == joint_optimum(text, starts, goals) == 6 + 6


def test_plan_paths_read_as_tuples_of_cells_padded_to_the_makespan():
    w = parse_map("....\n....")
    ids = [np.array([w.cell_id(c) for c in p], dtype=np.int32)
           for p in ([(0, 0), (0, 1)], [(1, 3), (1, 2), (1, 1), (1, 0)])]
    paths = PlanPaths.of(ids, 3, w.cells)
    assert len(paths) == 2 and paths.makespan == 3
    assert paths[0] == ((0, 0), (0, 1), (0, 1), (0, 1))
    assert paths[-1] == ((1, 3), (1, 2), (1, 1), (1, 0))
    assert list(paths) == [paths[0], paths[1]] and paths[0:1] == (paths[0],)
    assert paths == [list(paths[0]), list(paths[1])] and paths != [paths[0]]
    assert paths == PlanPaths.of([p.copy() for p in ids], 3, w.cells)
    assert paths.cell_ids(1).tolist() == ids[1].tolist() and paths.cell_ids(1).dtype == np.int32
    with pytest.raises(IndexError, match="robot 2 of 2"):
        paths[2]
    assert validate_paths(w, paths) == 3


def test_one_core_or_two_give_the_same_plan():
    """The batch of searches, not the threads that run it, decides the plan."""
    w = parse_map("\n".join(["." * 16] * 12))
    rng = np.random.default_rng(11)
    cells = rng.permutation(w.n_cells)
    starts = [w.cell(int(c)) for c in cells[:70]]
    goals = [w.cell(int(c)) for c in cells[70:140]]
    before = numba.get_num_threads()
    plans = []
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            plans.append(Scheduler(w, RouteTable(w), seed=4).solve(starts, goals))
    finally:
        numba.set_num_threads(before)
    assert plans[0].solved and plans[0].paths == plans[1].paths
    assert plans[0].sum_of_costs == plans[1].sum_of_costs
