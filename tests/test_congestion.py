"""Congestion-aware routes: every learned route a weighted shortest path, as networkx Dijkstra says.

The oracles read the map text and use networkx (tests/oracle.py and the
helpers here); they never touch the project's parser, neighbour table or
route follower. Costs are given to the oracles as an (H, W) grid.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from fleet.config import RunConfig
from fleet.envs.errors import FleetError
from fleet.envs.maps import load_map, parse_map, read_map
from fleet.planners.congestion import CongestionLearner, learn_routes
from fleet.planners.qlearning import QTable, train
from fleet.sim import simulate
from tests.oracle import SHELF_LETTERS, bfs_table, greedy_lengths, grid_graph, grid_rows, passable_cells

SEED_TEXT = resources.files("fleet.envs").joinpath("data", "seed.map").read_text()
KIVA_TEXT = (Path(__file__).parent / "scenarios" / "kiva-3x2.map").read_text()
MAPS = {"seed": SEED_TEXT, "kiva-3x2": KIVA_TEXT}


# ------------------------------------------------------------------ oracles
def dijkstra_table(text: str, cost: np.ndarray, goals: list[tuple[int, int]]) -> np.ndarray:
    """(G, cells) least cost from every cell to each goal by networkx Dijkstra,
    entering a cell (r, c) costing ``cost[r, c]``; cells in row-major order."""
    d = nx.DiGraph()
    for u, v in grid_graph(text).edges:
        d.add_edge(u, v, weight=float(cost[v]))
        d.add_edge(v, u, weight=float(cost[u]))
    back = d.reverse(copy=False)  # distances *to* the goal
    cells = passable_cells(text)
    out = np.full((len(goals), len(cells)), np.nan)
    for i, goal in enumerate(goals):
        dist = nx.single_source_dijkstra_path_length(back, tuple(goal), weight="weight")
        out[i] = [dist.get(c, np.nan) for c in cells]
    return out


def greedy_route(text: str, q: np.ndarray, goal_index: int, goal: tuple[int, int],
                 start: tuple[int, int]) -> list[tuple[int, int]] | None:
    """The greedy route (argmax of q) from ``start`` to ``goal``, moves computed
    here from the text; ``None`` if it crashes, leaves the map or loops."""
    rows = grid_rows(text)
    pos = {c: i for i, c in enumerate(passable_cells(text))}
    path, cur = [tuple(start)], tuple(start)
    while cur != tuple(goal):
        a = int(q[goal_index, pos[cur]].argmax())
        r, c = cur[0] + (-1, 0, 1, 0)[a], cur[1] + (0, 1, 0, -1)[a]
        if not (0 <= r < len(rows) and 0 <= c < len(rows[0])) or rows[r][c] in SHELF_LETTERS:
            return None
        cur = (r, c)
        if cur in path:
            return None
        path.append(cur)
    return path


def route_cost(path: list[tuple[int, int]], cost: np.ndarray) -> float:
    return float(sum(cost[c] for c in path[1:]))


def assert_weighted_shortest(text: str, table: QTable, cost: np.ndarray, goals_checked: int | None = None) -> None:
    """Every greedy route (followed by the oracle) arrives without a loop and
    costs what Dijkstra says, as does the table's value of its start; the
    table's own ``steps`` are the route lengths."""
    goals = list(table.goals)
    lengths = greedy_lengths(text, table.q, goals)
    assert (lengths >= 0).all(), "a greedy route crashes or loops"
    assert (table.steps == lengths).all()
    cells = passable_cells(text)
    picked = range(len(goals)) if goals_checked is None else np.linspace(0, len(goals) - 1, goals_checked).astype(int)
    picked = sorted({int(gi) for gi in picked})
    best = dijkstra_table(text, cost, [goals[gi] for gi in picked])
    for row, gi in enumerate(picked):
        values = -table.q[gi].max(axis=1)  # q holds negated costs-to-go
        values[cells.index(goals[gi])] = 0.0
        assert np.allclose(values, best[row], rtol=1e-5, atol=1e-4)
        for ci, cell in enumerate(cells):
            path = greedy_route(text, table.q, gi, goals[gi], cell)
            assert path is not None and len(path) - 1 == lengths[gi, ci]
            assert route_cost(path, cost) == pytest.approx(best[row, ci], rel=1e-5, abs=1e-4), (
                f"route from {cell} to {goals[gi]} costs {route_cost(path, cost)}, Dijkstra says {best[row, ci]}")


def waits_grid(text: str, cells: dict[tuple[int, int], int]) -> np.ndarray:
    rows = grid_rows(text)
    out = np.zeros((len(rows), len(rows[0])), dtype=np.int64)
    for c, n in cells.items():
        out[c] = n
    return out


# ---------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def plain() -> dict[str, QTable]:
    return {name: train(parse_map(text, name=name), "endpoints", mode="sweep", until_optimal=True)
            for name, text in MAPS.items()}


# ------------------------------------------------------------------- tests
@pytest.mark.parametrize("name", sorted(MAPS))
def test_with_no_waits_every_route_is_as_short_as_bfs(plain, name):
    text = MAPS[name]
    learner = CongestionLearner(plain[name], alpha=8.0, period=10)
    table = learner(10, waits_grid(text, {}))
    goals = list(table.goals)
    bfs = bfs_table(text, goals)
    assert (greedy_lengths(text, table.q, goals) == bfs).all()
    assert (table.steps == bfs).all() and table.stats["optimal"]
    assert table.goals == plain[name].goals and table.warehouse.content_hash == plain[name].warehouse.content_hash


@pytest.mark.parametrize("name", sorted(MAPS))
@pytest.mark.parametrize("seed", [0, 1])
def test_routes_are_weighted_shortest_paths(plain, name, seed):
    text = MAPS[name]
    rng = np.random.default_rng(seed)
    shape = (len(grid_rows(text)), len(grid_rows(text)[0]))
    cost = 1.0 + 6.0 * rng.random(shape) ** 4  # mostly cheap, a few hot cells
    table = learn_routes(plain[name], cost)
    assert table.hyper.discount == 1.0 and table.stats["converged"]
    assert_weighted_shortest(text, table, cost, goals_checked=12)


def test_warm_start_from_a_congestion_table_gives_the_same_costs(plain):
    text = KIVA_TEXT
    shape = (len(grid_rows(text)), len(grid_rows(text)[0]))
    rng = np.random.default_rng(5)
    first = 1.0 + 4.0 * rng.random(shape) ** 3
    second = 1.0 + 4.0 * rng.random(shape) ** 3  # some cells cheaper, some dearer: warm values off both ways
    warm = learn_routes(plain["kiva-3x2"], second, init=learn_routes(plain["kiva-3x2"], first))
    cold = learn_routes(plain["kiva-3x2"], second)
    assert np.allclose(warm.q.max(axis=2), cold.q.max(axis=2), rtol=1e-5)
    assert_weighted_shortest(text, warm, second, goals_checked=8)


@pytest.mark.parametrize("kind", ["integer ties", "huge spread", "slow learning rate"])
def test_routes_never_loop(plain, kind):
    text = KIVA_TEXT
    shape = (len(grid_rows(text)), len(grid_rows(text)[0]))
    rng = np.random.default_rng(3)
    kw = {}
    if kind == "integer ties":
        cost = rng.integers(1, 3, shape).astype(float)  # many equally cheap routes
    elif kind == "huge spread":
        cost = np.where(rng.random(shape) < 0.2, 500.0, 1.0)
    else:
        cost = 1.0 + 3.0 * rng.random(shape)
        kw = {"learning_rate": 0.5, "tol": 1e-4}
    table = learn_routes(plain["kiva-3x2"], cost, **kw)
    goals = list(table.goals)
    assert (table.steps >= 0).all()
    assert (greedy_lengths(text, table.q, goals) >= 0).all()
    for cell in passable_cells(text)[::17]:
        assert table.route_to(cell, goals[0])[-1] == goals[0]


@pytest.mark.parametrize(("hot", "other"), [((4, 3), (4, 7)), ((4, 7), (4, 3))])
def test_a_hot_cell_moves_routes_to_an_equally_short_parallel_aisle(plain, hot, other):
    text = SEED_TEXT  # from (5, 5) to (3, 5) through column 3 or column 7, 6 steps either way
    start, goal = (5, 5), (3, 5)
    bfs = bfs_table(text, [goal])[0][passable_cells(text).index(start)]
    learner = CongestionLearner(plain["seed"], alpha=4.0, period=10)
    table = learner(10, waits_grid(text, {hot: 8}))
    path = greedy_route(text, table.q, table.goals.index(goal), goal, start)
    assert path is not None and len(path) - 1 == bfs == 6
    assert hot not in path and other in path


@pytest.mark.parametrize(("alpha", "detour"), [(1.0, False), (4.0, True)])
def test_a_hot_crossing_is_worth_a_slightly_longer_aisle_only_when_hot_enough(plain, alpha, detour):
    text = KIVA_TEXT  # from (3, 3) to (9, 3): the shelf row 6 is crossed in column 0 or, 2 steps longer, 7
    start, goal, hot = (3, 3), (9, 3), (6, 0)
    bfs = bfs_table(text, [goal])[0][passable_cells(text).index(start)]
    learner = CongestionLearner(plain["kiva-3x2"], alpha=alpha, period=50)
    table = learner(50, waits_grid(text, {hot: 45}))  # a robot waiting there 90 % of the time
    path = greedy_route(text, table.q, table.goals.index(goal), goal, start)
    assert path is not None
    if detour:  # 1 + 4 * 0.9 = 4.6 for the crossing: 3.6 more than the 2 extra steps cost
        assert hot not in path and (6, 7) in path and len(path) - 1 == bfs + 2
    else:  # 1.9: not worth 2 more steps
        assert hot in path and len(path) - 1 == bfs


def test_the_learner_relearns_every_period_and_forgets(plain):
    text = SEED_TEXT
    base = plain["seed"]
    learner = CongestionLearner(base, alpha=2.0, period=10, memory=0.25)
    waits = waits_grid(text, {(4, 3): 5})
    assert all(learner(t, waits) is None for t in range(1, 10))
    first = learner(10, waits)
    assert isinstance(first, QTable) and learner.table is first and first is not base
    cid = base.warehouse.cell_id((4, 3))
    assert learner.rho[cid] == pytest.approx(0.5) and learner.costs()[cid] == pytest.approx(2.0)
    assert learner(15, waits) is None
    second = learner(20, waits)  # nothing more waited there: the estimate decays
    assert learner.rho[cid] == pytest.approx(0.25 * 0.5) and second is not first
    assert [h.step for h in learner.history] == [10, 20] and all(h.accepted for h in learner.history)
    assert learner(10, waits_grid(text, {})) is not None  # a new run: started afresh
    assert learner.rho[cid] == 0.0 and len(learner.history) == 1


def test_simulate_with_the_learner_is_collision_free(plain):
    learner = CongestionLearner(plain["seed"], alpha=8.0, period=20)
    result = simulate(RunConfig(map="seed", robots=4, steps=60, tasks="endpoints", starts="random",
                                seed=1), table=plain["seed"], retable=learner)
    assert result.collisions == 0 and result.steps == 60
    assert len(learner.history) == 3 and all(h.accepted for h in learner.history)


def test_bad_input_is_named(plain):
    base = plain["seed"]
    with pytest.raises(FleetError, match=r"waits must have the map's shape \(11, 11\), got \(3, 3\)"):
        CongestionLearner(base, period=5)(5, np.zeros((3, 3), dtype=np.int64))
    with pytest.raises(FleetError, match=r"at least 1 .* got 0.5 at \(0, 5\)"):
        learn_routes(base, np.full(base.warehouse.shape, 0.5))
    with pytest.raises(FleetError, match="alpha must be"):
        CongestionLearner(base, alpha=-1.0)
    with pytest.raises(FleetError, match="period must be at least 1"):
        CongestionLearner(base, period=0)
    with pytest.raises(FleetError, match=r"memory must be in \[0, 1\)"):
        CongestionLearner(base, memory=1.0)
    other = train(load_map("seed"), mode="sweep", until_optimal=True)  # the station only: other goals
    with pytest.raises(FleetError, match="another map or other goals"):
        learn_routes(base, np.ones(base.warehouse.n_cells), init=other)


def test_kiva_33x46_routes_are_weighted_shortest_paths(shared_map):
    from fleet.sim import goal_table

    path = shared_map("kiva-33x46.map")
    text = path.read_text()
    w = read_map(path)
    rng = np.random.default_rng(0)
    waits = (rng.random(w.shape) ** 8 * 300).astype(np.int64)  # a few hot cells, as in a busy run
    learner = CongestionLearner(goal_table(w, "endpoints", dense=True), alpha=16.0, period=1000)
    table = learner(1000, waits)
    cost = 1.0 + 16.0 * waits / 1000.0
    assert (table.steps >= 0).all() and learner.history[-1].longer > 0
    assert_weighted_shortest(text, table, cost, goals_checked=3)
