"""Spread routes (``fleet.planners.route_spreading``) and LaCAM guided by them, against oracles
that share no code with either.

* Routes are walked on a networkx graph built from the map text
  (``tests.oracle.grid_graph``) and measured against its BFS distances.
* Meetings are counted here from the routes themselves (same cell at the same
  step, two robots exchanging cells, a robot passing one that already rests
  at its goal).
* Guided LaCAM must stay complete: on random small instances it solves
  exactly those that a brute-force search over joint configurations
  (``tests.test_lacam.reachable``) can solve, and its plans pass
  ``fleet.planners.validate.validate_paths``.
"""

from __future__ import annotations

import itertools
import time

import networkx as nx
import numpy as np
import pytest

from fleet.envs.maps import parse_map
from fleet.envs.scenarios import read_scen
from fleet.planners import route_spreading
from fleet.planners.lacam import NoSolution, lacam
from fleet.planners.route_spreading import scatter, spread_route
from tests.oracle import grid_graph, passable_cells
from tests.test_lacam import check, pool_of, random_instance, reachable


def meetings(routes: list[list[tuple[int, int]]]) -> int:
    """Pairs of robots whose routes meet: one cell at one step, an exchange of
    cells, or a pass through a goal after its robot came to rest there."""
    at: dict[tuple[tuple[int, int], int], list[int]] = {}
    for i, r in enumerate(routes):
        for t, c in enumerate(r):
            at.setdefault((c, t), []).append(i)
    count = sum(len(v) * (len(v) - 1) // 2 for v in at.values())
    for i, r in enumerate(routes):
        for t in range(1, len(r)):
            for j in at.get((r[t - 1], t), []):
                if j > i and t < len(routes[j]) and routes[j][t - 1] == r[t]:
                    count += 1
    for i, r in enumerate(routes):
        for j, q in enumerate(routes):
            if j != i:
                count += sum(1 for t in range(len(r), len(q)) if q[t] == r[-1])
    return count


def shortest_routes(graph: nx.Graph, starts, goals) -> list[list[tuple[int, int]]]:
    return [nx.shortest_path(graph, s, g) for s, g in zip(starts, goals, strict=True)]


def spread(text: str, starts, goals, **kw) -> list[list[tuple[int, int]]]:
    w = parse_map(text)
    cells = passable_cells(text)
    s = [w.cell_id(c) for c in starts]
    g = [w.cell_id(c) for c in goals]
    pool, rows = pool_of(w, g)
    keys, nxt = scatter(w.neighbors, s, g, pool, rows, **kw)
    pairs = enumerate(zip(s, g, strict=True))
    return [[cells[c] for c in spread_route(keys, nxt, w.n_cells, i, a, b)] for i, (a, b) in pairs]


WAREHOUSE = "\n".join(["." * 24] + ["..@@@@@@..@@@@@@..@@@@..", "." * 24] * 5) + "\n"  # 11 x 24, shelf rows


def random_robots(text: str, n: int, seed: int):
    free = passable_cells(text)
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(free), 2 * n, replace=False)
    return [free[k] for k in pick[:n]], [free[k] for k in pick[n:]]


# =============================================================== routes
@pytest.mark.parametrize("margin", [0, 4, 10])
def test_spread_routes_are_walks_at_most_margin_longer_than_bfs(margin):
    graph = grid_graph(WAREHOUSE)
    starts, goals = random_robots(WAREHOUSE, 60, seed=margin)
    routes = spread(WAREHOUSE, starts, goals, margin=margin, seed=1)
    for s, g, r in zip(starts, goals, routes, strict=True):
        assert r[0] == s and r[-1] == g
        assert all(graph.has_edge(a, b) for a, b in itertools.pairwise(r))
        assert len(set(r)) == len(r)  # no cell twice
        assert len(r) - 1 <= nx.shortest_path_length(graph, s, g) + margin


def test_spread_routes_meet_less_than_shortest_routes():
    graph = grid_graph(WAREHOUSE)
    starts, goals = random_robots(WAREHOUSE, 80, seed=5)
    before = meetings(shortest_routes(graph, starts, goals))
    after = meetings(spread(WAREHOUSE, starts, goals, seed=2))
    assert before > 20 and after < before / 2, (before, after)


def test_one_seed_gives_one_table():
    starts, goals = random_robots(WAREHOUSE, 40, seed=9)
    assert spread(WAREHOUSE, starts, goals, seed=4) == spread(WAREHOUSE, starts, goals, seed=4)


def test_too_big_a_table_spreads_nothing(monkeypatch):
    monkeypatch.setattr(route_spreading, "MAX_ENTRIES", 100)
    starts, goals = random_robots(WAREHOUSE, 10, seed=3)
    assert all(len(r) == 1 for r in spread(WAREHOUSE, starts, goals))


def test_an_expired_deadline_keeps_what_one_pass_gave():
    starts, goals = random_robots(WAREHOUSE, 30, seed=3)
    routes = spread(WAREHOUSE, starts, goals, deadline=time.perf_counter() - 1.0)
    assert all(r[0] == s for r, s in zip(routes, starts, strict=True))


# ========================================================== guided LaCAM
def guided(text: str, starts, goals, **kw):
    w = parse_map(text)
    s = [w.cell_id(c) for c in starts]
    g = [w.cell_id(c) for c in goals]
    pool, rows = pool_of(w, g)
    guide = scatter(w.neighbors, s, g, pool, rows, seed=kw.pop("seed", 0))
    return lacam(w.neighbors, s, g, pool, rows, guide=guide, **kw)


def test_guided_lacam_solves_exactly_the_solvable_small_instances():
    rng = np.random.default_rng(77)
    solved = unsolvable = 0
    for _ in range(200):
        text, starts, goals = random_instance(rng, 2 + int(rng.integers(2)), 12)
        if tuple(goals) in reachable(text, starts):
            check(text, guided(text, starts, goals, seed=int(rng.integers(100))), starts, goals)
            solved += 1
        else:
            with pytest.raises(NoSolution):
                guided(text, starts, goals)
            unsolvable += 1
    assert solved > 50 and unsolvable > 10


def test_guided_lacam_on_a_movingai_instance_is_valid_and_cheaper(shared_map):
    text = shared_map("random-32-32-10.map").read_text()
    agents = read_scen(shared_map("random-32-32-10-random-1.scen"))[:300]
    starts, goals = [a.start for a in agents], [a.goal for a in agents]
    w = parse_map(text)
    s = [w.cell_id(c) for c in starts]
    g = [w.cell_id(c) for c in goals]
    pool, rows = pool_of(w, g)
    plain = lacam(w.neighbors, s, g, pool, rows, seed=0, refine=0, deadline=time.perf_counter() + 30)
    paths = check(text, guided(text, starts, goals, seed=0, refine=0, deadline=time.perf_counter() + 30), starts, goals)
    plain_paths = check(text, plain, starts, goals)

    def soc(ps):
        return sum(max((t for t, c in enumerate(p) if c != p[-1]), default=-1) + 1 for p in ps)

    assert soc(paths) < soc(plain_paths)
