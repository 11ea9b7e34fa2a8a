"""LaCAM (``fleet.planners.lacam``), against oracles that share no code with it.

* Plans are checked by ``fleet.planners.validate.validate_paths``, on (row, col)
  cells taken from the map text (``tests.oracle.passable_cells``), not from
  the project's parser.
* Solvability comes from a brute-force breadth-first search over joint
  configurations written here (``reachable``), on moves read from the map
  text: LaCAM must solve exactly the instances it can solve, and when it
  proves an instance unsolvable it must have explored exactly the
  configurations the brute force reaches.
* The refined plan's cost is compared with a brute-force Dijkstra over joint
  configurations in LaCAM*'s cost (``least_loss``).
"""

from __future__ import annotations

import heapq
import itertools
import time

import numpy as np
import pytest

from fleet.envs.maps import parse_map
from fleet.envs.scenarios import read_scen
from fleet.planners.bfs import distance_table
from fleet.planners.lacam import LaCAMError, NoSolution, lacam
from fleet.planners.validate import validate_paths
from tests.oracle import SHELF_LETTERS, grid_rows, passable_cells

Cell = tuple[int, int]


# ================================================================ helpers
def pool_of(w, goal_ids) -> tuple[np.ndarray, np.ndarray]:
    """A distance pool in the route tables' contract: one row per distinct
    goal, ``iinfo.max`` where a cell cannot reach it."""
    uniq, rows = np.unique(np.asarray(goal_ids), return_inverse=True)
    d = distance_table(w, uniq)
    return np.where(d < 0, np.iinfo(np.int32).max, d).astype(np.int32), rows


def solve(text: str, starts: list[Cell], goals: list[Cell], **kw) -> np.ndarray | None:
    w = parse_map(text)
    s = [w.cell_id(c) for c in starts]
    g = [w.cell_id(c) for c in goals]
    pool, rows = pool_of(w, g)
    return lacam(w.neighbors, s, g, pool, rows, **kw)


def check(text: str, configs: np.ndarray, starts: list[Cell], goals: list[Cell]) -> list[list[Cell]]:
    """The plan as per-robot (row, col) paths, checked by the validator; from
    the starts to the goals."""
    cells = passable_cells(text)
    assert configs.ndim == 2 and configs.shape[1] == len(starts)
    paths = [[cells[c] for c in configs[:, i].tolist()] for i in range(len(starts))]
    assert validate_paths(parse_map(text), paths) == len(configs) - 1
    assert [p[0] for p in paths] == list(starts)
    assert [p[-1] for p in paths] == list(goals)
    return paths


def moves(text: str) -> dict[Cell, list[Cell]]:
    """Each passable cell's options (stay or a 4-neighbour), from the text."""
    rows = grid_rows(text)
    out = {}
    for r, c in passable_cells(text):
        out[r, c] = [(r, c)] + [
            (r + dr, c + dc)
            for dr, dc in ((-1, 0), (0, 1), (1, 0), (0, -1))
            if 0 <= r + dr < len(rows) and 0 <= c + dc < len(rows[0]) and rows[r + dr][c + dc] not in SHELF_LETTERS
        ]
    return out


def steps(options: dict[Cell, list[Cell]], q: tuple[Cell, ...]):
    """Every joint next configuration: no two robots in one cell, no two exchanging cells."""
    for nxt in itertools.product(*(options[c] for c in q)):
        if len(set(nxt)) < len(nxt):
            continue
        if any(nxt[i] == q[j] and nxt[j] == q[i] for i in range(len(q)) for j in range(i)):
            continue
        yield nxt


def reachable(text: str, starts: list[Cell]) -> set[tuple[Cell, ...]]:
    """Every joint configuration reachable from ``starts`` (breadth-first)."""
    options = moves(text)
    seen = {tuple(starts)}
    frontier = [tuple(starts)]
    while frontier:
        nxt = []
        for q in frontier:
            for p in steps(options, q):
                if p not in seen:
                    seen.add(p)
                    nxt.append(p)
        frontier = nxt
    return seen


def least_loss(text: str, starts: list[Cell], goals: list[Cell]) -> int | None:
    """The least total, over steps, of robots not resting at their goals
    (LaCAM*'s cost: a step costs the robots that are away from their goals
    before or after it), by Dijkstra over joint configurations."""
    options = moves(text)
    start, goal = tuple(starts), tuple(goals)
    best = {start: 0}
    heap = [(0, start)]
    while heap:
        cost, q = heapq.heappop(heap)
        if q == goal:
            return cost
        if best[q] < cost:
            continue
        for p in steps(options, q):
            c = cost + sum(1 for a, b, g in zip(q, p, goal, strict=True) if a != g or b != g)
            if c < best.get(p, 1 << 60):
                best[p] = c
                heapq.heappush(heap, (c, p))
    return None


def loss(paths: list[list[Cell]], goals: list[Cell]) -> int:
    """LaCAM*'s cost of a plan, from its paths."""
    return sum(
        sum(1 for a, b in itertools.pairwise(path) if a != g or b != g) for path, g in zip(paths, goals, strict=True)
    )


def random_instance(rng: np.random.Generator, robots: int, max_cells: int):
    """A random grid of 2-4 rows and 2-5 columns with random shelves, and
    ``robots`` distinct starts and goals on its free cells."""
    while True:
        h, w = int(rng.integers(2, 5)), int(rng.integers(2, 6))
        grid = np.where(rng.random((h, w)) < 0.3, "@", ".")
        text = "\n".join("".join(row) for row in grid) + "\n"
        free = passable_cells(text)
        if robots + 1 <= len(free) <= max_cells:
            break
    pick = lambda: [free[k] for k in rng.choice(len(free), robots, replace=False)]  # noqa: E731
    return text, pick(), pick()


def maze(rng: np.random.Generator, k: int) -> str:
    """A (2k+1) x (2k+1) perfect maze of one-cell corridors (randomised
    depth-first carving): a tree, so robots pass each other only at forks."""
    n = 2 * k + 1
    grid = np.full((n, n), "@")
    stack = [(0, 0)]
    grid[1, 1] = "."
    seen = {(0, 0)}
    while stack:
        r, c = stack[-1]
        nxt = [
            (r + dr, c + dc)
            for dr, dc in ((-1, 0), (0, 1), (1, 0), (0, -1))
            if 0 <= r + dr < k and 0 <= c + dc < k and (r + dr, c + dc) not in seen
        ]
        if not nxt:
            stack.pop()
            continue
        rr, cc = nxt[int(rng.integers(len(nxt)))]
        grid[2 * rr + 1, 2 * cc + 1] = grid[r + rr + 1, c + cc + 1] = "."
        seen.add((rr, cc))
        stack.append((rr, cc))
    return "\n".join("".join(row) for row in grid) + "\n"


# ====================================================== corridors, sidings
SIDING = ".........\n@@@@.@@@@\n"


@pytest.mark.parametrize("seed", range(5))
def test_a_head_on_swap_in_a_corridor_goes_through_the_siding(seed):
    starts, goals = [(0, 0), (0, 8)], [(0, 8), (0, 0)]
    configs = solve(SIDING, starts, goals, seed=seed)
    paths = check(SIDING, configs, starts, goals)
    assert any((1, 4) in p for p in paths)


def test_three_robots_swap_through_two_sidings():
    text = "...........\n@@.@@@@@.@@\n"
    starts, goals = [(0, 0), (0, 5), (0, 10)], [(0, 10), (0, 0), (0, 5)]
    assert tuple(goals) in reachable(text, starts)
    for seed in range(3):
        check(text, solve(text, starts, goals, seed=seed), starts, goals)


def test_a_swap_in_a_corridor_without_siding_has_no_solution():
    text = "....\n"
    starts, goals = [(0, 0), (0, 3)], [(0, 3), (0, 0)]
    space = reachable(text, starts)
    assert tuple(goals) not in space and len(space) == 6
    t0 = time.perf_counter()
    with pytest.raises(NoSolution, match=r"^no plan exists: all 6 reachable configurations explored$"):
        solve(text, starts, goals)
    assert time.perf_counter() - t0 < 1.0


def test_a_goal_cut_off_from_its_start_has_no_solution_at_once():
    text = "..@..\n..@..\n"
    t0 = time.perf_counter()
    with pytest.raises(NoSolution, match=r"^no plan exists: robot 1's goal 3 is cut off from its start 4$"):
        solve(text, [(0, 0), (1, 0)], [(1, 1), (0, 4)])
    assert time.perf_counter() - t0 < 1.0


def test_robots_already_at_their_goals_need_no_step():
    configs = solve(SIDING, [(0, 0), (1, 4)], [(0, 0), (1, 4)])
    assert configs.tolist() == [[0, 9]]


# ======================================================== brute force
@pytest.mark.parametrize("robots, max_cells, count", [(2, 20, 300), (3, 11, 150)])
def test_random_small_instances_are_solved_exactly_when_a_plan_exists(robots, max_cells, count):
    rng = np.random.default_rng(2023 + robots)
    solved = exhausted = 0
    for _ in range(count):
        text, starts, goals = random_instance(rng, robots, max_cells)
        space = reachable(text, starts)
        if tuple(goals) in space:
            check(text, solve(text, starts, goals, seed=int(rng.integers(1000))), starts, goals)
            solved += 1
            continue
        with pytest.raises(NoSolution, match=r"^no plan exists: ") as err:
            solve(text, starts, goals)
        message = str(err.value)
        if "cut off" not in message:
            # exhausted: every configuration the brute force reaches, and no other
            assert message.endswith(f"all {len(space)} reachable configurations explored"), (text, message)
            exhausted += 1
    assert solved > count // 4 and exhausted > 10  # every kind was drawn


# ========================================================= refinement
@pytest.mark.parametrize(
    "text, starts, goals",
    [
        (".......\n@@@.@@@\n", [(0, 0), (0, 6)], [(0, 6), (0, 0)]),
        (".....\n@@.@@\n@@.@@\n@@.@@\n", [(0, 1), (3, 2), (2, 2)], [(3, 2), (0, 4), (0, 0)]),
        ("....\n.@@.\n....\n", [(0, 0), (0, 1), (0, 2)], [(1, 3), (2, 2), (1, 0)]),
    ],
    ids=["head-on-siding", "dead-end-goal", "loop"],
)
def test_refinement_reaches_the_least_cost(text, starts, goals):
    best = least_loss(text, starts, goals)
    assert best is not None
    for seed in range(5):
        first = check(text, solve(text, starts, goals, seed=seed, refine=0), starts, goals)
        refined = check(text, solve(text, starts, goals, seed=seed, refine=1 << 20), starts, goals)
        assert best <= loss(refined, goals) <= loss(first, goals)
        assert loss(refined, goals) == best, seed


# ======================================================== larger maps
def test_a_maze_of_one_cell_corridors():
    rng = np.random.default_rng(7)
    text = maze(rng, 15)  # 31 x 31
    free = passable_cells(text)
    pick = lambda: [free[k] for k in rng.choice(len(free), 25, replace=False)]  # noqa: E731
    starts, goals = pick(), pick()
    t0 = time.perf_counter()
    configs = solve(text, starts, goals, deadline=time.perf_counter() + 20.0)
    assert configs is not None and time.perf_counter() - t0 < 5.0
    check(text, configs, starts, goals)


def test_a_movingai_instance(shared_map):
    text = shared_map("random-32-32-10.map").read_text()
    agents = read_scen(shared_map("random-32-32-10-random-1.scen"))[:200]
    starts, goals = [a.start for a in agents], [a.goal for a in agents]
    configs = solve(text, starts, goals, deadline=time.perf_counter() + 20.0)
    check(text, configs, starts, goals)


# ========================================================= determinism
def test_one_seed_gives_one_plan():
    rng = np.random.default_rng(3)
    text = maze(rng, 8)
    free = passable_cells(text)
    starts = [free[k] for k in rng.choice(len(free), 12, replace=False)]
    goals = [free[k] for k in rng.choice(len(free), 12, replace=False)]
    for seed in (0, 1):
        a = solve(text, starts, goals, seed=seed, refine=1 << 14)
        b = solve(text, starts, goals, seed=seed, refine=1 << 14)
        assert np.array_equal(a, b)


def test_a_passed_deadline_returns_none():
    # Three robots on a 40-cell line cannot reorder: about 10,000 configurations
    # to exhaust before NoSolution, far more work than one look at the clock.
    text = "." * 40 + "\n"
    starts, goals = [(0, 0), (0, 20), (0, 39)], [(0, 39), (0, 0), (0, 20)]
    t0 = time.perf_counter()
    assert solve(text, starts, goals, deadline=time.perf_counter()) is None
    assert time.perf_counter() - t0 < 1.0


def test_a_deadline_after_the_first_solution_keeps_it():
    starts, goals = [(0, 0), (0, 8)], [(0, 8), (0, 0)]
    configs = solve(SIDING, starts, goals, deadline=time.perf_counter(), refine=1 << 40)
    check(SIDING, configs, starts, goals)


def _crowd_instance():
    """80 robots on an open 16 x 16 square: LaCAM* there refines for far longer than a test runs."""
    text = "\n".join(["." * 16] * 16)
    free = passable_cells(text)
    pick = np.random.default_rng(2).permutation(len(free))
    return text, [free[k] for k in pick[:80]], [free[k] for k in pick[80:160]]


def test_refinement_stops_at_its_deadline_or_a_raised_flag_with_the_best_plan():
    """With unbounded work, refinement ends at ``refine_deadline`` or when ``stop``
    is raised, and hands back a plan no costlier than the first one, which
    ``on_first`` was shown once."""
    text, starts, goals = _crowd_instance()
    firsts = []
    configs = solve(text, starts, goals, refine=1 << 60, refine_deadline=time.perf_counter() + 0.5,
                    on_first=firsts.append)
    refined = check(text, configs, starts, goals)
    assert len(firsts) == 1
    first = check(text, firsts[0], starts, goals)
    assert loss(refined, goals) <= loss(first, goals)
    # a raised flag ends it at the next look at the clock
    configs = solve(text, starts, goals, refine=1 << 60, stop=np.ones(1, np.int8))
    check(text, configs, starts, goals)


def test_a_raised_flag_before_the_first_solution_returns_none():
    text = "." * 40 + "\n"  # as above: far more work than one look at the clock
    starts, goals = [(0, 0), (0, 20), (0, 39)], [(0, 39), (0, 0), (0, 20)]
    assert solve(text, starts, goals, stop=np.ones(1, np.int8)) is None


def test_refinement_stops_before_its_nodes_outgrow_the_memory_cap(monkeypatch):
    """A cap below one doubling of the node arrays: the first plan comes back
    without refinement, unbounded work notwithstanding."""
    import fleet.planners.lacam as module

    text, starts, goals = _crowd_instance()
    monkeypatch.setattr(module, "REFINE_BYTES", 1)
    t0 = time.perf_counter()
    configs = solve(text, starts, goals, refine=1 << 60)
    check(text, configs, starts, goals)
    assert time.perf_counter() - t0 < 30.0


def test_memory_running_out_while_refining_hands_back_the_first_solution(monkeypatch):
    """A MemoryError once the first solution exists (LaCAM*'s nodes outgrowing
    what the process may allocate) hands that solution back; one before it
    stands."""
    import fleet.planners.lacam as module

    real = module._search

    def runs_out_after(*args):
        real(*args)  # reports its first solution through on_first
        raise MemoryError("Allocation failed (probably too large).")

    monkeypatch.setattr(module, "_search", runs_out_after)
    starts, goals = [(0, 0), (0, 8)], [(0, 8), (0, 0)]
    firsts = []
    configs = solve(SIDING, starts, goals, refine=1 << 16, on_first=firsts.append)
    check(SIDING, configs, starts, goals)
    assert len(firsts) == 1 and np.array_equal(configs, firsts[0])

    def runs_out_at_once(*args):
        raise MemoryError("Allocation failed (probably too large).")

    monkeypatch.setattr(module, "_search", runs_out_at_once)
    with pytest.raises(MemoryError):
        solve(SIDING, starts, goals, refine=1 << 16)


# ========================================================= bad input
def test_bad_input_is_named():
    w = parse_map(SIDING)
    pool, rows = pool_of(w, [8, 0])
    cases = [
        (
            dict(neighbors=w.neighbors[:, :3]),
            r"^neighbors must be an \(n_cells, 4\) integer array, got shape \(10, 3\) int32$",
        ),
        (dict(starts=[0, 0]), r"^robots 0 and 1 have the same start 0$"),
        (dict(goals=[8, 8], dist_rows=[0, 0]), r"^robots 0 and 1 have the same goal 8$"),
        (dict(starts=[0, 10]), r"^starts\[1\] = 10 is not a cell id \(0\.\.9\)$"),
        (dict(goals=[8]), r"^2 starts but 1 goals$"),
        (dict(dist_rows=[0, 2]), r"^dist_rows\[1\] = 2 is not a row of dist_pool \(0\.\.1\)$"),
        (dict(dist_rows=[0, 1]), r"^robot 0: dist_pool\[0, goal 8\] is 8, expected 0$"),
        (dict(dist_pool=pool.astype(float)), r"^dist_pool must be a 2-D integer array with >= 10 columns"),
        (dict(refine=-1), r"^refine must be a non-negative integer \(robot-steps\), got -1$"),
    ]
    for change, message in cases:
        args = dict(neighbors=w.neighbors, starts=[0, 8], goals=[8, 0], dist_pool=pool, dist_rows=rows)
        args.update(change)
        with pytest.raises(LaCAMError, match=message):
            lacam(**args)
