"""The lifelong scheduler and its parts, against oracles that share no code with them.

* The flat reservation table against a plain dict of ``(t, cell) -> robot``
  and a list of spans, on random operations.
* PIBT's guarantee (no vertex conflict, no swap, moves to neighbours only,
  robots at work fixed) on random configurations, checked by a brute-force
  checker written here from the map text.
* Space-time A* path lengths against networkx BFS over a time-expanded graph
  built here from the map text and the reservations.
* Whole runs through ``fleet.planners.validate`` (its own module) and a checker of
  this file; the same seed gives the same rollout.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from fleet.config import RunConfig
from fleet.envs.generate import kiva_layout
from fleet.envs.maps import load_map, parse_map
from fleet.envs.tasks import EndpointTasks
from fleet.planners.astar import SearchSpace, windowed_astar
from fleet.planners.errors import SchedulerError
from fleet.planners.flat_reservations import FlatReservations
from fleet.planners.lifelong import LifelongScheduler
from fleet.planners.pibt import pibt_step
from fleet.planners.qlearning import train
from fleet.planners.validate import validate_paths
from fleet.sim import goal_table, simulate
from tests.oracle import grid_graph, passable_cells


# =============================================================== helpers
def random_text(rng: np.random.Generator, height: int, width: int, density: float) -> str:
    """A random grid whose shelves are kept off the largest 4-connected region."""
    rows = [["@" if rng.random() < density else "." for _ in range(width)] for _ in range(height)]
    text = "\n".join("".join(r) for r in rows) + "\n"
    g = grid_graph(text)
    keep = max(nx.connected_components(g), key=len) if g.number_of_nodes() else set()
    rows = [["." if (r, c) in keep else "@" for c in range(width)] for r in range(height)]
    return "\n".join("".join(r) for r in rows) + "\n"


def bfs_rows(text: str, goals: list[tuple[int, int]], big: int) -> np.ndarray:
    """``(G, cells)`` networkx BFS distances, ``big`` where unreachable."""
    g = grid_graph(text)
    cells = passable_cells(text)
    out = np.full((len(goals), len(cells)), big, dtype=np.int32)
    for k, goal in enumerate(goals):
        d = nx.single_source_shortest_path_length(g, goal)
        out[k] = [d.get(c, big) for c in cells]
    return out


# ================================================= the reservation table
class DictModel:
    """What the flat table must answer, written as plainly as possible."""

    def __init__(self) -> None:
        self.cells: dict[tuple[int, int], int] = {}
        self.spans: dict[int, tuple[int, int, int]] = {}  # cell -> (from, until, robot)
        self.rank: list[int] | None = None

    def in_span(self, cell: int, t: int) -> int:
        span = self.spans.get(cell)
        return span[2] if span is not None and span[0] <= t <= span[1] else -1

    def holder(self, cell: int, t: int) -> int:
        return self.cells.get((t, cell), self.in_span(cell, t))

    def blocks(self, other: int, robot: int) -> bool:
        """A cell reservation of ``other`` keeps ``robot`` out unless ``other`` comes after it."""
        if other in (-1, robot):
            return False
        return self.rank is None or robot < 0 or self.rank[other] <= self.rank[robot]

    def free(self, cell: int, t: int, robot: int) -> bool:
        if self.blocks(self.cells.get((t, cell), -1), robot):
            return False
        return self.in_span(cell, t) in (-1, robot)  # a span keeps everybody else out

    def move_free(self, u: int, v: int, t: int, robot: int) -> bool:
        if not self.free(v, t + 1, robot):
            return False
        j = self.cells.get((t, v), -1)
        return u == v or not self.blocks(j, robot) or self.cells.get((t + 1, u), -1) != j


@pytest.mark.parametrize("seed", range(8))
def test_flat_table_against_a_dict(seed):
    rng = np.random.default_rng(seed)
    n_cells, horizon, robots = int(rng.integers(1, 40)), int(rng.integers(1, 12)), int(rng.integers(1, 6))
    depth = horizon + int(rng.integers(0, 3))
    table, model, now = FlatReservations(n_cells, depth), DictModel(), 0
    for _ in range(3000):
        cell, t, robot = int(rng.integers(n_cells)), now + int(rng.integers(horizon)), int(rng.integers(robots))
        op = rng.random()
        if op < 0.01:  # time goes on: the steps before ``now`` are forgotten
            now += int(rng.integers(1, 3))
            table.advance(now)
            model.cells = {(ts, c): r for (ts, c), r in model.cells.items() if ts >= now}
        elif op < 0.45:
            ok = table.reserve(cell, t, robot)
            assert ok == ((t, cell) not in model.cells or model.cells[t, cell] == robot)
            model.cells.setdefault((t, cell), robot)
        elif op < 0.85:
            ok = table.release(cell, t, robot)
            assert ok == (model.cells.get((t, cell)) == robot)
            if ok:
                del model.cells[t, cell]
        elif op < 0.87:
            rank = None if rng.random() < 0.3 else rng.permutation(robots).tolist()
            table.set_priorities(rank)
            model.rank = rank
        elif op < 0.94:
            until = t + int(rng.integers(0, 4))
            table.hold(cell, t, until, robot)
            model.spans[cell] = (t, until, robot)
        else:
            table.unhold(cell, robot)
            if cell in model.spans and model.spans[cell][2] == robot:
                del model.spans[cell]
        assert len(table) == len(model.cells)
        u, v, tq, rq = (int(rng.integers(n_cells)), int(rng.integers(n_cells)), now + int(rng.integers(-1, horizon)),
                        int(rng.integers(-1, robots)))
        assert table.holder(u, tq) == model.holder(u, tq)
        other = int(rng.integers(-1, robots))
        assert table.blocks(other, rq) == model.blocks(other, rq)
        assert table.cell_free(u, tq, rq) == model.free(u, tq, rq)
        assert table.move_free(u, v, tq, rq) == model.move_free(u, v, tq, rq)
    assert table.items() == sorted((t, c, r) for (t, c), r in model.cells.items())
    assert all(table.holder(c, t) == model.holder(c, t) for t in range(now - 1, now + depth) for c in range(n_cells))
    last = now + depth - 1
    with pytest.raises(ValueError, match=rf"step {last + 1} is outside the table's steps {now}\.\.{last}"):
        table.reserve(0, now + depth, robot=0)


def test_flat_table_detects_a_swap_from_cells_alone():
    table = FlatReservations(10, depth=4)
    for t, cell in enumerate([3, 4, 5]):  # robot 0 moves 3 -> 4 -> 5
        table.reserve(cell, t, robot=0)
    assert not table.move_free(4, 3, 0, robot=1)  # head-on with robot 0 between t=0 and t=1
    assert not table.move_free(5, 4, 1, robot=1)  # and between t=1 and t=2
    assert not table.move_free(3, 4, 0, robot=1)  # 4 is robot 0's at t=1
    assert table.move_free(2, 3, 0, robot=1)  # following robot 0 into the cell it leaves
    assert table.move_free(4, 3, 0, robot=0)  # its own reservations never block a robot


def test_flat_table_rolls_on_with_time():
    table = FlatReservations(100, depth=5)
    for t in range(5):
        for cell in range(0, 100, 7):
            assert table.reserve(cell, t, robot=cell % 5)
    assert len(table) == 5 * 15
    for now in range(1, 40):  # each step: the oldest layer goes, a new one comes
        table.advance(now)
        assert all(table.holder(cell, now - 1) == -1 for cell in range(100))
        for cell in range(0, 100, 7):
            assert table.holder(cell, now) == cell % 5  # reserved at most 4 steps ago, still there
            assert table.reserve(cell, now + 4, robot=cell % 5)
        assert len(table) == 5 * 15
    table.advance(100)  # a jump past the whole ring
    assert len(table) == 0 and table.items() == []


# ================================================================== PIBT
def check_step(text: str, cells: list[int], nxt: list[int], fixed: list[bool]) -> None:
    """The brute-force checker: each robot to a 4-neighbour in the text or
    stays, fixed robots stay, no two robots in one cell, no two exchanging cells."""
    pos = passable_cells(text)
    g = grid_graph(text)
    n = len(cells)
    for i in range(n):
        a, b = pos[cells[i]], pos[nxt[i]]
        assert a == b or g.has_edge(a, b), f"robot {i} jumps from {a} to {b}"
        assert not fixed[i] or a == b, f"robot {i} is at work and moved"
    assert len(set(nxt)) == n, "vertex conflict"
    for i in range(n):
        for j in range(i + 1, n):
            assert not (nxt[i] == cells[j] and nxt[j] == cells[i] and cells[i] != cells[j]), f"robots {i}, {j} swap"


@pytest.mark.parametrize("seed", range(40))
def test_pibt_never_conflicts_on_random_configurations(seed):
    rng = np.random.default_rng(seed)
    text = random_text(rng, int(rng.integers(2, 9)), int(rng.integers(2, 9)), float(rng.choice([0.0, 0.2, 0.35])))
    w = parse_map(text)
    n_cells = w.n_cells
    n = int(rng.integers(1, n_cells + 1))  # up to a full map
    cells = rng.permutation(n_cells)[:n]
    goals = [passable_cells(text)[int(g)] for g in rng.integers(n_cells, size=3)]
    pool = bfs_rows(text, goals, big=np.iinfo(np.int32).max)
    rows = rng.integers(-1, len(goals), size=n)  # -1: no goal
    nb = w.neighbors
    preferred = np.array([int(rng.choice(nb[c])) if rng.random() < 0.7 else -1 for c in cells])
    preferred[preferred == w.shelf] = -1
    fixed = rng.random(n) < 0.15
    order = rng.permutation(n)
    nxt = pibt_step(nb, cells, pool, rows, order, preferred, fixed, tie=rng.random(n_cells + 1))
    check_step(text, cells.tolist(), nxt.tolist(), fixed.tolist())


def test_pibt_follows_plans_that_agree():
    # Every robot wants a distinct free cell and nobody swaps: everyone gets it.
    text = "......\n......\n......\n"
    w = parse_map(text)
    cells = np.array([w.cell_id((0, 0)), w.cell_id((1, 2)), w.cell_id((2, 5))])
    want = np.array([w.cell_id((0, 1)), w.cell_id((1, 3)), w.cell_id((1, 5))])
    pool = bfs_rows(text, [(0, 0)], big=1 << 20)  # a cost-to-go that disagrees with every plan
    nxt = pibt_step(w.neighbors, cells, pool, [0, 0, 0], [2, 0, 1], want)
    assert nxt.tolist() == want.tolist()


def test_pibt_priority_inheritance_moves_a_robot_out_of_the_way():
    # A corridor with a siding at (1, 1): robot 0 wants to go right through robot 1,
    # which has no goal; robot 1 inherits robot 0's priority and steps on.
    text = ".....\n@.@@@\n"
    w = parse_map(text)
    cells = [w.cell_id((0, 0)), w.cell_id((0, 1))]
    pool = bfs_rows(text, [(0, 4)], big=1 << 20)
    nxt = pibt_step(w.neighbors, cells, pool, [0, -1], [0, 1], preferred=[w.cell_id((0, 1)), -1])
    assert nxt[0] == w.cell_id((0, 1)) and nxt[1] in (w.cell_id((0, 2)), w.cell_id((1, 1)))


def test_pibt_input_is_checked():
    w = parse_map("...\n")
    pool = np.zeros((1, 3), dtype=np.int32)
    with pytest.raises(ValueError, match="distinct cell ids"):
        pibt_step(w.neighbors, [1, 1], pool, [0, 0], [0, 1])
    with pytest.raises(ValueError, match="one entry per robot"):
        pibt_step(w.neighbors, [0, 1], pool, [0], [0, 1])


# ========================================================= space-time A*
def time_expanded_answer(text, start, goal, t0, window, reserved, spans, rank, robot):
    """networkx BFS over the time-expanded graph: the earliest step at which the
    robot can stand on the goal with the goal free the step after (if the goal
    is within ``window`` BFS steps), else ``None`` and the least BFS distance
    to the goal over the cells it can reach at ``t0 + window`` (``None`` if it
    can reach none). A reservation ``reserved[t, cell]`` keeps the robot out
    unless its holder comes after it in ``rank`` (if given); a span
    ``spans[cell] = (from, until, holder)`` always does."""
    g = grid_graph(text)
    pos = passable_cells(text)
    index = {c: i for i, c in enumerate(pos)}

    def blocking(cell, t):
        """The reservation's holder if it keeps the robot out, else -1."""
        j = reserved.get((t, cell), -1)
        if j in (-1, robot) or (rank is not None and rank[j] > rank[robot]):
            return -1
        return j

    def free(cell, t):
        a, b, who = spans.get(cell, (0, -1, -1))
        return blocking(cell, t) == -1 and not (a <= t <= b and who != robot)

    te = nx.DiGraph()
    for t in range(t0, t0 + window):
        for c in pos:
            for d in [c, *g.neighbors(c)]:
                u, v = index[c], index[d]
                if not free(v, t + 1):
                    continue
                j = blocking(v, t)
                if u != v and j != -1 and reserved.get((t + 1, u), -1) == j:
                    continue  # a swap
                te.add_edge((t, u), (t + 1, v))
    te.add_node((t0, start))
    reach = nx.single_source_shortest_path_length(te, (t0, start))
    dist = nx.single_source_shortest_path_length(g, pos[goal])
    if dist.get(pos[start], 1 << 30) <= window:
        arrivals = [t for (t, c) in reach if c == goal and free(goal, t + 1)]
        if arrivals:
            return min(arrivals), None
    ends = [c for (t, c) in reach if t == t0 + window]
    return None, min((dist.get(pos[c], 1 << 30) for c in ends), default=None)


@pytest.mark.parametrize("seed", range(80))
def test_windowed_astar_against_a_time_expanded_bfs(seed):
    rng = np.random.default_rng(100 + seed)
    text = random_text(rng, int(rng.integers(2, 7)), int(rng.integers(3, 8)), float(rng.choice([0.0, 0.25])))
    w = parse_map(text)
    n_cells, pos = w.n_cells, passable_cells(text)
    if n_cells < 3:
        return
    window, t0 = int(rng.integers(1, 9)), int(rng.integers(0, 5))
    start, goal = (int(c) for c in rng.choice(n_cells, 2, replace=False))
    table, reserved, spans = FlatReservations(n_cells, depth=window + 3, now=t0), {}, {}
    robots = int(rng.integers(1, 6))
    for other in range(1, robots):  # other robots' random walks, reserved
        c = int(rng.integers(n_cells))
        for t in range(t0, t0 + window + 3):
            if (t, c) not in reserved and (t, c) != (t0, start):
                table.reserve(c, t, other)
                reserved[t, c] = other
            c = int(rng.choice([c, *[int(v) for v in w.neighbors[c] if v != w.shelf]]))
    if rng.random() < 0.5:  # a robot at work for a while
        c, a = int(rng.integers(n_cells)), t0 + int(rng.integers(1, window + 1))
        if c != start:
            spans[c] = (a, a + int(rng.integers(0, 4)), robots)
            table.hold(c, *spans[c])
    rank = None
    if rng.random() < 0.5:  # priorities: robots after robot 0 do not block it
        rank = rng.permutation(robots + 1).tolist()
        table.set_priorities(rank)
    big = np.iinfo(np.int32).max
    cost = bfs_rows(text, [pos[goal]], big)[0]
    space = SearchSpace(n_cells, window, 100 * window)
    out = np.zeros(window + 1, dtype=np.int32)
    flow = np.zeros(4 * n_cells, dtype=np.int32)
    length = windowed_astar(table.view, np.ascontiguousarray(w.neighbors, dtype=np.int32), cost, big, start, goal,
                            t0, window, 0, flow, 0.0, rng.random(n_cells), 100 * window, space.work, out)
    arrival, least = time_expanded_answer(text, start, goal, t0, window, reserved, spans, rank, robot=0)
    if arrival is None and least is None:
        assert length == -1  # boxed in before the window's end
        return
    assert length > 0
    path = out[:length].tolist()
    assert path[0] == start
    for k in range(length - 1):  # each step a move the reservations allow
        assert table.move_free(path[k], path[k + 1], t0 + k, robot=0)
        assert path[k] == path[k + 1] or pos[path[k + 1]] in grid_graph(text).neighbors(pos[path[k]])
    if arrival is not None:
        assert path[-1] == goal and t0 + length - 1 == arrival
    else:
        assert length == window + 1 and int(cost[path[-1]]) == least


def test_windowed_astar_keeps_out_of_contraflow():
    # Two parallel rows; a robot planned to come the other way along row 0
    # makes row 1 the cheaper way for the same length.
    text = "....\n....\n"
    w = parse_map(text)
    nbr = np.ascontiguousarray(w.neighbors, dtype=np.int32)
    flow = np.zeros(4 * w.n_cells, dtype=np.int32)
    for c in (3, 2, 1):  # moves (0, c) -> (0, c - 1), action 3 (left)
        flow[w.cell_id((0, c)) * 4 + 3] += 1
    cost = bfs_rows(text, [(1, 3)], 1 << 20)[0]
    space = SearchSpace(w.n_cells, 8, 800)
    out = np.zeros(9, dtype=np.int32)
    tie = np.zeros(w.n_cells)
    tie[w.cell_id((0, 1))] = -1.0  # without the flow, row 0 would win the tie
    length = windowed_astar(FlatReservations(w.n_cells, depth=10).view, nbr, cost, 1 << 20, w.cell_id((0, 0)),
                            w.cell_id((1, 3)), 0, 8, 0, flow, 0.5, tie, 800, space.work, out)
    assert [w.cell(c) for c in out[:length]] == [(0, 0), (1, 0), (1, 1), (1, 2), (1, 3)]


# ============================================================ whole runs
def run_steps(w, robots: int, steps: int, seed: int, table=None, **kw):
    """The lifelong loop straight on ``step``: endpoint tasks from
    ``fleet.envs.tasks.EndpointTasks``, random distinct starts; returns the paths."""
    rng = np.random.default_rng(seed)
    tasks = EndpointTasks()
    tasks.reset(w, robots, rng)
    cells = rng.permutation(w.n_cells)[:robots]
    goals = np.array([tasks.assign(i, int(c), rng)[0] for i, c in enumerate(cells)])
    s = LifelongScheduler(w, table or goal_table(w, "endpoints"), seed=seed, **kw)
    paths, done = [cells.tolist()], 0
    for _ in range(steps):
        cells = s.step(cells, goals)
        paths.append(cells.tolist())
        for i in np.flatnonzero(cells == goals).tolist():
            goals[i] = tasks.assign(i, int(cells[i]), rng)[0]
            done += 1
    return [[w.cell(c) for c in p] for p in zip(*paths, strict=True)], done, s


def test_lifelong_run_is_valid_and_productive_on_a_kiva_layout():
    w = load_map(kiva_layout(blocks=(3, 2), shelf=(1, 6)))
    paths, done, s = run_steps(w, 40, 300, seed=0)
    assert validate_paths(w, paths) == 300
    assert done > 100 and s.stats["deadlocks"] == 0


def test_lifelong_run_at_full_density_never_collides():
    # 60 % of the seed map's cells taken: plans break all the time, PIBT keeps it safe.
    w = load_map("seed")
    paths, _, _ = run_steps(w, int(0.6 * w.n_cells), 200, seed=3)
    assert validate_paths(w, paths) == 200


def test_lifelong_pickpack_with_work_times_and_idle_robots():
    # Busy robots (pick and drop times) are held where they stand; idle ones
    # (a slow order stream) get out of the way; simulate() validates the run.
    run = simulate(RunConfig(map="seed", robots=8, steps=300, tasks="pickpack", starts="random", order_rate=900.0,
                             seed=2, pick_time=3.0, drop_time=2.0))
    assert run.collisions == 0 and run.metrics["orders_delivered"] > 5


def test_busy_robots_are_held_and_reported():
    w = load_map("seed")
    s = LifelongScheduler(w, goal_table(w, "endpoints"), seed=0)
    cells = [w.cell_id((5, 0)), w.cell_id((5, 2))]
    goals = [w.cell_id((5, 0)), w.cell_id((5, 9))]
    nxt = s.step(cells, goals, busy=[3, 0])
    assert nxt[0] == cells[0] and s.plan_of(0) == [cells[0]] * 3  # from the next step on: its 3 steps of work
    assert 0 in s.replanned and 1 in s.replanned


def test_work_longer_than_the_window_keeps_others_out():
    # Robot 0 works 45 steps on (5, 5), longer than the 8-step window (and the
    # reservation ring); robot 1, sent there, never plans to enter before the end.
    w = load_map("seed")
    s = LifelongScheduler(w, goal_table(w, "endpoints"), window=8, replan=4, seed=1)
    spot = w.cell_id((5, 5))
    cells, goals = [spot, w.cell_id((5, 0))], [spot, spot]
    for t in range(60):
        busy = [max(0, 45 - t), 0]
        cells = s.step(cells, goals, busy=busy).tolist()
        if t < 45:
            assert cells[0] == spot and cells[1] != spot
        plan = s.plan_of(1)  # from step t + 1 on
        assert all(c != spot for k, c in enumerate(plan) if t + 1 + k <= 45), (t, plan)
        if t == 45:
            goals[0] = w.cell_id((1, 1))  # done: off to a new task
    assert cells[1] == spot  # it got there once the work was done


def test_lifelong_is_deterministic_for_a_seed():
    w = load_map(kiva_layout(blocks=(3, 2), shelf=(1, 6)))
    first = run_steps(w, 30, 150, seed=4)[0]
    assert run_steps(w, 30, 150, seed=4)[0] == first
    assert run_steps(w, 30, 150, seed=5)[0] != first


def test_full_replans_are_spread_over_the_steps():
    # 20 robots on an open grid, each down its own row to the far side: no plan
    # breaks and no goal changes for 16 steps. Half the fleet is planned at the
    # first step, the other half at the second; after that robots are planned
    # only when their plan is ``replan`` steps old, at most n / replan a step.
    w = parse_map("\n".join(["." * 20] * 20) + "\n")
    cells = [w.cell_id((r, 0)) for r in range(20)]
    goals = [w.cell_id((r, 19)) for r in range(20)]
    s = LifelongScheduler(w, train(w, w.cells_of(goals), mode="sweep", until_optimal=True), window=8, replan=4)
    counts = []
    for _ in range(16):
        before = s.stats["robot_replans"]
        cells = s.step(cells, goals)
        counts.append(s.stats["robot_replans"] - before)
    assert counts[:4] == [10, 10, 0, 0]
    assert counts[4:8] == [5, 5, 5, 5] and max(counts[8:]) <= 5  # each robot once in 4 steps
    assert [w.cell(c)[1] for c in cells] == [16] * 20  # nobody waited


def test_lifelong_errors_are_named():
    w = load_map("seed")
    table = goal_table(w, "endpoints")
    with pytest.raises(SchedulerError, match=r"need 1 <= replan <= window, got window=4, replan=8"):
        LifelongScheduler(w, table, window=4, replan=8)
    s = LifelongScheduler(w, table)
    with pytest.raises(SchedulerError, match=r"^2 cells but 1 goals and 2 busy counts$"):
        s.step([0, 1], [2])
    with pytest.raises(SchedulerError, match=r"robot 1's cell id 9999 is not a cell of seed"):
        s.step([0, 9999], [2, 3])
    with pytest.raises(SchedulerError, match=re.escape(f"robots 0 and 2 are both on {w.cell(0)}")):
        s.step([0, 1, 0], [2, 3, 4])
    other = train(parse_map("....\n"), [(0, 3)], mode="sweep", until_optimal=True)
    with pytest.raises(SchedulerError, match="another map"):
        LifelongScheduler(w, other)


def test_the_turn_model_takes_its_table_over_headings_and_checks_both():
    """The scheduler's table routes grid moves; the turn model's table over
    headings is its ``turn_table``, made for it unless one is handed in. A
    table of the wrong kind in either place is an error, not a second table."""
    from fleet.planners.routes import RouteTable

    w = load_map("seed")
    grid, turn = RouteTable(w), RouteTable(w, motion="turn")
    made = LifelongScheduler(w, grid, motion="turn").turn_table
    assert made is not None and made.motion == "turn" and made is not turn
    assert LifelongScheduler(w, grid, motion="turn", turn_table=turn).turn_table is turn
    assert LifelongScheduler(w, grid).turn_table is None
    with pytest.raises(SchedulerError, match=r"routes robots with headings \(motion='turn'\)"):
        LifelongScheduler(w, turn, motion="turn")
    with pytest.raises(SchedulerError, match=r"turn_table must route over headings"):
        LifelongScheduler(w, grid, motion="turn", turn_table=grid)
    with pytest.raises(SchedulerError, match=r"a turn_table is for the turn model"):
        LifelongScheduler(w, grid, turn_table=turn)
    with pytest.raises(SchedulerError, match=r"turn_table was learned on another map"):
        LifelongScheduler(w, grid, motion="turn", turn_table=RouteTable(parse_map("....\n"), motion="turn"))


# ============================================================ numba cache
def test_a_kernel_cache_follows_the_modules_it_calls(tmp_path):
    """numba keys a cached kernel on its own file only; ``fleet.planners.kernel_cache.refresh``
    flushes it when a module whose kernels it calls changes (else the second
    run below would load the stale machine code and print 20 again)."""
    (tmp_path / "dep.py").write_text("import numba\n\n\n@numba.njit(cache=True)\ndef g(x):\n    return x + 1\n")
    (tmp_path / "user.py").write_text(
        "import numba\nimport dep\nfrom fleet.planners import kernel_cache\n\n\n@numba.njit(cache=True)\n"
        "def f(x):\n    return dep.g(x) * 10\n\n\nkernel_cache.refresh(__name__, globals(), [dep])\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}  # fleet itself from the installed package

    def run() -> str:
        return subprocess.run([sys.executable, "-c", "import user; print(user.f(1))"], cwd=tmp_path, env=env,
                              capture_output=True, text=True, check=True).stdout.strip()

    assert run() == "20"
    (tmp_path / "dep.py").write_text("import numba\n\n\n@numba.njit(cache=True)\ndef g(x):\n    return x + 2\n")
    assert run() == "30"
    assert run() == "30"  # and from the refreshed cache


def test_a_kernel_cached_under_another_import_name_is_rebuilt(tmp_path):
    """A cache entry names the module it was compiled in: after the package is
    renamed (``planners`` became ``fleet.planners``) the same file's old entry
    would fail to load with ModuleNotFoundError, unless ``refresh`` flushes it."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "k.py").write_text(
        "import numba\nimport numpy as np\nfrom fleet.planners import kernel_cache\n\n\n@numba.njit(cache=True)\n"
        "def f(x):\n    out = np.zeros(x + 1, np.int64)\n    out[x] = x + 1\n    return out[x]\n\n\n"
        "kernel_cache.refresh(__name__, globals(), [])\n")

    def run(path, module: str) -> str:
        env = {**os.environ, "PYTHONPATH": str(path)}
        return subprocess.run([sys.executable, "-c", f"import {module} as m; print(m.f(1))"], cwd=tmp_path,
                              env=env, capture_output=True, text=True, check=True).stdout.strip()

    assert run(pkg, "k") == "2"  # cached as module k
    assert run(tmp_path, "pkg.k") == "2"  # the same file as pkg.k


def test_every_module_with_cached_kernels_refreshes_its_cache():
    """The test above holds only for modules that call ``refresh``: a module
    with ``cache=True`` kernels that does not would load entries cached under
    its old import name and fail with ModuleNotFoundError (it did, after the
    rename to one namespace)."""
    import fleet.planners

    root = Path(fleet.planners.__file__).parent
    missing = [p.name for p in sorted(root.glob("*.py")) if p.name != "kernel_cache.py"
               and "cache=True" in p.read_text() and "kernel_cache.refresh(__name__" not in p.read_text()]
    assert not missing
