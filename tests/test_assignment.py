"""Task assignment: the greedy and matching assigners against brute force."""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest

from fleet.envs.maps import parse_map
from fleet.planners.assignment import (
    Assigner,
    GreedyAssigner,
    MatchingAssigner,
    RoundRobinAssigner,
    RouteCosts,
    make_assigner,
)
from fleet.planners.routes import RouteTable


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
    for name in ("greedy", "matching", "roundrobin"):
        assert isinstance(make_assigner(name), Assigner) and make_assigner(name).name == name
    with pytest.raises(ValueError, match="assign must be one of greedy, matching, roundrobin"):
        make_assigner("auction")


def test_round_robin_pairs_robots_and_tasks_in_their_order():
    robots, tasks, chain = _instance(0, 3, 5)
    assert RoundRobinAssigner().pairs(robots, tasks, chain) == [(0, 0), (1, 1), (2, 2)]


# A comb: the teeth are long dead ends, so cells side by side across a wall are far apart by route.
COMB = "\n".join(["." * 11] + [".@" * 5 + "."] * 6)


def _grid_graph(text: str) -> tuple[nx.Graph, dict]:
    """The map text's passable cells and 4-neighbour moves, built from the text alone."""
    rows = text.splitlines()
    free = {(r, c) for r, line in enumerate(rows) for c, ch in enumerate(line) if ch == "."}
    g = nx.Graph()
    g.add_nodes_from(free)
    g.add_edges_from(((r, c), (r + dr, c + dc)) for r, c in free for dr, dc in ((0, 1), (1, 0))
                     if (r + dr, c + dc) in free)
    return g, free


def _turn_graph(free: set) -> nx.DiGraph:
    """The turn model's states (cell, heading: 0 east, 1 south, 2 west, 3 north) and its three actions."""
    step = {0: (0, 1), 1: (1, 0), 2: (0, -1), 3: (-1, 0)}
    g = nx.DiGraph()
    for (r, c) in free:
        for h in range(4):
            g.add_edge((r, c, h), (r, c, (h + 1) % 4))
            g.add_edge((r, c, h), (r, c, (h + 3) % 4))
            ahead = (r + step[h][0], c + step[h][1])
            if ahead in free:
                g.add_edge((r, c, h), (*ahead, h))
    return g


@pytest.mark.parametrize("motion", ["grid", "turn"])
def test_route_costs_are_the_learned_route_lengths_and_symmetric(motion):
    """``RouteCosts.distances`` against networkx: the grid's BFS lengths, and
    in the turn model the fewest actions from the best heading to the goal
    under any heading, both ways round (a route reversed is as long)."""
    w = parse_map(COMB)
    g, free = _grid_graph(COMB)
    costs = RouteCosts(RouteTable(w, motion=motion))
    rng = np.random.default_rng(4)
    cells = sorted(free)
    pairs = [(cells[i], cells[j]) for i, j in rng.integers(0, len(cells), (60, 2))]
    src = np.array([w.cell_id(a) for a, _ in pairs])
    dst = np.array([w.cell_id(b) for _, b in pairs])
    got = costs.distances(src, dst)
    if motion == "grid":
        want = [nx.shortest_path_length(g, a, b) for a, b in pairs]
    else:
        t = _turn_graph(free)
        want = [min(nx.shortest_path_length(t, (*a, h), (*b, k)) for h in range(4) for k in range(4))
                for a, b in pairs]
    assert got.tolist() == want
    assert costs.distances(dst, src).tolist() == want
    assert costs.stats["from_table"] == 120 == costs.stats["pairs"]


def test_route_costs_learn_a_few_rows_a_call_and_stretch_manhattan_meanwhile():
    w = parse_map(COMB)
    g, _ = _grid_graph(COMB)
    table = RouteTable(w)
    costs = RouteCosts(table, learn_states=2 * w.n_cells)  # two new rows a call
    assert costs.learn_rows == 2
    pairs = [(a, b) for a in [(6, 2), (6, 8)] for b in [(6, 0), (6, 4), (6, 6), (6, 10)]]
    src, dst = (np.array([w.cell_id(p[k]) for p in pairs]) for k in (0, 1))
    route = np.array([nx.shortest_path_length(g, a, b) for a, b in pairs])
    manhattan = np.array([abs(a[0] - b[0]) + abs(a[1] - b[1]) for a, b in pairs])
    first = costs.distances(src, dst)
    assert table.held == 2 and costs.stats["learned"] == 2
    learned = np.array([i for i, (_, b) in enumerate(pairs) if b in [(6, 0), (6, 4)]])  # the goals asked first
    others = np.setdiff1d(np.arange(len(pairs)), learned)
    assert first[learned].tolist() == route[learned].tolist()
    assert costs.ratio == pytest.approx(route[learned].sum() / manhattan[learned].sum()) and costs.ratio > 2
    assert first[others].tolist() == np.ceil(manhattan[others] * costs.ratio).astype(int).tolist()
    assert costs.distances(src, dst).tolist() == route.tolist() and table.held == 4


def test_with_route_costs_the_assigner_sends_the_robot_nearer_by_route():
    """Across a tooth of the comb a robot is near by Manhattan and far by
    route: with the table's costs the other robot, farther by Manhattan but
    in the task's own tooth, takes it."""
    w = parse_map(COMB)
    robots = np.array([[6, 2], [2, 0]])  # (6, 2): the next tooth's bottom; (2, 0): up the task's tooth
    tasks, chain = np.array([[6, 0]]), np.array([0])
    costs = RouteCosts(RouteTable(w))
    for cls in (GreedyAssigner, MatchingAssigner):
        assert cls().pairs(robots, tasks, chain) == [(0, 0)]  # Manhattan 2 against 4
        assert cls(costs=costs).pairs(robots, tasks, chain) == [(1, 0)]  # routes 14 against 4


def test_held_slots_follow_learning_eviction_and_closures():
    """``RouteTable.held_slots``: the slots ``rows`` uses for the goals held,
    -1 for the evicted and, after a closure drops every row, for all."""
    w = parse_map(COMB)
    table = RouteTable(w, memory=3 * w.n_cells * 2)  # three rows of uint16
    goals = np.array([w.cell_id(c) for c in [(6, 0), (6, 2), (6, 4), (6, 6)]])
    table.rows(goals[:3])
    table.rows(goals[3:])  # evicts the least recently used, goals[0]
    pool, slots = table.held_slots(goals)
    assert slots[0] == -1 and (slots[1:] >= 0).all()
    _, again = table.rows(goals[1:])
    assert again.tolist() == slots[1:].tolist()
    assert (pool[slots[1:]] == np.stack([table.cost(int(g)) for g in goals[1:]])).all()
    table.set_closed([w.cell_id((0, 5))])
    assert (table.held_slots(goals)[1] == -1).all()


def test_route_costs_read_a_dense_q_table_and_leave_its_missing_goals_to_manhattan():
    """``--learn-congestion``'s dense ``QTable``: ``RouteCosts`` reads its rows
    (here learned to optimality, so networkx's BFS lengths) for the goals it
    has, and a goal it has not learned costs Manhattan times the stretch."""
    from fleet.planners.qlearning import train

    w = parse_map(COMB)
    g, _ = _grid_graph(COMB)
    goals = [(6, 0), (6, 4)]
    q = train(w, goals, mode="sweep", until_optimal=True)
    costs = RouteCosts(q)
    pairs = [(a, b) for a in [(6, 2), (0, 9)] for b in goals]
    src, dst = (np.array([w.cell_id(p[k]) for p in pairs]) for k in (0, 1))
    assert costs.distances(src, dst).tolist() == [nx.shortest_path_length(g, a, b) for a, b in pairs]
    assert costs.last_held.all()
    mixed = costs.distances(src[:2], np.array([w.cell_id((6, 10)), w.cell_id((6, 4))]))  # (6, 10): not a goal
    assert costs.last_held.tolist() == [False, True]
    assert mixed.tolist() == [int(np.ceil(8 * costs.ratio)), nx.shortest_path_length(g, (6, 2), (6, 4))]
