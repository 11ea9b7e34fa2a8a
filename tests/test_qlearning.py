"""Q-learning: the tutorial exactly, and every learned route as short as networkx BFS says.

The oracles (tests/oracle.py) read the map text and use networkx; they never
touch the project's parser, neighbour table or route follower.
"""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
from hypothesis import given, settings

from fleet.envs.errors import FleetError, MapError
from fleet.envs.generate import kiva_text
from fleet.envs.maps import load_map, parse_map, read_map
from fleet.planners.qlearning import QTable, QTableError, RouteError, TutorialDraws, auto_precision, train
from tests.oracle import bfs_table, greedy_lengths, passable_cells
from tests.test_generate import layouts

SEED_TEXT = resources.files("fleet.envs").joinpath("data", "seed.map").read_text()


def assert_all_routes_shortest(text: str, table: QTable) -> None:
    """Every (goal, cell) greedy route has the BFS length, and route_to goes
    to the nearest goal by the shortest route."""
    goals = list(table.goals)
    bfs = bfs_table(text, goals)
    greedy = greedy_lengths(text, table.q, goals)
    bad = np.argwhere(greedy != bfs)
    assert bad.size == 0, f"{len(bad)} (goal, cell) routes are not shortest, e.g. goal {goals[bad[0][0]]}"
    assert (table.steps == bfs).all()  # the table's own cost-to-go is exact too
    cells = passable_cells(text)
    for i in np.linspace(0, len(cells) - 1, 25).astype(int):
        path = table.route_to(cells[i])
        assert len(path) - 1 == bfs[:, i].min() and path[-1] in goals


# ------------------------------------------------------------ the tutorial
def test_tutorial_examples():
    table = train(load_map("seed"), until_optimal=True)
    for start, length in (((3, 9), 7), ((5, 0), 14), ((9, 5), 17)):
        path = table.route_to(start)
        assert path[0] == start and path[-1] == (0, 5) and len(path) - 1 == length
    out = table.route_from((0, 5), (5, 2))
    assert out[0] == (0, 5) and out[-1] == (5, 2) and len(out) - 1 == 12
    assert table.route_to((3, 9)) == [(3, 9), (2, 9), (1, 9), (1, 8), (1, 7), (1, 6), (1, 5), (0, 5)]


def test_defaults_are_the_tutorials():
    table = train(load_map("seed"))
    hp = table.hyper
    assert (hp.mode, hp.learning_rate, hp.discount, hp.epsilon, hp.episodes, hp.dtype) == (
        "tutorial", 0.9, 0.9, 0.9, 1000, "float64")
    assert table.stats["episodes"] == 1000 and table.q.shape == (1, 57, 4)


def _tutorial_loop(seed: int, episodes: int = 1000) -> np.ndarray:
    """The tutorial's code, transcribed (numpy arrays, its helper functions)."""
    environment_rows, environment_columns = 11, 11
    q_values = np.zeros((environment_rows, environment_columns, 4))
    rewards = np.full((environment_rows, environment_columns), -100.0)
    rewards[0, 5] = 100.0
    aisles = {1: list(range(1, 10)), 2: [1, 7, 9], 3: [*range(1, 8), 9], 4: [3, 7], 5: list(range(11)), 6: [5],
              7: list(range(1, 10)), 8: [3, 7], 9: list(range(11))}
    for row_index in range(1, 10):
        for column_index in aisles[row_index]:
            rewards[row_index, column_index] = -1.0
    starts = [(r, c) for r in range(11) for c in range(11) if rewards[r, c] == -1.0]  # row-major, as the ids
    draws = TutorialDraws(seed)

    def is_terminal_state(r, c):
        return rewards[r, c] != -1.0

    def get_next_action(r, c, epsilon):
        if draws.uniform() < epsilon:
            return np.argmax(q_values[r, c])
        return draws.action()

    def get_next_location(r, c, action_index):
        new_r, new_c = r, c
        if action_index == 0 and r > 0:
            new_r -= 1
        elif action_index == 1 and c < environment_columns - 1:
            new_c += 1
        elif action_index == 2 and r < environment_rows - 1:
            new_r += 1
        elif action_index == 3 and c > 0:
            new_c -= 1
        return new_r, new_c

    epsilon, discount_factor, learning_rate = 0.9, 0.9, 0.9
    for _ in range(episodes):
        row_index, column_index = starts[min(int(draws.uniform() * len(starts)), len(starts) - 1)]
        while not is_terminal_state(row_index, column_index):
            action_index = get_next_action(row_index, column_index, epsilon)
            old_row_index, old_column_index = row_index, column_index
            row_index, column_index = get_next_location(row_index, column_index, action_index)
            reward = rewards[row_index, column_index]
            old_q_value = q_values[old_row_index, old_column_index, action_index]
            temporal_difference = reward + (discount_factor * np.max(q_values[row_index, column_index])) - old_q_value
            new_q_value = old_q_value + (learning_rate * temporal_difference)
            q_values[old_row_index, old_column_index, action_index] = new_q_value
    return q_values


@pytest.mark.parametrize("seed", [0, 7])
def test_tutorial_mode_is_the_tutorials_loop_bit_for_bit(seed):
    w = load_map("seed")
    table = train(w, seed=seed)
    expected = _tutorial_loop(seed)
    got = np.zeros_like(expected)
    for i, (r, c) in enumerate(w.cells):
        got[r, c] = table.q[0, i]
    assert np.array_equal(got, expected)


# ----------------------------------------------------------- BFS is the truth
@pytest.mark.parametrize("mode", ["tutorial", "walkers", "sweep"])
def test_seed_routes_are_shortest_in_every_mode(mode):
    table = train(load_map("seed"), mode=mode, until_optimal=True, seed=3)
    assert table.stats["optimal"]
    assert_all_routes_shortest(SEED_TEXT, table)
    starts = [c for c in passable_cells(SEED_TEXT) if c != (0, 5)]
    assert len(starts) == 56
    bfs = bfs_table(SEED_TEXT, [(0, 5)])[0]
    for cell in starts:
        assert len(table.route_to(cell)) - 1 == bfs[passable_cells(SEED_TEXT).index(cell)]


def _edge_stations(text: str, k: int) -> list[tuple[int, int]]:
    """k stations you place: passable cells on the left and right edges, spread out."""
    cells = passable_cells(text)
    width = max(c for _, c in cells) + 1
    left = [c for c in cells if c[1] == 0] or [min(cells, key=lambda rc: rc[1])]
    right = [c for c in cells if c[1] == width - 1] or [max(cells, key=lambda rc: rc[1])]
    picks = []
    for side in (left, right):
        idx = np.linspace(0, len(side) - 1, k // 2).astype(int)
        picks += [side[i] for i in idx]
    return picks


@pytest.mark.parametrize("name, k", [("random-32-32-10.map", 2), ("warehouse-10-20-10-2-1.map", 4)])
def test_benchmark_maps_with_stations_you_place(shared_map, name, k):
    text = shared_map(name).read_text()
    stations = _edge_stations(text, k)
    w = read_map(shared_map(name)).with_stations(stations)
    table = train(w, mode="sweep", until_optimal=True)
    assert table.stats["optimal"]
    assert_all_routes_shortest(text, table)


@settings(max_examples=25, deadline=None)
@given(layouts())
def test_generated_layouts_routes_are_shortest(params):
    text = kiva_text(**params)
    w = parse_map(text)
    if w.station_ids.size == 0:
        w = w.with_stations([w.cell(0)])
        text = w.to_text()
    table = train(w, mode="sweep", until_optimal=True)
    assert table.stats["optimal"]
    assert_all_routes_shortest(text, table)


def test_kiva_with_every_endpoint_as_a_goal(shared_map):
    path = shared_map("kiva-33x46.map")
    text = path.read_text()
    w = read_map(path)
    table = train(w, "endpoints", mode="sweep", until_optimal=True)
    assert table.q.shape == (480, w.n_cells, 4)
    goals = list(table.goals)
    bfs = bfs_table(text, goals)
    assert (greedy_lengths(text, table.q, goals) == bfs).all()  # all 480 x 1278 (goal, cell) pairs
    assert (table.steps == bfs).all()


def test_long_routes_need_the_auto_discount():
    # A 400-cell corridor: with the tutorial's 0.9 the action gap at the far end is
    # below float64 resolution, so greedy routes go wrong; auto picks 0.99.
    text = "P" + "." * 399 + "\n" + "@" * 400 + "\n"
    w = parse_map(text)
    assert auto_precision(399) == (0.99, "float32")
    fixed = train(w, mode="sweep", discount=0.9, dtype="float64", until_optimal=True, sweeps=2000)
    assert not fixed.stats["optimal"]
    assert (greedy_lengths(text, fixed.q, [(0, 0)]) != bfs_table(text, [(0, 0)])).any()
    auto = train(w, mode="sweep", until_optimal=True)
    assert auto.hyper.discount == 0.99 and auto.stats["optimal"]
    assert_all_routes_shortest(text, auto)


@pytest.mark.parametrize("episodes", [5, 20, 60, 150, 400])
@pytest.mark.parametrize("seed", [0, 1])
def test_the_optimality_certificate_agrees_with_bfs(episodes, seed):
    table = train(load_map("seed"), episodes=episodes, seed=seed)
    goals = list(table.goals)
    greedy = greedy_lengths(SEED_TEXT, table.q, goals)
    truth = bool((greedy == bfs_table(SEED_TEXT, goals)).all())
    assert table.is_optimal() == truth == table.stats["optimal"]
    assert (table.steps == greedy).all()  # -1 exactly where the oracle finds a crash or loop


def test_certificate_rejects_undertrained_tables():
    # Few enough episodes that some route must still be wrong, whatever the seed.
    assert not train(load_map("seed"), episodes=3).is_optimal()


def test_endpoint_goals_on_the_seed_map():
    w = load_map("seed")
    table = train(w, "endpoints", mode="sweep", until_optimal=True)
    assert len(table.goal_ids) == len(w.endpoint_ids)
    assert_all_routes_shortest(SEED_TEXT, table)


# --------------------------------------------------------------- the table
def test_same_seed_same_table_bit_for_bit():
    w = load_map("seed")
    for mode in ("tutorial", "walkers"):
        a = train(w, mode=mode, seed=5, episodes=300)
        b = train(w, mode=mode, seed=5, episodes=300)
        c = train(w, mode=mode, seed=6, episodes=300)
        assert np.array_equal(a.q, b.q) and not np.array_equal(a.q, c.q)


def test_save_and_load(tmp_path):
    w = load_map("seed")
    table = train(w, until_optimal=True)
    path = tmp_path / "q.npz"
    table.save(path)
    back = QTable.load(path, w)
    assert np.array_equal(back.q, table.q) and back.goals == table.goals and back.hyper == table.hyper
    assert back.route_to((9, 5)) == table.route_to((9, 5))
    other = w.with_stations([(9, 0)])
    with pytest.raises(QTableError, match=r"q\.npz: the table was trained on another map \(seed, hash [0-9a-f]{12}\)"):
        QTable.load(path, other)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a table")
    with pytest.raises(QTableError, match=r"junk\.npz: not a Q-table file"):
        QTable.load(junk, w)


def test_a_table_that_crashes_or_loops_names_the_cell():
    w = load_map("seed")
    q = np.zeros((1, w.n_cells, 4))  # argmax: always "up"
    table = QTable(w, w.station_ids, q, train(w, episodes=1).hyper)
    with pytest.raises(RouteError, match=r"from \(3, 9\) to \(0, 5\) drives into the shelf at \(0, 9\) from \(1, 9\)"):
        table.route_to((3, 9))
    q[0, w.cell_id((5, 0))] = [0, 0, 0, 1]  # "left" off the edge: stays put
    with pytest.raises(RouteError, match=r"from \(5, 0\) to \(0, 5\) loops back to \(5, 0\) after 1 step"):
        table.route_to((5, 0))
    assert table.steps[0, w.cell_id((5, 0))] == -1 and not table.is_optimal()


def test_cost_to_go_and_nearest_goal():
    w = load_map("seed").with_stations([(9, 0)])
    table = train(w, mode="sweep", until_optimal=True)
    assert table.nearest_goal((9, 2)) == (9, 0) and table.cost_to_go((9, 2)) == 2
    assert table.cost_to_go((9, 2), (0, 5)) == 16 and table.nearest_goal((1, 5)) == (0, 5)
    with pytest.raises(RouteError, match=r"goal \(1, 1\) is not one of this table's 2 goals"):
        table.route_to((9, 2), (1, 1))


def test_bad_training_arguments():
    w = load_map("seed")
    with pytest.raises(FleetError, match=r"goals must be 'stations', 'endpoints' or a list of cells, got 'shelves'"):
        train(w, "shelves")
    with pytest.raises(MapError, match=r"goal \(2, 2\) is on a shelf"):
        train(w, [(2, 2)])
    with pytest.raises(FleetError, match=r"mode must be one of tutorial, walkers, sweep, got 'fast'"):
        train(w, mode="fast")
    with pytest.raises(FleetError, match=r"discount must be in \(0, 1\) or 'auto', got 1\.5"):
        train(w, discount=1.5)
    with pytest.raises(MapError, match=r"no packaging station"):
        train(parse_map("...\n...\n"))
