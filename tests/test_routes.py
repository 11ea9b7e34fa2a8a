"""The on-demand route table (planners/routes.py) against networkx BFS on the map text."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fleet.envs.generate import kiva_text
from fleet.envs.maps import load_map, parse_map, read_map
from fleet.planners import sweeping
from fleet.planners.qlearning import QTableError, RouteError, train
from fleet.planners.qtable import transitions
from fleet.planners.routes import RouteMemoryError, RouteTable, load_table, parse_memory
from tests.oracle import bfs_table, greedy_lengths, passable_cells


def _check_goals(text: str, w, table: RouteTable, goals: list[tuple[int, int]]) -> None:
    """Every learned route length equals networkx's BFS distance (unreachable where BFS has no path),
    and the recovered Q's greedy routes, followed on moves computed from the text, are that long."""
    bfs = bfs_table(text, goals)
    ids = [w.cell_id(g) for g in goals]
    pool, rows = table.rows(ids)
    got = pool[rows].astype(np.int64)
    got[got == table.unreachable] = -1
    assert np.array_equal(got, bfs)
    q = np.stack([table.q(g) for g in ids])
    q = np.where(np.isfinite(q), q, -1e18)
    walked = greedy_lengths(text, q, goals)
    assert np.array_equal(walked, bfs)


def test_seed_routes_are_bfs_shortest_and_the_tutorials_example():
    w = load_map("seed")
    text = w.to_text()
    table = RouteTable(w)
    assert table.route_to((3, 9), (0, 5)) == [(3, 9), (2, 9), (1, 9), (1, 8), (1, 7), (1, 6), (1, 5), (0, 5)]
    assert table.route_from((0, 5), (3, 9))[0] == (0, 5)
    _check_goals(text, w, table, [tuple(map(int, w.cells[i])) for i in range(w.n_cells)])  # every cell a goal


def test_closed_off_pockets_are_unreachable_not_an_error():
    text = "....@...\n.@@.@@@.\n.@@.@.@.\n.@@.@@@.\n........\n"  # (2, 5) walled in; the rest connected
    w = parse_map(text)
    table = RouteTable(w)
    goals = [(0, 0), (4, 7), (2, 5)]
    _check_goals(text, w, table, goals)
    with pytest.raises(RouteError, match=r"\(0, 0\) cannot reach the goal \(2, 5\): they are in separate parts"):
        table.route_to((0, 0), (2, 5))


@pytest.mark.parametrize("name", ["kiva-33x46.map", "warehouse-10-20-10-2-1.map", "den312d.map",
                                  "random-32-32-10.map"])
def test_benchmark_maps_sampled_goals(shared_map, name):
    path = shared_map(name)
    text = path.read_text()
    w = read_map(path)
    rng = np.random.default_rng(7)
    goals = [tuple(map(int, w.cells[i])) for i in rng.choice(w.n_cells, 12, replace=False)]
    _check_goals(text, w, RouteTable(w), goals)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(2, 9), st.integers(2, 9), st.integers(0, 2**31 - 1))
def test_random_layouts_with_walls_and_pockets(h, wd, seed):
    rng = np.random.default_rng(seed)
    grid = np.where(rng.random((h, wd)) < 0.3, "@", ".")
    if (grid != "@").sum() < 2:
        grid[0, 0] = grid[-1, -1] = "."
    text = "\n".join("".join(r) for r in grid) + "\n"
    w = parse_map(text)
    cells = passable_cells(text)
    goals = [cells[int(i)] for i in rng.choice(len(cells), min(4, len(cells)), replace=False)]
    _check_goals(text, w, RouteTable(w), goals)


def test_the_tables_agree_with_the_dense_q_table():
    text = kiva_text(blocks=(2, 2), shelf=(1, 4), aisle=1, border=1, stations={"left": 1}, homes=[],
                     endpoints=True)
    w = parse_map(text)
    dense = train(w, "endpoints", mode="sweep", until_optimal=True)
    lazy = RouteTable(w)
    pool_d, rows_d = dense.rows(dense.goal_ids)
    pool_l, rows_l = lazy.rows(dense.goal_ids)
    assert np.array_equal(pool_d[rows_d].astype(np.int64), pool_l[rows_l].astype(np.int64))


def test_lru_eviction_under_the_memory_cap():
    w = load_map("seed")
    table = RouteTable(w, memory=3 * w.n_cells * 2)  # room for three goals' routes
    assert table.max_slots == 3
    ids = [int(i) for i in w.endpoint_ids[:5]]
    for g in ids[:3]:
        table.rows([g])
    table.rows([ids[0]])  # ids[0] is now the most recently used
    table.rows([ids[3]])  # evicts ids[1], the least recently used
    assert table.stats["evicted"] == 1 and table.held == 3
    assert set(table.goal_ids.tolist()) == {ids[0], ids[2], ids[3]}
    # An evicted goal is learned again, the same.
    before = RouteTable(w).cost(ids[1]).copy()
    assert np.array_equal(table.cost(ids[1]), before) and table.stats["learned"] == 5
    # A batch that cannot fit is refused with the figures.
    with pytest.raises(RouteMemoryError, match=r"routes to 4 goals are needed at once.*holds 3.*--route-memory"):
        table.rows(ids[:4])
    with pytest.raises(RouteMemoryError, match="cannot hold one goal's routes"):
        RouteTable(w, memory=10)


def test_the_pool_grows_without_moving_what_it_holds():
    w = parse_map(("." * 40 + "\n") * 4)
    table = RouteTable(w)
    first = table.cost(0).copy()
    table.learn(np.arange(1, 60))  # several doublings of the pool
    assert np.array_equal(table.cost(0), first) and table.stats["learned"] == 60


def test_the_certificate_can_fail():
    w = parse_map("....\n.@@.\n....\n")
    nxt = np.ascontiguousarray(transitions(w), dtype=np.int32)
    indptr, pred = sweeping.predecessors(nxt)
    value = np.empty(w.n_cells, dtype=np.int64)
    queue = np.empty(w.n_cells, dtype=np.int32)
    length = np.empty(w.n_cells, dtype=np.int64)
    mark = np.empty(w.n_cells, dtype=np.uint8)
    goal = np.array([0])
    sweeping.sweep(indptr, pred, goal, value, queue)
    assert sweeping.certify_slice(nxt, goal, value, length, mark)
    far = w.cell_id((2, 3))
    value[far] = 5  # a value that makes the greedy route from a neighbour go the long way
    assert not sweeping.certify_slice(nxt, goal, value, length, mark)
    value[:] = -(1 << 40)  # an unfinished sweep: only the goal's value known
    value[0] = 0
    assert not sweeping.certify_slice(nxt, goal, value, length, mark)


def test_big_maps_store_wider_lengths():
    w = parse_map(("." * 256 + "\n") * 256)
    table = RouteTable(w)
    assert table.dtype == np.uint32 and table.unreachable == 2**32 - 1
    assert int(table.cost(0)[w.cell_id((255, 255))]) == 510


def test_save_and_load(tmp_path):
    w = load_map("seed")
    table = RouteTable(w, goals=[(0, 5), (5, 0)])
    table.learn()
    path = tmp_path / "r.npz"
    table.save(path)
    back = load_table(path, w)
    assert isinstance(back, RouteTable) and back.goals == ((0, 5), (5, 0))
    assert np.array_equal(back.cost(w.cell_id((0, 5))), table.cost(w.cell_id((0, 5))))
    dense = train(w, until_optimal=True)
    dense.save(tmp_path / "q.npz")
    assert load_table(tmp_path / "q.npz", w).hyper.mode == "tutorial"
    with pytest.raises(QTableError, match="trained on another map"):
        load_table(path, w.with_stations([(5, 0)]))
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(QTableError, match="not a Q-table file"):
        load_table(tmp_path / "bad.npz", w)
    with pytest.raises(QTableError, match="no such table file"):
        load_table(tmp_path / "missing.npz", w)


def test_parse_memory():
    assert parse_memory("1G") == 1 << 30 and parse_memory("1.5GB") == 3 << 29 and parse_memory("64k") == 65536
    for bad in ("lots", "-1G", "0"):
        with pytest.raises(Exception, match="--route-memory"):
            parse_memory(bad)


def test_a_bad_goal_id_is_named():
    w = load_map("seed")
    with pytest.raises(Exception, match=f"goal id {w.n_cells} is not a passable cell of seed"):
        RouteTable(w).rows([w.n_cells])
