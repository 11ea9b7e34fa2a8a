"""The reservation scheduler, against oracles that share no code with it.

* Plans are checked by ``planners.validate`` (its own module, no code shared
  with the scheduler) and, for the lifelong runs, by a checker written here.
* Lower bounds are sums of networkx BFS distances on a graph built straight
  from the map text (``tests.oracle``), not the Q-table's cost-to-go.
* Optimal costs come from a brute-force search over joint configurations,
  written here (``joint_optimum``).
* The hand-made hard cases are scenario files in ``tests/scenarios/cases``;
  each says what it is about and why its cost bound is what it is.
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

from envs.errors import MapError
from envs.generate import kiva_layout, kiva_text
from envs.maps import Warehouse, load_map, parse_map
from envs.warehouse_v0 import parallel_env
from fleet.sim import SchedulerPolicy, goal_table, simulate
from planners.qlearning import QTable, train
from planners.scheduler import LifelongScheduler, Plan, Scheduler, UnsolvableError
from planners.validate import validate_paths
from tests.oracle import grid_graph, passable_cells

SEED_TEXT = resources.files("envs").joinpath("data", "seed.map").read_text()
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
    """The least sum of costs, a robot's cost being the time of its last arrival
    at its goal; ``None`` if no plan exists.

    A* over joint states ``(cells, finished)``: ``finished`` flags robots that
    stay at their goal for ever (a finished robot never moves and blocks its
    cell). A robot at its goal may become finished at any step. One step moves
    every unfinished robot to a 4-neighbour or keeps it in place, with no two
    robots in one cell and no two exchanging cells (following and rotations
    are allowed, as the validator allows them), and costs the number of
    unfinished robots. The heuristic, the sum of BFS distances of the
    unfinished robots, is consistent: one step lowers it by at most the
    step's cost.
    """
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
        """Every way of marking robots that are at their goal as finished."""
        at_goal = [i for i in range(n) if not done >> i & 1 and cells[i] == goals[i]]
        for k in range(len(at_goal) + 1):
            for chosen in itertools.combinations(at_goal, k):
                yield done | sum(1 << i for i in chosen)

    def steps(cells, done):
        """Every joint next configuration: no vertex conflict, no swap."""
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
    """A lower bound for robots that all have to pass one cell ``cut``: each is
    there at its own time step, no earlier than its BFS distance to it, and
    then still needs its BFS distance from it to its goal."""
    g = grid_graph(text)
    h = g.copy()
    h.remove_node(cut)
    for s, t in zip(starts, goals, strict=True):
        assert not nx.has_path(h, s, t), f"{cut} does not separate {s} from {t}"
    earliest = sorted(nx.shortest_path_length(g, s, cut) for s in starts)
    times: list[int] = []
    for a in earliest:
        times.append(max(a, times[-1] + 1) if times else a)
    return sum(times) + sum(nx.shortest_path_length(g, cut, t) for t in goals)


def test_joint_optimum_on_hand_solved_cases():
    # one robot: its BFS distance; robots already home: 0
    assert joint_optimum("....\n.@..\n", [(0, 0)], [(1, 3)]) == 4
    assert joint_optimum("...\n", [(0, 0), (0, 2)], [(0, 0), (0, 2)]) == 0
    # two robots in a corridor cannot pass each other; a 2 x 2 block lets them
    assert joint_optimum("...\n", [(0, 0), (0, 2)], [(0, 2), (0, 0)]) is None
    assert joint_optimum("..\n..\n", [(0, 0), (1, 1)], [(1, 1), (0, 0)]) == 4
    # a robot at its goal in the other's way steps into the siding and back (2),
    # the other follows it and goes on (2)
    assert joint_optimum("...\n@.@\n", [(0, 1), (0, 0)], [(0, 1), (0, 2)]) == 2 + 2
    # without the siding, robots keep their order along the corridor: no plan
    assert joint_optimum("...\n", [(0, 1), (0, 0)], [(0, 1), (0, 2)]) is None
    # a swap is not allowed: two robots on two cells can never exchange them
    assert joint_optimum("..\n", [(0, 0), (0, 1)], [(0, 1), (0, 0)]) is None
    # but a rotation of four is: one step each
    assert joint_optimum("..\n..\n", [(0, 0), (0, 1), (1, 1), (1, 0)], [(0, 1), (1, 1), (1, 0), (0, 0)]) == 4
    # a goal in another part of the map
    assert joint_optimum(".@.\n", [(0, 0)], [(0, 2)]) is None


def test_bottleneck_bound_by_hand():
    # (1, 1) is the only way between the cell (1, 0) and the room on the right.
    # Robot A (1, 0) -> (1, 2) is 1 step from the cut, robot B (0, 2) -> (1, 0)
    # is 2 steps from it: they are there at t=1 and t=2 at the earliest, and
    # each has 1 step to go from there.
    text = "@@...\n.....\n@@...\n"
    assert bottleneck_bound(text, (1, 1), [(1, 0), (0, 2)], [(1, 2), (1, 0)]) == (1 + 1) + (2 + 1)
    # two robots 1 step from the cut: one of them is there a step later
    assert bottleneck_bound(text, (1, 1), [(1, 0), (1, 2)], [(1, 3), (1, 0)]) == (1 + 2) + (2 + 1)


# ============================================================ instances
def _text(rows: list[list[str]]) -> str:
    return "\n".join("".join(r) for r in rows) + "\n"


def _region(text: str, biconnected: bool) -> list[Cell]:
    """The largest 4-connected passable region; with ``biconnected``, the largest
    biconnected one that is not a simple cycle (on which any robots with at least
    two free cells can reach any goals: Kornhauser, Miller and Spirakis 1984)."""
    g = grid_graph(text)
    if biconnected:
        parts = [set(b) for b in nx.biconnected_components(g)]
        parts = [b for b in parts if g.subgraph(b).number_of_edges() > len(b)]
    else:
        parts = [set(c) for c in nx.connected_components(g)]
    return sorted(max(parts, key=len)) if parts else []


@st.composite
def instances(draw, max_side: int, robots: tuple[int, int], biconnected: bool):
    """(map text, starts, goals): random obstacles, then everything outside the
    largest region turned into shelves; distinct starts and distinct goals in it."""
    h = draw(st.integers(2, max_side))
    w = draw(st.integers(3, max_side))
    density = draw(st.integers(0, 4))  # tenths of the cells are obstacles
    noise = draw(st.lists(st.integers(0, 9), min_size=h * w, max_size=h * w))
    rows = [["@" if noise[r * w + c] < density else "." for c in range(w)] for r in range(h)]
    region = _region(_text(rows), biconnected)
    low, high = robots
    if len(region) < low + 2:  # too little room: the open grid (never a cycle, as w >= 3)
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


def plan_for(text: str, starts, goals, seed: int = 0, time_limit: float = 30.0) -> tuple[Warehouse, Plan]:
    w = parse_map(text)
    table = train(w, goals, mode="sweep", until_optimal=True)
    return w, Scheduler(w, table, seed=seed).solve(starts, goals, time_limit=time_limit)


def check_plan(w: Warehouse, text: str, plan: Plan, starts, goals) -> int:
    """Everything a solved plan must satisfy; returns its sum of costs as
    computed here from the paths."""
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
@settings(max_examples=200, deadline=None)
@given(instances(max_side=12, robots=(1, 8), biconnected=True))
def test_random_instances_are_solved_validly(instance):
    text, starts, goals = instance
    w, plan = plan_for(text, starts, goals, time_limit=10.0)
    check_plan(w, text, plan, starts, goals)


# ========================================================== brute force
#: Worst sum of costs over the brute-force optimum allowed on one instance.
#: Measured when this was written, 2 robots (maps up to 8 x 8) / 3 robots (up
#: to 6 x 6): on 1478 / 1470 solvable instances drawn by ``instances`` below,
#: 96 % / 90 % exactly optimal, 99th percentile 1.45 / 1.69, worst 1.67 / 2.79;
#: on 1403 / 1255 drawn by numpy from another mix of sizes and densities,
#: 95 % / 77 % exactly optimal, 99th percentile 1.43 / 1.93, worst 2.2 / 2.7.
WORST_RATIO = {2: 3.0, 3: 3.5}


def check_against_optimum(text: str, starts, goals) -> float | None:
    """The plan's sum of costs over the optimum (1.0 when both are 0), or None
    for an instance that no plan solves (which the scheduler must not claim to
    solve either)."""
    opt = joint_optimum(text, starts, goals)
    w, plan = plan_for(text, starts, goals, time_limit=5.0)
    if opt is None:
        assert not plan.solved, "a plan for an instance that the brute force proves unsolvable"
        assert plan.reason.startswith("no plan exists: all ") and "reachable configurations explored" in plan.reason
        return None
    soc = check_plan(w, text, plan, starts, goals)
    assert soc >= opt
    assert soc <= WORST_RATIO[len(starts)] * opt
    return soc / opt if opt else 1.0


@settings(max_examples=200, deadline=None)
@given(instances(max_side=8, robots=(2, 2), biconnected=False))
def test_two_robots_against_the_brute_force_optimum(instance):
    check_against_optimum(*instance)


@settings(max_examples=200, deadline=None)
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


@pytest.mark.parametrize(
    "n, side, optimal_share, mean, p90", [(2, 8, 0.88, 1.05, 1.1), (3, 6, 0.65, 1.15, 1.5)]
)
def test_how_close_to_optimal_on_a_fixed_sample(n, side, optimal_share, mean, p90):
    """On 150 fixed instances: most plans exactly optimal, few far from it.
    (Measured when written: 2 robots 147 solvable, 95 % optimal, mean ratio
    1.011, 90th percentile 1.0; 3 robots 144 solvable, 76 % optimal, mean
    1.079, 90th percentile 1.22.)"""
    ratios = []
    for text, starts, goals in _seeded_instances(np.random.default_rng(2024 + n), 150, n, side):
        r = check_against_optimum(text, starts, goals)
        if r is not None:
            ratios.append(r)
    ratios = np.array(ratios)
    assert len(ratios) >= 120  # most drawn instances are solvable
    assert (ratios == 1.0).mean() >= optimal_share
    assert ratios.mean() <= mean
    assert np.quantile(ratios, 0.9) <= p90


@st.composite
def lanes(draw):
    """Robots that never interact: an open grid cut into vertical strips, one per
    robot, each robot's start and goal in its own strip. Shortest routes on an
    open grid stay in the start-goal rectangle, so they never meet."""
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
    soc = check_plan(w, text, plan, starts, goals)
    lb = bfs_lower_bound(text, starts, goals)
    if len(starts) <= 3:
        assert joint_optimum(text, starts, goals) == lb
    assert soc == lb


def test_optimal_when_robots_only_cross_at_different_times():
    # Robot 0 crosses robot 1's row well before robot 1 gets there.
    text = ".....\n.....\n.....\n.....\n"
    starts, goals = [(0, 2), (3, 0)], [(3, 2), (3, 4)]
    w, plan = plan_for(text, starts, goals)
    assert check_plan(w, text, plan, starts, goals) == joint_optimum(text, starts, goals) == 3 + 4


# ========================================================= hard cases
def read_case(path: Path) -> dict:
    """A scenario file: ``#`` comments (what the case is about), ``optimum N``
    (checked against the brute force), ``max_cost N``, ``bottleneck R,C``
    (a cell every robot must pass), ``map NAME`` (a built-in map) or ``map``
    followed by the rows, and one ``robot R,C R,C`` (start, goal) per robot."""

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
    assert case["about"] and case["starts"] and "max_cost" in case, path.name
    return case


CASE_FILES = sorted(CASES.glob("*.case"))


def test_the_hard_cases_are_there():
    assert {p.stem for p in CASE_FILES} >= {
        "head_on_corridor_siding",
        "rotate_three_in_loop",
        "parked_on_route",
        "dead_end_goal",
        "seed_map_to_packaging",
    }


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
    # The bound holds whatever the tie-breaking seed.
    for seed in range(5):
        t0 = time.perf_counter()
        plan = Scheduler(w, table, seed=seed).solve(starts, goals, time_limit=10.0)
        assert time.perf_counter() - t0 < 5.0
        soc = check_plan(w, text, plan, starts, goals)
        assert lower <= soc <= case["max_cost"], (seed, soc)


# ========================================================== unsolvable
def test_two_robots_with_one_goal_are_reported_at_once():
    text = ".....\n.....\n"
    w = parse_map(text)
    table = train(w, [(1, 4), (0, 4)], mode="sweep", until_optimal=True)
    t0 = time.perf_counter()
    with pytest.raises(UnsolvableError, match=r"^robots 0 and 2 have the same goal \(1, 4\): no plan can solve it$"):
        Scheduler(w, table).solve([(0, 0), (0, 1), (0, 2)], [(1, 4), (0, 4), (1, 4)])
    with pytest.raises(UnsolvableError, match=r"^robots 0 and 1 have the same start \(0, 0\): no plan can solve it$"):
        Scheduler(w, table).solve([(0, 0), (0, 0)], [(1, 4), (0, 4)])
    assert time.perf_counter() - t0 < 1.0


def test_a_goal_in_another_part_of_the_map_is_reported_at_once():
    text = "..@..\n..@..\n"  # two rooms, nothing between them
    w = parse_map(text)
    # train() refuses such a map outright, naming the cells cut off ...
    with pytest.raises(MapError, match=r"4 passable cell\(s\) cannot reach goal \(0, 4\)"):
        train(w, [(0, 4)], mode="sweep", until_optimal=True)
    # ... and the scheduler checks it itself, before using its table (here one
    # built by hand: the scheduler must report the instance, not look up routes).
    goals = [(1, 1), (0, 4)]
    ids = [w.cell_id(g) for g in goals]
    table = QTable(w, ids, np.zeros((len(ids), w.n_cells, 4)), hyper=None)
    t0 = time.perf_counter()
    with pytest.raises(
        UnsolvableError,
        match=r"^robot 1 cannot reach its goal \(0, 4\) from \(1, 0\): they are in separate parts of the map$",
    ):
        Scheduler(w, table).solve([(0, 0), (1, 0)], goals)
    assert time.perf_counter() - t0 < 1.0


def test_a_swap_in_a_dead_corridor_is_not_solved_and_not_looped_on():
    # No plan solves it (the brute force agrees), but there is no error to raise up front,
    # so the scheduler has to prove it by itself (LaCAM exhausts the configurations).
    text = "....\n"
    starts, goals = [(0, 0), (0, 3)], [(0, 3), (0, 0)]
    assert joint_optimum(text, starts, goals) is None
    t0 = time.perf_counter()
    _, plan = plan_for(text, starts, goals, time_limit=5.0)
    assert time.perf_counter() - t0 < 5.5
    assert not plan.solved and plan.sum_of_costs == 0
    assert plan.reason.startswith("no plan exists: all ")


# ============================================================ lifelong
def check_trajectory(text: str, trajectory: list[list[Cell]]) -> None:
    """A checker of its own (not planners.validate): every robot on a passable
    cell of the text, moving at most one cell per step, no two in one cell,
    no two exchanging cells."""
    free = set(passable_cells(text))
    for t, cells in enumerate(trajectory):
        assert all(c in free for c in cells), t
        assert len(set(cells)) == len(cells), f"vertex conflict at t={t}"
        if t == 0:
            continue
        before = trajectory[t - 1]
        where = {c: i for i, c in enumerate(before)}
        for i, (a, b) in enumerate(zip(before, cells, strict=True)):
            assert abs(a[0] - b[0]) + abs(a[1] - b[1]) <= 1, f"robot {i} jumps at t={t}"
            j = where.get(b)
            assert not (a != b and j is not None and j != i and cells[j] == a), f"swap at t={t}"


def run_lifelong(w: Warehouse, robots: int, steps: int, seed: int, starts: str):
    """The lifelong loop as ``fleet.sim.simulate`` runs it, keeping what it
    hides: the trajectory and the steps at which each robot finished a task."""
    env = parallel_env(map=w, n_robots=robots, tasks="endpoints", starts=starts, max_cycles=steps, shelves="block")
    scheduler = LifelongScheduler(w, goal_table(w, "endpoints"), seed=seed)
    obs, infos = env.reset(seed=seed)
    names = list(env.possible_agents)
    trajectory = [[tuple(int(v) for v in obs[a]["cell"]) for a in names]]
    finished: dict[str, list[int]] = {a: [] for a in names}
    collided = 0
    policy = SchedulerPolicy(w, scheduler, names)
    while env.agents:
        obs, rewards, _, _, infos = env.step(policy(obs, infos))
        t = len(trajectory)
        for a in names:
            if rewards[a] > 0:
                finished[a].append(t)
            collided += bool(infos[a]["collided"])
        trajectory.append([tuple(int(v) for v in obs[a]["cell"]) for a in names])
    return trajectory, finished, collided


def longest_wait(finished: list[int], steps: int) -> int:
    """The longest stretch of steps without a finished task, from t=0 to the end."""
    marks = [0, *finished, steps]
    return max(b - a for a, b in itertools.pairwise(marks))


KIVA = kiva_layout(blocks=(3, 2), shelf=(1, 6))
TEXTS = {"seed": SEED_TEXT, KIVA.name: kiva_text(blocks=(3, 2), shelf=(1, 6))}
RUNS = {  # map, robots, seed, starts
    "seed-0": ("seed", 6, 0, "random"),
    "seed-1": ("seed", 6, 1, "random"),
    "seed-2": ("seed", 6, 2, "random"),
    "seed-3": ("seed", 6, 3, "random"),
    "kiva-0": (KIVA, 12, 0, "homes"),
    "kiva-1": (KIVA, 12, 1, "homes"),
}
STEPS = 300


@pytest.mark.parametrize("run", list(RUNS))
def test_lifelong_runs_without_collisions(run):
    spec, robots, seed, starts = RUNS[run]
    w = load_map(spec)
    trajectory, finished, collided = run_lifelong(w, robots, STEPS, seed, starts)
    assert len(trajectory) == STEPS + 1
    assert collided == 0
    check_trajectory(TEXTS[w.name], trajectory)
    # simulate() runs the same loop and validates it with planners.validate
    result = simulate(spec, robots=robots, steps=STEPS, tasks="endpoints", starts=starts, seed=seed)
    assert result.collisions == 0 and result.steps == STEPS
    assert result.tasks_completed == sum(len(f) for f in finished.values())
    # every robot finishes tasks
    assert all(len(f) >= 1 for f in finished.values()), {a: len(f) for a, f in finished.items()}


@pytest.mark.parametrize(
    "run",
    list(RUNS),
)
def test_lifelong_no_robot_waits_long_for_a_task(run):
    """The fleet is never stalled: every robot finishes a task in every 150
    steps (the seed map's longest route is 20 steps, the layout's 31)."""
    spec, robots, seed, starts = RUNS[run]
    _, finished, _ = run_lifelong(load_map(spec), robots, STEPS, seed, starts)
    waits = {a: longest_wait(f, STEPS) for a, f in finished.items()}
    assert max(waits.values()) <= 150, waits



def test_lifelong_dead_end_standoff_is_broken():
    """Regression for the starving runs, reduced: robot 0 in the dead end (9, 10)
    of the seed map must get out past robot 1, which waits at (9, 9) to enter
    (9, 10); two more robots shuttle along rows 1 and 7 (making progress, so
    the fleet never counts as stuck)."""
    w = load_map("seed")
    table = goal_table(w, "endpoints")
    cid = w.cell_id
    shuttle = {2: [cid((1, 1)), cid((1, 9))], 3: [cid((7, 1)), cid((7, 9))]}
    for seed in (0, 2):  # seeds whose tie-breaking gives robot 1 the higher priority
        scheduler = LifelongScheduler(w, table, seed=seed)
        cells = [cid((9, 10)), cid((9, 9)), cid((1, 1)), cid((7, 1))]
        goals = [cid((7, 5)), cid((9, 10)), shuttle[2][1], shuttle[3][1]]
        left = False
        for _ in range(150):
            cells = scheduler.step(cells, goals)
            left = left or cells[0] != cid((9, 10))
            for i in (2, 3):
                if cells[i] == goals[i]:
                    goals[i] = shuttle[i][0] if goals[i] == shuttle[i][1] else shuttle[i][1]
        assert left, f"seed {seed}: robot 0 never left (9, 10) in 150 steps"


def test_lifelong_is_deterministic():
    for spec, robots, seed, starts in (RUNS["seed-2"], RUNS["kiva-0"]):
        w = load_map(spec)
        first = run_lifelong(w, robots, 120, seed, starts)
        assert run_lifelong(w, robots, 120, seed, starts) == first
        a = simulate(spec, robots=robots, steps=120, tasks="endpoints", starts=starts, seed=seed)
        b = simulate(spec, robots=robots, steps=120, tasks="endpoints", starts=starts, seed=seed)
        assert (a.tasks_completed, a.stats) == (b.tasks_completed, b.stats)
    # and another seed gives another rollout
    w = load_map("seed")
    assert run_lifelong(w, 6, 120, 2, "random")[0] != run_lifelong(w, 6, 120, 3, "random")[0]

