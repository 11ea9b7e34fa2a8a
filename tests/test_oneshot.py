"""The one-shot scheduler (``fleet.planners.oneshot``) and its search, against oracles that share no code with them.

* Plans are checked by ``fleet.planners.validate`` (its own module, no code shared
  with the scheduler).
* Lower bounds are sums of networkx BFS distances on a graph built straight
  from the map text (``tests.oracle``), not the route table's cost-to-go.
* Optimal costs come from a brute-force search over joint configurations,
  written here (``joint_optimum``; the same oracle as tests/test_scheduler.py).
* SIPP's arrival times are checked against networkx BFS on a time-expanded
  graph built here from the map text and the reserved paths.
* The hand-made hard cases are the scenario files in ``tests/scenarios/cases``.
"""

from __future__ import annotations

import heapq
import itertools
import time
from importlib import resources
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.envs.errors import MapError
from fleet.envs.maps import Warehouse, load_map, parse_map
from fleet.planners.errors import SchedulerError
from fleet.planners.intervals import FOREVER, IntervalTable
from fleet.planners.oneshot import Plan, Scheduler, UnsolvableError, _compact_neighbors
from fleet.planners.qlearning import QTable, train
from fleet.planners.routes import RouteTable
from fleet.planners.sipp import FOUND, GROW, SippSpace, sipp
from fleet.planners.validate import validate_paths
from tests.oracle import grid_graph

SEED_TEXT = resources.files("fleet.envs").joinpath("data", "seed.map").read_text()
CASES = Path(__file__).resolve().parent / "scenarios" / "cases"

Cell = tuple[int, int]


# ================================================================ oracles
def bfs_lower_bound(text: str, starts: list[Cell], goals: list[Cell]) -> int:
    """Sum over robots of the networkx BFS distance from start to goal."""
    g = grid_graph(text)
    return sum(nx.shortest_path_length(g, s, t) for s, t in zip(starts, goals, strict=True))


def last_arrival(path, goal: Cell) -> int:
    """The time step from which ``path`` stays at ``goal`` (its cost)."""
    path = [tuple(c) for c in path]
    assert path[-1] == goal, f"the path ends at {path[-1]}, not at its goal {goal}"
    t = len(path) - 1
    while t > 0 and path[t - 1] == goal:
        t -= 1
    return t


def joint_optimum(text: str, starts: list[Cell], goals: list[Cell]) -> int | None:
    """The least sum of costs (a robot's cost: its last arrival at its goal),
    ``None`` if no plan exists. A* over joint states ``(cells, finished)``; a
    finished robot stays at its goal for ever and blocks it. One step moves
    every unfinished robot to a 4-neighbour or keeps it in place, with no two
    robots in one cell and no two exchanging cells, and costs the number of
    unfinished robots; the heuristic (sum of BFS distances of the unfinished)
    is consistent."""
    g = grid_graph(text)
    n = len(starts)
    moves = {c: [c, *g.neighbors(c)] for c in g.nodes}
    dist = [nx.single_source_shortest_path_length(g, goal) for goal in goals]
    if any(s not in d for s, d in zip(starts, dist, strict=True)):
        return None
    everyone = (1 << n) - 1

    def h(cells, done):
        return sum(dist[i][cells[i]] for i in range(n) if not done >> i & 1)

    def finishing(cells, done):
        at_goal = [i for i in range(n) if not done >> i & 1 and cells[i] == goals[i]]
        for k in range(len(at_goal) + 1):
            for chosen in itertools.combinations(at_goal, k):
                yield done | sum(1 << i for i in chosen)

    def steps(cells, done):
        options = [[cells[i]] if done >> i & 1 else moves[cells[i]] for i in range(n)]
        for nxt in itertools.product(*options):
            if len(set(nxt)) < n:
                continue
            if any(nxt[i] == cells[j] and nxt[j] == cells[i] and i != j for i in range(n) for j in range(i)):
                continue
            yield nxt

    start = tuple(starts)
    best: dict = {}
    heap: list = []
    for done in finishing(start, 0):
        best[start, done] = 0
        heapq.heappush(heap, (h(start, done), 0, start, done))
    while heap:
        _, cost, cells, done = heapq.heappop(heap)
        if best[cells, done] < cost:
            continue
        if done == everyone:
            return cost
        nxt_cost = cost + n - bin(done).count("1")
        for nxt in steps(cells, done):
            for nxt_done in finishing(nxt, done):
                key = (nxt, nxt_done)
                if nxt_cost < best.get(key, 1 << 60):
                    best[key] = nxt_cost
                    heapq.heappush(heap, (nxt_cost + h(nxt, nxt_done), nxt_cost, nxt, nxt_done))
    return None


def bottleneck_bound(text: str, cut: Cell, starts: list[Cell], goals: list[Cell]) -> int:
    """A lower bound for robots that all pass one cell ``cut``: each is there at
    its own step, no earlier than its BFS distance, then needs its BFS distance on."""
    g = grid_graph(text)
    earliest = sorted(nx.shortest_path_length(g, s, cut) for s in starts)
    times: list[int] = []
    for a in earliest:
        times.append(max(a, times[-1] + 1) if times else a)
    return sum(times) + sum(nx.shortest_path_length(g, cut, t) for t in goals)


def test_joint_optimum_on_hand_solved_cases():
    assert joint_optimum("....\n.@..\n", [(0, 0)], [(1, 3)]) == 4
    assert joint_optimum("...\n", [(0, 0), (0, 2)], [(0, 2), (0, 0)]) is None
    assert joint_optimum("..\n..\n", [(0, 0), (1, 1)], [(1, 1), (0, 0)]) == 4
    assert joint_optimum("...\n@.@\n", [(0, 1), (0, 0)], [(0, 1), (0, 2)]) == 2 + 2
    assert joint_optimum("..\n..\n", [(0, 0), (0, 1), (1, 1), (1, 0)], [(0, 1), (1, 1), (1, 0), (0, 0)]) == 4


# ============================================================ instances
def _text(rows: list[list[str]]) -> str:
    return "\n".join("".join(r) for r in rows) + "\n"


def _region(text: str, biconnected: bool) -> list[Cell]:
    """The largest 4-connected passable region; with ``biconnected``, the largest
    biconnected one that is not a simple cycle (any robots with two free cells
    can reach any goals there: Kornhauser, Miller and Spirakis 1984)."""
    g = grid_graph(text)
    if biconnected:
        parts = [set(b) for b in nx.biconnected_components(g)]
        parts = [b for b in parts if g.subgraph(b).number_of_edges() > len(b)]
    else:
        parts = [set(c) for c in nx.connected_components(g)]
    return sorted(max(parts, key=len)) if parts else []


@st.composite
def instances(draw, max_side: int, robots: tuple[int, int], biconnected: bool):
    """(map text, starts, goals): random obstacles, everything outside the
    largest region made a shelf; distinct starts and distinct goals in it."""
    h = draw(st.integers(2, max_side))
    w = draw(st.integers(3, max_side))
    density = draw(st.integers(0, 4))
    noise = draw(st.lists(st.integers(0, 9), min_size=h * w, max_size=h * w))
    rows = [["@" if noise[r * w + c] < density else "." for c in range(w)] for r in range(h)]
    region = _region(_text(rows), biconnected)
    low, high = robots
    if len(region) < low + 2:
        rows = [["."] * w for _ in range(h)]
        region = _region(_text(rows), biconnected)
    keep = set(region)
    for r in range(h):
        for c in range(w):
            if (r, c) not in keep:
                rows[r][c] = "@"
    n = draw(st.integers(low, min(high, len(region) - 2)))
    starts = draw(st.permutations(region))[:n]
    goals = draw(st.permutations(region))[:n]
    return _text(rows), starts, goals


def plan_for(text: str, starts, goals, seed: int = 0, time_limit: float = 30.0, improve=0.0) -> tuple[Warehouse, Plan]:
    w = parse_map(text)
    table = train(w, goals, mode="sweep", until_optimal=True)
    return w, Scheduler(w, table, seed=seed).solve(starts, goals, time_limit=time_limit, improve=improve)


def check_plan(w: Warehouse, text: str, plan: Plan, starts, goals) -> int:
    """Everything a solved plan must satisfy; returns its sum of costs as computed here."""
    assert plan.solved, plan.reason
    assert len(plan.paths) == len(starts)
    assert validate_paths(w, plan.paths) == plan.makespan
    for path, s, g in zip(plan.paths, starts, goals, strict=True):
        assert tuple(path[0]) == tuple(s) and tuple(path[-1]) == tuple(g)
    lb = bfs_lower_bound(text, starts, goals)
    assert plan.lower_bound == lb
    soc = sum(last_arrival(p, tuple(g)) for p, g in zip(plan.paths, goals, strict=True))
    assert plan.sum_of_costs == soc
    assert soc >= lb
    return soc


# ===================================================== random instances
@settings(max_examples=150, deadline=None)
@given(instances(max_side=12, robots=(1, 8), biconnected=True))
def test_random_instances_are_solved_validly(instance):
    text, starts, goals = instance
    w, plan = plan_for(text, starts, goals, time_limit=10.0)
    check_plan(w, text, plan, starts, goals)


@settings(max_examples=40, deadline=None)
@given(instances(max_side=12, robots=(2, 8), biconnected=True), st.integers(0, 3))
def test_improving_keeps_plans_valid_and_never_costlier(instance, seed):
    text, starts, goals = instance
    w = parse_map(text)
    table = train(w, goals, mode="sweep", until_optimal=True)
    first = Scheduler(w, table, seed=seed).solve(starts, goals, time_limit=10.0)
    improver = Scheduler(w, table, seed=seed)
    improver.lns_rounds = 20  # a count, not the clock
    better = improver.solve(starts, goals, time_limit=600.0, improve=None)
    check_plan(w, text, better, starts, goals)
    assert better.sum_of_costs <= first.sum_of_costs
    assert better.stats["lns_iterations"] <= 20


# ========================================================== brute force
#: Worst sum of costs over the brute-force optimum allowed on one instance
#: (the bounds tests/test_scheduler.py holds the old scheduler to).
WORST_RATIO = {2: 3.0, 3: 3.5}


def check_against_optimum(text: str, starts, goals) -> float | None:
    """The plan's sum of costs over the optimum (1.0 when both are 0), or None
    for an instance that no plan solves (which the scheduler must not claim to solve)."""
    opt = joint_optimum(text, starts, goals)
    w, plan = plan_for(text, starts, goals, time_limit=5.0)
    if opt is None:
        assert not plan.solved, "a plan for an instance that the brute force proves unsolvable"
        assert plan.reason.startswith("no plan exists: all ") and "reachable configurations explored" in plan.reason
        return None
    soc = check_plan(w, text, plan, starts, goals)
    assert opt <= soc <= WORST_RATIO[len(starts)] * opt
    return soc / opt if opt else 1.0


@settings(max_examples=150, deadline=None)
@given(instances(max_side=8, robots=(2, 2), biconnected=False))
def test_two_robots_against_the_brute_force_optimum(instance):
    check_against_optimum(*instance)


@settings(max_examples=150, deadline=None)
@given(instances(max_side=6, robots=(3, 3), biconnected=False))
def test_three_robots_against_the_brute_force_optimum(instance):
    check_against_optimum(*instance)


def _seeded_instances(rng: np.random.Generator, count: int, n: int, side: int):
    """Instances drawn like ``instances(biconnected=False)`` from a numpy generator."""
    out = []
    while len(out) < count:
        h, w = int(rng.integers(2, side + 1)), int(rng.integers(3, side + 1))
        density = rng.integers(0, 5) / 10
        rows = [["@" if rng.random() < density else "." for _ in range(w)] for _ in range(h)]
        region = _region(_text(rows), biconnected=False)
        if len(region) < n + 2:
            continue
        keep = set(region)
        rows = [["." if (r, c) in keep else "@" for c in range(w)] for r in range(h)]
        pick = [region[i] for i in rng.permutation(len(region))[:n]]
        goals = [region[i] for i in rng.permutation(len(region))[:n]]
        out.append((_text(rows), pick, goals))
    return out


@pytest.mark.parametrize("n, side, optimal_share, mean, p90", [(2, 8, 0.88, 1.05, 1.1), (3, 6, 0.65, 1.15, 1.5)])
def test_how_close_to_optimal_on_a_fixed_sample(n, side, optimal_share, mean, p90):
    """On 150 fixed instances: most plans exactly optimal, few far from it
    (the thresholds tests/test_scheduler.py holds the old scheduler to)."""
    ratios = []
    for text, starts, goals in _seeded_instances(np.random.default_rng(2024 + n), 150, n, side):
        r = check_against_optimum(text, starts, goals)
        if r is not None:
            ratios.append(r)
    ratios = np.array(ratios)
    assert len(ratios) >= 120
    assert (ratios == 1.0).mean() >= optimal_share
    assert ratios.mean() <= mean
    assert np.quantile(ratios, 0.9) <= p90


@st.composite
def lanes(draw):
    """Robots that never interact: an open grid cut into vertical strips, one
    per robot, start and goal in its own strip (shortest routes on an open grid
    stay in the start-goal rectangle)."""
    h = draw(st.integers(1, 8))
    widths = draw(st.lists(st.integers(1, 3), min_size=1, max_size=4))
    if h == 1 and sum(widths) < 2:
        widths = [2]
    starts, goals, left = [], [], 0
    for wd in widths:
        cells = [(r, c) for r in range(h) for c in range(left, left + wd)]
        starts.append(draw(st.sampled_from(cells)))
        goals.append(draw(st.sampled_from(cells)))
        left += wd
    return "\n".join("." * left for _ in range(h)) + "\n", starts, goals


@settings(max_examples=60, deadline=None)
@given(lanes())
def test_robots_that_never_interact_get_the_optimum(instance):
    text, starts, goals = instance
    w, plan = plan_for(text, starts, goals)
    assert check_plan(w, text, plan, starts, goals) == bfs_lower_bound(text, starts, goals)


def test_optimal_when_robots_only_cross_at_different_times():
    text = ".....\n.....\n.....\n.....\n"
    starts, goals = [(0, 2), (3, 0)], [(3, 2), (3, 4)]
    w, plan = plan_for(text, starts, goals)
    assert check_plan(w, text, plan, starts, goals) == joint_optimum(text, starts, goals) == 3 + 4


# ==================================================== closed-off pockets
POCKETS = (
    # a main hall, a sealed room on the right and a sealed cell in the middle
    "......@...\n"
    "......@...\n"
    "..@...@...\n"
    "......@@@@\n"
    "...@@@....\n"
    "...@.@....\n"
    "...@@@....\n"
)


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_pocket_maps_are_planned_within_each_part(data):
    """Robots in every part of a map with sealed rooms: each keeps to its own
    part, and the plan is valid."""
    w = parse_map(POCKETS)
    labels = w.components()
    starts, goals = [], []
    for part in np.unique(labels).tolist():
        cells = [w.cell(int(c)) for c in np.flatnonzero(labels == part)]
        if len(cells) < 3:
            continue  # the one-cell pocket: nobody goes there
        k = data.draw(st.integers(0, min(4, len(cells) - 2)))
        starts += data.draw(st.permutations(cells))[:k]
        goals += data.draw(st.permutations(cells))[:k]
    if not starts:
        return
    table = RouteTable(w)
    plan = Scheduler(w, table).solve(starts, goals, time_limit=10.0)
    check_plan(w, POCKETS, plan, starts, goals)


# ========================================================= hard cases
def read_case(path: Path) -> dict:
    """A scenario file (the format tests/test_scheduler.py reads): ``#`` lines,
    ``optimum N``, ``max_cost N``, ``bottleneck R,C``, ``map NAME`` or ``map``
    and rows, one ``robot R,C R,C`` per robot."""

    def cell(item: str) -> Cell:
        r, c = item.split(",")
        return (int(r), int(c))

    case: dict = {"name": path.stem, "about": [], "rows": [], "starts": [], "goals": []}
    in_map = False
    for line in path.read_text().splitlines():
        word, _, rest = line.partition(" ")
        if line.startswith("#"):
            case["about"].append(line[1:].strip())
        elif word in ("optimum", "max_cost"):
            case[word] = int(rest)
        elif word == "bottleneck":
            case[word] = cell(rest)
        elif word == "map":
            in_map = not rest
            if rest:
                case["text"] = {"seed": SEED_TEXT}[rest.strip()]
                case["warehouse"] = load_map(rest.strip())
        elif word == "robot":
            in_map = False
            start, goal = rest.split()
            case["starts"].append(cell(start))
            case["goals"].append(cell(goal))
        elif in_map and line.strip():
            case["rows"].append(line)
        elif line.strip():
            raise ValueError(f"{path.name}: cannot read {line!r}")
    if "text" not in case:
        case["text"] = "\n".join(case["rows"]) + "\n"
        case["warehouse"] = parse_map(case["text"])
    return case


CASE_FILES = sorted(CASES.glob("*.case"))


@pytest.mark.parametrize("path", CASE_FILES, ids=[p.stem for p in CASE_FILES])
def test_hard_case(path):
    case = read_case(path)
    text, starts, goals, w = case["text"], case["starts"], case["goals"], case["warehouse"]
    table = train(w, goals, mode="sweep", until_optimal=True)
    lower = bfs_lower_bound(text, starts, goals)
    if "optimum" in case:
        assert joint_optimum(text, starts, goals) == case["optimum"]
        lower = case["optimum"]
    if "bottleneck" in case:
        lower = max(lower, bottleneck_bound(text, case["bottleneck"], starts, goals))
    for seed in range(5):
        t0 = time.perf_counter()
        plan = Scheduler(w, table, seed=seed).solve(starts, goals, time_limit=10.0)
        assert time.perf_counter() - t0 < 5.0
        soc = check_plan(w, text, plan, starts, goals)
        assert lower <= soc <= case["max_cost"], (seed, soc)


# ========================================================== unsolvable
def test_two_robots_with_one_goal_are_reported_at_once():
    w = parse_map(".....\n.....\n")
    table = train(w, [(1, 4), (0, 4)], mode="sweep", until_optimal=True)
    with pytest.raises(UnsolvableError, match=r"^robots 0 and 2 have the same goal \(1, 4\): no plan can solve it$"):
        Scheduler(w, table).solve([(0, 0), (0, 1), (0, 2)], [(1, 4), (0, 4), (1, 4)])
    with pytest.raises(UnsolvableError, match=r"^robots 0 and 1 have the same start \(0, 0\): no plan can solve it$"):
        Scheduler(w, table).solve([(0, 0), (0, 0)], [(1, 4), (0, 4)])
    assert issubclass(UnsolvableError, SchedulerError)


def test_a_goal_in_another_part_of_the_map_is_reported_at_once():
    w = parse_map("..@..\n..@..\n")
    with pytest.raises(MapError, match=r"4 passable cell\(s\) cannot reach goal \(0, 4\)"):
        train(w, [(0, 4)], mode="sweep", until_optimal=True)
    goals = [(1, 1), (0, 4)]
    ids = [w.cell_id(g) for g in goals]
    table = QTable(w, ids, np.zeros((len(ids), w.n_cells, 4)), hyper=None)  # never read: the check comes first
    t0 = time.perf_counter()
    with pytest.raises(
        UnsolvableError,
        match=r"^robot 1 cannot reach its goal \(0, 4\) from \(1, 0\): they are in separate parts of the map$",
    ):
        Scheduler(w, table).solve([(0, 0), (1, 0)], goals)
    assert time.perf_counter() - t0 < 1.0


def test_a_swap_in_a_dead_corridor_is_not_solved_and_not_looped_on():
    text = "....\n"
    starts, goals = [(0, 0), (0, 3)], [(0, 3), (0, 0)]
    assert joint_optimum(text, starts, goals) is None
    t0 = time.perf_counter()
    _, plan = plan_for(text, starts, goals, time_limit=5.0)
    assert time.perf_counter() - t0 < 5.5
    assert not plan.solved and plan.sum_of_costs == 0
    assert plan.reason.startswith("no plan exists: all ")


def test_a_table_of_another_map_and_mismatched_lengths_are_refused():
    w, other = parse_map("....\n"), parse_map(".....\n")
    with pytest.raises(SchedulerError, match="another map"):
        Scheduler(w, RouteTable(other))
    with pytest.raises(SchedulerError, match="^2 starts but 1 goals$"):
        Scheduler(w, RouteTable(w)).solve([(0, 0), (0, 1)], [(0, 3)])


# ======================================================== determinism
def test_one_seed_gives_one_plan():
    w = load_map("seed")
    rng = np.random.default_rng(7)
    cells = [w.cell(int(c)) for c in rng.permutation(w.n_cells)[:24]]
    starts, goals = cells[:12], cells[12:]
    table = RouteTable(w)
    plans = [Scheduler(w, table, seed=s).solve(starts, goals) for s in (3, 3, 4)]
    untimed = [{k: v for k, v in p.stats.items() if k != "first_seconds"} for p in plans]
    assert plans[0].paths == plans[1].paths and untimed[0] == untimed[1]
    for p in plans:
        check_plan(w, SEED_TEXT, p, starts, goals)
    assert repr(plans[0]).startswith("Plan(robots=12, solved=True, sum_of_costs=")
    assert {"method", "repairs", "attempts", "first_sum_of_costs", "lns_iterations"} <= set(plans[0].stats)


# ========================================================= SIPP itself
def time_expanded_arrival(text: str, others: list[list[Cell]], start: Cell, goal: Cell) -> int | None:
    """The earliest time at which a robot from ``start`` at 0 can be at ``goal``
    and stay there for ever, among robots that follow ``others`` (each parked
    at its last cell for ever), by networkx BFS on a time-expanded graph built
    here: nodes ``(cell, t)``, edges to a neighbour or the same cell at
    ``t + 1`` when that cell is free then and no robot comes the other way."""
    g = grid_graph(text)
    horizon = max((len(p) for p in others), default=1) + g.number_of_nodes() + 2

    def at(p, t):
        return p[min(t, len(p) - 1)]

    def free(c, t):
        return all(at(p, t) != c for p in others)

    def swap(a, b, t):
        return any(at(p, t) == b and at(p, t + 1) == a for p in others)

    if not free(start, 0):
        return None
    tg = nx.DiGraph()
    for t in range(horizon):
        for c in g.nodes:
            if not free(c, t):
                continue
            for d in [c, *g.neighbors(c)]:
                if free(d, t + 1) and (d == c or not swap(c, d, t)):
                    tg.add_edge((c, t), (d, t + 1))
    tg.add_node((start, 0))
    reach = nx.single_source_shortest_path_length(tg, (start, 0))
    last_busy = max((t for p in others for t in range(horizon + 1) if at(p, t) == goal), default=-1)
    ok = [t for (c, t) in reach if c == goal and t > last_busy]
    return min(ok) if ok else None


@st.composite
def reserved_worlds(draw):
    """(map text, other robots' paths, start, goal): the others walk at random
    (never into each other, never swapping) and park where they stop."""
    h, w = draw(st.integers(2, 6)), draw(st.integers(2, 6))
    noise = draw(st.lists(st.integers(0, 9), min_size=h * w, max_size=h * w))
    rows = [["@" if noise[r * w + c] < 2 else "." for c in range(w)] for r in range(h)]
    region = _region(_text(rows), biconnected=False)
    if len(region) < 3:
        rows, region = [["."] * w for _ in range(h)], [(r, c) for r in range(h) for c in range(w)]
    keep = set(region)
    rows = [["." if (r, c) in keep else "@" for c in range(w)] for r in range(h)]
    text = _text(rows)
    g = grid_graph(text)
    k = draw(st.integers(0, min(3, len(region) - 2)))
    cells = draw(st.permutations(region))
    start, goal, firsts = cells[0], draw(st.sampled_from(region)), cells[1 : 1 + k]
    others: list[list[Cell]] = []
    for first in firsts:
        path = [first]
        for _ in range(draw(st.integers(0, 12))):
            step = draw(st.sampled_from(sorted([path[-1], *g.neighbors(path[-1])])))
            path.append(step)
        others.append(path)
    # keep the walks that meet none before them (vertex or swap, parked ends included)
    kept: list[list[Cell]] = []
    for p in others:
        horizon = max([len(p), *(len(q) for q in kept)]) + 1

        def at(q, t):
            return q[min(t, len(q) - 1)]

        if all(at(p, t) != at(q, t) and not (t and at(p, t) == at(q, t - 1) and at(p, t - 1) == at(q, t))
               for q in kept for t in range(horizon)):
            kept.append(p)
    return text, kept, start, goal


@settings(max_examples=200, deadline=None)
@given(reserved_worlds())
def test_exact_sipp_arrives_when_the_time_expanded_bfs_does(world):
    text, others, start, goal = world
    w = parse_map(text)
    res = IntervalTable(w.n_cells, capacity=4)  # tiny: the pool has to grow on the way
    for j, p in enumerate(others):
        res.reserve_path(j, [w.cell_id(c) for c in p], park=True)
    table = RouteTable(w)
    pool, rows = table.rows([w.cell_id(goal)])
    nb, deg = _compact_neighbors(w)
    tie = np.random.default_rng(0).random(w.n_cells)
    space = SippSpace(nodes=2)  # tiny: the search has to ask for more room
    while True:
        status, path = sipp(res.view, nb, deg, w.cell_id(start), w.cell_id(goal), pool, int(rows[0]), 1.0, tie,
                            1 << 20, space.work)
        if status != GROW:
            break
        space.grow()
    want = time_expanded_arrival(text, others, start, goal)
    if want is None:
        assert status != FOUND
        return
    assert status == FOUND and len(path) - 1 == want
    # and the path itself keeps clear of the others (the validator checks everybody together)
    horizon = max([len(path), *(len(p) for p in others)])
    mine = [w.cell(int(c)) for c in path]
    validate_paths(w, [mine + [mine[-1]] * (horizon - len(mine))]
                   + [list(p) + [p[-1]] * (horizon - len(p)) for p in others])


def test_interval_table_holds_what_was_reserved_through_growth_and_release():
    rng = np.random.default_rng(5)
    table = IntervalTable(n_cells=7, capacity=4)
    model: dict[int, list[tuple[int, int, int]]] = {c: [] for c in range(7)}
    t = 0
    paths = {}
    for robot in range(60):  # robot r holds one cell over its own stretch of time
        c, length = int(rng.integers(7)), int(rng.integers(1, 4))
        path = [c] * length
        table.reserve_path(robot, path, t0=t)
        paths[robot] = (path, t)
        model[c].append((t, t + length - 1, robot))
        t += length + int(rng.integers(0, 2))
    for robot in range(0, 60, 3):
        path, t0 = paths[robot]
        table.release_path(robot, path, t0)
        model[path[0]] = [iv for iv in model[path[0]] if iv[2] != robot]
    for c in range(7):
        assert table.intervals(c) == sorted(model[c])
        for lo, hi, robot in model[c]:
            assert table.occupant(c, lo) == robot == table.occupant(c, hi)
    table.reserve_path(99, [3, 3], t0=t, park=True)
    assert table.free_from(3) == FOREVER + 1 and table.first_safe(3, t)[0] > table.first_safe(3, t)[1]


def test_the_hard_cases_are_there():
    assert {p.stem for p in CASE_FILES} >= {
        "head_on_corridor_siding",
        "rotate_three_in_loop",
        "parked_on_route",
        "dead_end_goal",
        "seed_map_to_packaging",
    }


def test_bottleneck_bound_by_hand():
    # (1, 1) is the only way between the cell (1, 0) and the room on the right.
    # Robot A (1, 0) -> (1, 2) is 1 step from the cut, robot B (0, 2) -> (1, 0)
    # is 2 steps from it: they are there at t=1 and t=2 at the earliest, and
    # each has 1 step to go from there.
    text = "@@...\n.....\n@@...\n"
    assert bottleneck_bound(text, (1, 1), [(1, 0), (0, 2)], [(1, 2), (1, 0)]) == (1 + 1) + (2 + 1)
    # two robots 1 step from the cut: one of them is there a step later
    assert bottleneck_bound(text, (1, 1), [(1, 0), (1, 2)], [(1, 3), (1, 0)]) == (1 + 2) + (2 + 1)


# ======================================================== Ctrl-C, best so far
def _crowd(n: int = 60, side: int = 14, seed: int = 3):
    """An open square crowded with robots whose starts and goals are drawn with ``seed``."""
    text = "\n".join(["." * side] * side)
    rng = np.random.default_rng(seed)
    cells = [(r, c) for r in range(side) for c in range(side)]
    pick = rng.permutation(len(cells))
    return text, [cells[k] for k in pick[:n]], [cells[k] for k in pick[n:2 * n]]


@pytest.mark.parametrize("when", ["first", "lns"])
def test_ctrl_c_hands_back_the_best_plan_so_far(when):
    """A Ctrl-C (a real SIGINT) after the first plan, or after the first
    improvement kept, stops the search: the plan handed back is valid, is the
    best the progress reported, and says it was interrupted; the caller's
    SIGINT handler is back in place."""
    import os
    import signal

    text, starts, goals = _crowd()
    w = parse_map(text)
    table = train(w, goals, mode="sweep", until_optimal=True)
    seen = []

    def progress(what, soc, lower_bound, seconds):
        seen.append((what, soc))
        if what == when and len([x for x in seen if x[0] == when]) == 1:
            os.kill(os.getpid(), signal.SIGINT)

    before = signal.getsignal(signal.SIGINT)
    plan = Scheduler(w, table, seed=0).solve(starts, goals, time_limit=60.0, improve=None, progress=progress)
    assert signal.getsignal(signal.SIGINT) is before
    assert plan.stats["interrupted"] and seen[0][0] == "first" and seen[-1][0] == when
    assert check_plan(w, text, plan, starts, goals) == seen[-1][1]
    if when == "first":
        assert plan.stats["lns_iterations"] == 0
    else:
        assert plan.sum_of_costs < seen[0][1] and plan.seconds < 30


def test_ctrl_c_stops_lacam_star_with_the_best_plan_so_far(monkeypatch):
    """Where the plan comes from LaCAM and there is time to improve, LaCAM*
    refines it to the end of that time; a Ctrl-C at its first plan (reported
    from inside the search) stops the refinement at once with a valid plan,
    no costlier than the first."""
    import os
    import signal

    text, starts, goals = _crowd(n=80, side=16)
    w = parse_map(text)
    table = train(w, goals, mode="sweep", until_optimal=True)
    monkeypatch.setattr(Scheduler, "_first_plan", lambda self, order, t0, limit: (None, None, 1))
    seen = []

    def progress(what, soc, lower_bound, seconds):
        seen.append((what, soc))
        if what == "first":
            os.kill(os.getpid(), signal.SIGINT)

    plan = Scheduler(w, table, seed=0).solve(starts, goals, time_limit=600.0, improve=None, progress=progress)
    assert plan.stats["method"] == "lacam" and plan.stats["interrupted"]
    assert seen[0][0] == "first" and plan.seconds < 60
    assert check_plan(w, text, plan, starts, goals) <= seen[0][1] == plan.stats["first_sum_of_costs"]


def test_lacam_out_of_memory_before_its_first_plan_is_an_unsolved_plan_that_says_so(monkeypatch):
    import fleet.planners.oneshot as module

    text, starts, goals = _crowd()
    w = parse_map(text)
    table = train(w, goals, mode="sweep", until_optimal=True)
    monkeypatch.setattr(Scheduler, "_first_plan", lambda self, order, t0, limit: (None, None, 1))

    def runs_out(*args, **kwargs):
        raise MemoryError("Allocation failed (probably too large).")

    monkeypatch.setattr(module, "lacam", runs_out)
    plan = Scheduler(w, table, seed=0).solve(starts, goals, time_limit=60.0)
    assert not plan.solved and plan.stats["method"] == "lacam"
    assert plan.reason.startswith(f"LaCAM ran out of memory before its first plan of {len(starts)} robots")


def test_a_second_ctrl_c_stops_at_once():
    import os
    import signal

    text, starts, goals = _crowd()
    w = parse_map(text)
    table = train(w, goals, mode="sweep", until_optimal=True)

    def progress(what, soc, lower_bound, seconds):
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        Scheduler(w, table, seed=0).solve(starts, goals, time_limit=60.0, improve=None, progress=progress)
