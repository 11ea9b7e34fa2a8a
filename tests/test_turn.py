"""The turn model of the environment (``motion="turn"``): PettingZoo's own
tests, and every transition against a model of the rules written here from
the map text (headings N, E, S, W; forward, clockwise, counter-clockwise,
wait)."""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test

from fleet.config import RunConfig
from fleet.envs import warehouse_v0
from fleet.envs.dynamics import CLOCKWISE, COUNTER, FORWARD, TURN_WAIT
from fleet.envs.errors import EnvError
from fleet.envs.faults import FaultModel
from fleet.envs.warehouse_v0 import parallel_env
from tests.oracle import SHELF_LETTERS, grid_rows, passable_cells
from tests.test_env import _quiet

STEP = {"N": (-1, 0), "E": (0, 1), "S": (1, 0), "W": (0, -1)}
CW = {"N": "E", "E": "S", "S": "W", "W": "N"}
CCW = {v: k for k, v in CW.items()}


@pytest.mark.parametrize("tasks", ["single", "pickpack", "endpoints"])
def test_pettingzoo_api_in_the_turn_model(tasks):
    _quiet(parallel_api_test, parallel_env(n_robots=6, tasks=tasks, motion="turn"), num_cycles=500)
    _quiet(api_test, warehouse_v0.env(n_robots=6, tasks=tasks, motion="turn"), num_cycles=500)


def test_pettingzoo_seed_and_render_tests_in_the_turn_model_with_faults():
    parallel_seed_test(lambda: parallel_env(n_robots=5, motion="turn", faults=FaultModel(delay_p=0.1)))
    render_test(lambda render_mode=None: warehouse_v0.env(render_mode=render_mode, motion="turn"))


def test_spaces_and_first_headings():
    e = parallel_env(n_robots=3, motion="turn")
    obs, infos = e.reset(seed=0)
    assert e.action_space("robot_0").n == 4
    assert all(o["heading"] == 1 for o in obs.values()) and all(i["heading"] == "E" for i in infos.values())
    s = e.state()
    assert s.shape[0] == 4 and e.state_space.contains(s)
    assert sorted(s[-1][s[1] == 1].tolist()) == [2, 2, 2]  # east + 1 under every robot
    with pytest.raises(EnvError, match=r"action 4 is outside Discrete\(4\) \(0 forward"):
        e.step({"robot_0": 4})
    with pytest.raises(EnvError, match="motion must be 'grid' or 'turn'"):
        parallel_env(motion="diagonal")


def expected(text, cell, heading, action):
    """Where a lone robot ends up, by the rules, from the map text (shelves block)."""
    rows = grid_rows(text)
    if action == FORWARD:
        dr, dc = STEP[heading]
        r, c = cell[0] + dr, cell[1] + dc
        if 0 <= r < len(rows) and 0 <= c < len(rows[0]) and rows[r][c] not in SHELF_LETTERS:
            return (r, c), heading
        return cell, heading
    if action == CLOCKWISE:
        return cell, CW[heading]
    if action == COUNTER:
        return cell, CCW[heading]
    return cell, heading


def test_every_lone_move_follows_the_rules():
    text = ".....\n.@@..\n...@.\n"
    rng = np.random.default_rng(5)
    from fleet.envs.maps import parse_map

    w = parse_map(text)
    e = parallel_env(map=w, n_robots=1, tasks="endpoints", motion="turn", shelves="block", max_cycles=400)
    obs, infos = e.reset(seed=1)
    for _ in range(400):
        if not e.agents:
            break
        cell, heading = tuple(obs["robot_0"]["cell"]), infos["robot_0"]["heading"]
        a = int(rng.integers(4))
        mask = infos["robot_0"]["action_mask"].tolist()
        want_cell, want_heading = expected(text, cell, heading, a)
        assert mask[0] == (expected(text, cell, heading, FORWARD)[0] != cell)  # forward masked off at a wall
        obs, _, _, _, infos = e.step({"robot_0": a})
        if "robot_0" in obs:
            assert (tuple(obs["robot_0"]["cell"]), infos["robot_0"]["heading"]) == (want_cell, want_heading)


def test_conflicts_a_turning_robot_holds_its_cell_and_a_head_on_drive_collides():
    from fleet.envs.maps import parse_map

    w = parse_map(".....\n.eeee\n")
    # robot 0 at (0,1) facing east, robot 1 at (0,2) facing east
    e = parallel_env(map=w, n_robots=2, tasks="endpoints", motion="turn", starts=[(0, 1), (0, 2)],
                     shelves="block")
    obs, infos = e.reset(seed=0)
    obs, _, _, _, infos = e.step({"robot_0": FORWARD, "robot_1": CLOCKWISE})  # 1 turns in place: 0 is blocked
    assert tuple(obs["robot_0"]["cell"]) == (0, 1) and infos["robot_0"]["collided"]
    assert infos["robot_1"]["heading"] == "S" and not infos["robot_1"]["collided"]
    obs, _, _, _, infos = e.step({"robot_0": FORWARD, "robot_1": TURN_WAIT})
    assert infos["robot_0"]["collided"]
    # face each other and drive: a head-on swap, both collide
    e.step({"robot_0": TURN_WAIT, "robot_1": CLOCKWISE})  # robot 1 now faces west
    obs, _, _, _, infos = e.step({"robot_0": FORWARD, "robot_1": FORWARD})
    assert infos["robot_0"]["collided"] and infos["robot_1"]["collided"]
    assert [tuple(obs[a]["cell"]) for a in ("robot_0", "robot_1")] == [(0, 1), (0, 2)]


def test_the_grid_model_keeps_its_spaces():
    e = parallel_env(n_robots=4, tasks="endpoints")
    obs, infos = e.reset(seed=3)
    assert e.action_space("robot_0").n == 5 and sorted(obs["robot_0"]) == ["cell", "goal", "window"]
    assert "heading" not in infos["robot_0"] and e.state().shape[0] == 3


# ====================================================== routes over headings
def heading_graph(text: str) -> nx.DiGraph:
    """The turn model's state graph from the map text alone: nodes (row, col,
    heading), an edge for each forward drive and each turn."""
    free = set(passable_cells(text))
    g = nx.DiGraph()
    for r, c in free:
        for h, (dr, dc) in STEP.items():
            g.add_edge((r, c, h), (r, c, CW[h]))
            g.add_edge((r, c, h), (r, c, CCW[h]))
            if (r + dr, c + dc) in free:
                g.add_edge((r, c, h), (r + dr, c + dc, h))
    return g


def bfs_to_cell(g: nx.DiGraph, goal: tuple[int, int]) -> dict:
    """Steps from every state to the goal cell under any heading (BFS on the reversed graph)."""
    rev = g.reverse(copy=False)
    sources = [(goal[0], goal[1], h) for h in "NESW"]
    dist = {}
    for s in sources:
        for node, d in nx.single_source_shortest_path_length(rev, s).items():
            dist[node] = min(d, dist.get(node, d))
    return dist


SMALL = "..........\n.@@@.@@@..\n..........\n.@@.@@@@@.\n....@.....\n"


@pytest.mark.parametrize("name", ["small", "kiva"])
def test_learned_routes_with_turns_are_as_short_as_networkx_says(name, shared_map):
    from fleet.envs.maps import parse_map
    from fleet.planners.routes import RouteTable

    text = shared_map("kiva-33x46.map").read_text() if name == "kiva" else SMALL
    w = parse_map(text)
    g = heading_graph(text)
    table = RouteTable(w, motion="turn")
    rng = np.random.default_rng(0)
    goals = rng.choice(w.n_cells, size=min(8, w.n_cells), replace=False)
    for gid in goals.tolist():
        goal = w.cell(gid)
        dist = bfs_to_cell(g, goal)
        cost = table.cost(gid)
        for c in range(w.n_cells):
            r, col = w.cell(c)
            for k, h in enumerate("NESW"):
                want = dist.get((r, col, h))
                got = int(cost[c * 4 + k])
                assert got == (table.unreachable if want is None else want), (goal, (r, col, h))


def test_routes_with_turns_round_a_closed_cell():
    from fleet.envs.maps import parse_map
    from fleet.planners.routes import RouteTable

    text = ".....\n.@.@.\n.....\n"
    w = parse_map(text)
    table = RouteTable(w, motion="turn")
    goal = w.cell_id((0, 4))
    before = table.cost_to_go((0, 0), (0, 4), heading="E")
    table.set_closed([w.cell_id((0, 2))])
    g = heading_graph(text)
    g.remove_edges_from([(u, v) for u, v in list(g.edges) if v[:2] == (0, 2) and u[:2] != (0, 2)])
    assert table.cost_to_go((0, 0), (0, 4), heading="E") == bfs_to_cell(g, (0, 4))[(0, 0, "E")] > before == 4
    assert table.route_to((0, 0), (0, 4), heading="E")[-1][:2] == (0, 4) and goal >= 0


def test_a_turn_table_saves_and_loads(tmp_path):
    from fleet.envs.maps import parse_map
    from fleet.planners.routes import RouteTable, load_table

    w = parse_map(SMALL)
    table = RouteTable(w, motion="turn")
    table.learn([0, 5, 17])
    table.save(tmp_path / "t.npz")
    back = load_table(tmp_path / "t.npz", w)
    assert back.motion == "turn" and np.array_equal(back.cost(5), table.cost(5))
    with pytest.raises(Exception, match="heading must be one of N, E, S, W"):
        back.cost_to_go((0, 0), (0, 5), heading="NE")


# ============================================================ the loop
def test_simulate_with_turning_robots_never_collides_and_records_headings(tmp_path, shared_map):
    import json

    import jsonschema
    from mcap.reader import make_reader

    from fleet.logs import iter_steps
    from fleet.logs._schemas import ROBOT_STATES_SCHEMA
    from fleet.sim import simulate

    path = tmp_path / "turn.mcap"
    r = simulate(RunConfig(map=shared_map("kiva-33x46.map"), robots=40, steps=150, seed=2, tasks="endpoints",
                           starts="homes", motion="turn", delay_p=0.01, record=path))
    assert r.collisions == 0 and not r.stalled and r.tasks_completed > 20  # the loop's validator ran too
    steps = list(iter_steps(path))
    headings = [tuple(rb.heading for rb in s.robots) for s in steps]
    assert all(h in "NESW" for hs in headings for h in hs) and len(set(headings)) > 10
    # a robot's heading changes by a quarter turn at most per step, and it only moves the way it faces
    step_of = {"N": (-1, 0), "E": (0, 1), "S": (1, 0), "W": (0, -1)}
    order = "NESW"
    for a, b in itertools.pairwise(steps):
        for x, y in zip(a.robots, b.robots, strict=True):
            turn = (order.index(y.heading) - order.index(x.heading)) % 4
            assert turn in (0, 1, 3)
            if (x.row, x.col) != (y.row, y.col):
                assert turn == 0 and (y.row - x.row, y.col - x.col) == step_of[x.heading]
    with open(path, "rb") as f:
        schema = ROBOT_STATES_SCHEMA
        for _, _, m in make_reader(f).iter_messages(topics=["/fleet/robots"]):
            jsonschema.validate(json.loads(m.data), schema)


def test_fleet_simulate_motion_turn(capsys, shared_map):
    from fleet.cli import main

    assert main(["simulate", "--map", str(shared_map("kiva-33x46.map")), "--robots", "20", "--steps", "60",
                 "--tasks", "endpoints", "--motion", "turn", "--record", "none"]) == 0
    out = capsys.readouterr().out
    assert "turning robots" in out and "collisions       0" in out


def assert_lone_trips_are_shortest(w, make_scheduler, seed: int, trips: int = 6) -> None:
    """``trips`` random lone trips on ``SMALL`` (map ``w``), each under a
    fresh ``make_scheduler()``, take as many steps as networkx's shortest
    path on the heading graph from the start facing east."""
    g = heading_graph(SMALL)
    rng = np.random.default_rng(seed)
    for _ in range(trips):
        a, b = rng.choice(w.n_cells, 2, replace=False).tolist()
        start, goal = w.cell(a), w.cell(b)
        steps = lone_trip_steps(w, make_scheduler(), a, b)
        assert steps == bfs_to_cell(g, goal)[(*start, "E")], (start, goal)


def lone_trip_steps(w, scheduler, start: int, goal: int) -> int:
    """Steps one turning robot, starting facing east on cell id ``start``,
    takes in the env to reach cell id ``goal`` under ``scheduler``."""
    from fleet.sim import SchedulerPolicy

    class Trip:
        lifelong = False

        def reset(self, warehouse, n_robots, rng):
            pass

        def assign(self, robot, cell, rng):
            return None if cell == goal else (goal, 1)

    env = parallel_env(map=w, n_robots=1, tasks=Trip(), starts=[w.cell(start)], motion="turn", shelves="block",
                       max_cycles=200)
    obs, infos = env.reset(seed=0)
    policy = SchedulerPolicy(w, scheduler, ["robot_0"], motion="turn")
    steps = 0
    while env.agents:
        obs, _, _, _, infos = env.step(policy.env_actions(env))
        steps += 1
    return steps


def test_a_lone_turning_robot_takes_the_shortest_trip_with_turns():
    """The scheduler plans over (cell, heading): a robot alone gets there in
    as many steps as networkx's shortest path on the heading graph."""
    from fleet.envs.maps import parse_map
    from fleet.planners.errors import SchedulerError
    from fleet.planners.lifelong import LifelongScheduler
    from fleet.planners.routes import RouteTable

    w = parse_map(SMALL)
    assert_lone_trips_are_shortest(w, lambda: LifelongScheduler(w, RouteTable(w), motion="turn"), seed=4)
    with pytest.raises(SchedulerError, match="needs one heading per robot"):
        LifelongScheduler(w, RouteTable(w), motion="turn").step([0], [5])


def test_turning_robots_route_round_closed_cells():
    from fleet.envs.maps import parse_map
    from fleet.setup import prepare
    from fleet.sim import simulate

    w = parse_map(SMALL)
    door = w.cell_id((2, 4))
    config = RunConfig(map=w, robots=6, steps=150, seed=1, tasks="endpoints", starts="random", motion="turn")
    closed = FaultModel(closures=((door, 0, None),))
    r = simulate(setup=prepare(config).replace(faults=closed))  # the loop checks nobody enters it
    assert r.collisions == 0 and r.tasks_completed > 5


def test_the_turn_table_closes_with_the_grid_table():
    from fleet.envs.maps import parse_map
    from fleet.planners.lifelong import LifelongScheduler
    from fleet.planners.routes import RouteTable

    w = parse_map(SMALL)
    sched = LifelongScheduler(w, RouteTable(w), motion="turn")
    closed = [w.cell_id((2, 4))]
    sched.set_closed(closed)
    assert sched.turn_table.closed.tolist() == closed == sched.table.closed.tolist()


def test_the_lone_robot_task_bound_is_networkx_bfs_over_headings_with_the_heading_carried_on():
    """``fleet.planners.bfs.lone_tasks`` (the fleet's physical limit) against a
    dynamic programme over networkx BFS distances on the heading graph: each
    trip's shortest steps from every heading the last trip could end with, to
    each heading on the task's cell (one step at least: a task on the robot's
    own cell takes a step), round-robin tasks, the count that fits the steps."""
    from fleet.envs.maps import parse_map
    from fleet.planners.bfs import lone_tasks

    w = parse_map(SMALL)
    g = heading_graph(SMALL)
    rng = np.random.default_rng(3)
    n, steps = 4, 57
    starts = rng.choice(w.n_cells, n, replace=False)
    heads = rng.integers(0, 4, n)
    tasks = rng.choice(w.n_cells, 30)
    tasks[5] = tasks[1]  # robot 1 gets the same cell twice running
    got = lone_tasks(w, starts, heads, tasks, steps)
    names = "NESW"
    want = []
    for i in range(n):
        cell = w.cell(int(starts[i]))
        at = {names[int(heads[i])]: 0}
        k = 0
        while True:
            goal = w.cell(int(tasks[(i + k * n) % len(tasks)]))
            nxt = {}
            for h, t in at.items():
                dist = nx.single_source_shortest_path_length(g, (cell[0], cell[1], h))
                for h2 in names:
                    if (goal[0], goal[1], h2) in dist:
                        d = t + max(1, dist[(goal[0], goal[1], h2)])
                        nxt[h2] = min(d, nxt.get(h2, d))
            if not nxt or min(nxt.values()) > steps:
                break
            at, cell, k = nxt, goal, k + 1
        want.append(k)
    assert got.tolist() == want
    assert sum(want) > 2 * n  # the trips do fit: the count is not trivially zero
    # Without the wrap a robot stops at the list's end.
    assert lone_tasks(w, starts, heads, tasks[:6], 10_000, wrap=False).tolist() == [2, 2, 1, 1]
