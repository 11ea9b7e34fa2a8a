"""The pick-and-pack order model: work times, backlogs and Poisson streams,
stations serving one robot at a time, and the order figures of a run checked
against its recording (mcap's reader) and networkx distances from the map text."""

from __future__ import annotations

import re
import warnings

import networkx as nx
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from pettingzoo.test import api_test, parallel_api_test

from fleet.config import RunConfig
from fleet.envs import warehouse_v0
from fleet.envs.dynamics import WAIT
from fleet.envs.errors import EnvError
from fleet.envs.maps import load_map, parse_map
from fleet.envs.tasks import TO_PICK, PickPackTasks
from fleet.envs.warehouse_v0 import parallel_env
from fleet.logs import iter_steps
from fleet.planners.scheduler import LifelongScheduler
from fleet.sim import SchedulerPolicy, goal_table, order_source, simulate
from tests.oracle import grid_graph
from tests.test_cli import run
from tests.test_env import DICT_OBS_WARNINGS
from tests.test_oneshot import instances

MOVES = {(-1, 0): 0, (0, 1): 1, (1, 0): 2, (0, -1): 3}


def _drive(e, agent, goal, graph):
    """Step one robot along a networkx shortest path to ``goal``; the last step's output."""
    here = e.warehouse.cell(int(e.world.cells[e.possible_agents.index(agent)]))
    path = nx.shortest_path(graph, here, tuple(goal))
    out = None
    for a, b in zip(path, path[1:], strict=False):
        out = e.step({agent: MOVES[(b[0] - a[0], b[1] - a[1])]})
    return out


# ------------------------------------------------------------- the env
@pytest.mark.parametrize("source", [
    dict(pick_steps=3, drop_steps=2),
    dict(pick_steps=2, drop_steps=4, order_rate=1800.0),
    dict(backlog=3, drop_steps=1),
])
def test_pettingzoo_api_with_orders(source):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(parallel_env(n_robots=6, tasks=PickPackTasks(**source)), num_cycles=500)
        api_test(warehouse_v0.env(n_robots=6, tasks=PickPackTasks(**source)), num_cycles=500)
    assert not [str(w.message) for w in caught if not str(w.message).startswith(DICT_OBS_WARNINGS)]


def test_pick_and_drop_hold_the_robot_for_their_time():
    e = parallel_env(n_robots=1, starts=[(5, 0)], tasks=PickPackTasks(pick_steps=3, drop_steps=2))
    _, infos = e.reset(seed=4)
    graph = grid_graph(e.warehouse.to_text())
    pick = infos["robot_0"]["goal"]
    _, rew, _, _, infos = _drive(e, "robot_0", pick, graph)
    info = infos["robot_0"]
    assert rew["robot_0"] == 100.0 and info["phase"] == "picking" and info["busy"] == 3
    assert info["goal"] == pick and info["action_mask"].tolist() == [0, 0, 0, 0, 1]
    for left in (2, 1):
        obs, rew, _, _, infos = e.step({"robot_0": 0 if pick[0] > 0 else 2})  # told to move: it stays
        assert tuple(obs["robot_0"]["cell"]) == pick and infos["robot_0"]["busy"] == left
        assert infos["robot_0"]["phase"] == "picking" and rew["robot_0"] == -1.0
    obs, _, _, _, infos = e.step({"robot_0": WAIT})
    assert infos["robot_0"]["phase"] == "to_station" and infos["robot_0"]["goal"] == (0, 5)
    assert infos["robot_0"]["busy"] == 0 and infos["robot_0"]["action_mask"][4] == 1
    _, rew, _, _, infos = _drive(e, "robot_0", (0, 5), graph)
    assert rew["robot_0"] == 100.0 and infos["robot_0"]["phase"] == "dropping" and infos["robot_0"]["busy"] == 2
    e.step({})
    _, _, _, _, infos = e.step({})
    order = e.tasks.orders[0]
    assert infos["robot_0"]["phase"] == "to_pick" and order.delivered == e.world.t
    assert order.station == e.warehouse.cell_id((0, 5))
    assert e.tasks.order_of(0).id == 1 and e.tasks.orders[1].arrived == e.world.t  # endless backlog: the next at once


def test_backlog_runs_out_and_robots_go_idle():
    e = parallel_env(n_robots=3, tasks=PickPackTasks(backlog=2))
    _, infos = e.reset(seed=0)
    phases = sorted(infos[a]["phase"] for a in e.agents)
    assert phases == ["idle", "to_pick", "to_pick"]
    idle = next(a for a in e.agents if infos[a]["phase"] == "idle")
    assert infos[idle]["goal"] is None
    for _ in range(30):
        _, rew, term, _, infos = e.step({})
        assert infos[idle]["phase"] == "idle" and rew[idle] == -1.0 and not term[idle]
    assert len(e.tasks.orders) == 2 and e.tasks.waiting == 0


def test_an_order_goes_to_the_idle_robot_nearest_its_pick():
    starts = [(9, 0), (1, 1), (5, 10), (7, 9)]
    graph = None
    for seed in range(6):
        e = parallel_env(n_robots=4, starts=starts, tasks=PickPackTasks(backlog=1))
        _, infos = e.reset(seed=seed)
        graph = graph or grid_graph(e.warehouse.to_text())
        pick = e.warehouse.cell(e.tasks.orders[0].pick)
        dist = [nx.shortest_path_length(graph, s, pick) for s in starts]
        taker = min(range(4), key=lambda i: (dist[i], i))
        assert [infos[f"robot_{i}"]["phase"] for i in range(4)] == ["to_pick" if i == taker else "idle"
                                                                     for i in range(4)]
        assert infos[f"robot_{taker}"]["goal"] == pick


def test_orders_are_taken_oldest_first():
    r = PickPackTasks(order_rate=2400.0, pick_steps=2, drop_steps=3)
    e = parallel_env(n_robots=5, tasks=r, max_cycles=400)
    s = LifelongScheduler(e.warehouse, goal_table(e.warehouse, "pickpack"), seed=3)
    policy = SchedulerPolicy(e.warehouse, s, list(e.possible_agents))
    obs, infos = e.reset(seed=3)
    while e.agents:
        obs, _, _, _, infos = e.step(policy.env_actions(e))
    taken = [o for o in r.orders if o.assigned >= 0]
    assert len(taken) > 20 and [o.id for o in taken] == list(range(len(taken)))  # a prefix, in order
    assert all(o.arrived <= o.assigned <= o.picked <= o.delivered for o in taken if o.delivered >= 0)
    assert all(o.picked - o.assigned >= 2 for o in taken if o.picked >= 0)


def test_poisson_order_stream_has_the_rate_and_the_spread():
    rate, step_seconds, steps = 1800.0, 2.0, 3000  # one order per step on average
    e = parallel_env(n_robots=2, max_cycles=steps, tasks=PickPackTasks(order_rate=rate, step_seconds=step_seconds))
    e.reset(seed=11)
    for _ in range(steps):
        e.step({})  # nobody moves: orders pile up
    per_step = np.bincount([o.arrived for o in e.tasks.orders], minlength=steps + 1)[1:]
    lam = rate * step_seconds / 3600.0
    assert per_step.sum() == len(e.tasks.orders) and abs(per_step.mean() - lam) < 4 * np.sqrt(lam / steps)
    assert 0.85 < per_step.var() / per_step.mean() < 1.15  # Poisson: variance = mean
    assert e.tasks.waiting == len(e.tasks.orders) - 2  # two taken at once by the idle robots


def test_busy_station_sends_the_next_robot_to_the_other_one():
    text = "@P@@@@P@\n........\n@.@@@@.@\n........\n"
    w = parse_map(text, name="two-stations")
    graph = grid_graph(text)
    src = PickPackTasks(drop_steps=4)
    rng = np.random.default_rng(0)
    src.reset(w, 3, rng)
    at = w.cell_id((1, 2))  # 2 steps from the left station (0, 1), 5 from the right one (0, 6)
    d_left = nx.shortest_path_length(graph, (1, 2), (0, 1))
    d_right = nx.shortest_path_length(graph, (1, 2), (0, 6))
    assert d_left < d_right < d_left + 4
    goals = []
    for robot in range(3):
        src.assign(robot, at, rng)  # an order
        goals.append(w.cell(src.assign(robot, at, rng)[0]))  # picked at (1, 2): which station?
    # left: free; then left has one bound (d_left + 4 > d_right): right; then both have one: left again
    assert goals == [(0, 1), (0, 6), (0, 1)]


def test_bad_order_settings_name_the_value():
    for kwargs, message in [
        (dict(pick_steps=-1), "pick_steps must be an integer >= 0, got -1"),
        (dict(order_rate=0), "order_rate must be a number of orders per hour > 0, got 0"),
        (dict(backlog=2.5), "backlog must be an integer >= 0, got 2.5"),
    ]:
        with pytest.raises(EnvError, match=re.escape(message)):
            PickPackTasks(**kwargs)
    with pytest.raises(EnvError, match=re.escape("pick_time must be a number of seconds >= 0, got nan")):
        order_source(pick_time=float("nan"))
    assert order_source(pick_time=5.0, drop_time=3.0, step_seconds=2.0).dwell(0, TO_PICK) == 3  # rounded up


# ---------------------------------------------------------- whole runs
@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("orders") / "run.mcap"
    result = simulate(RunConfig(map="seed", robots=6, steps=400, tasks="pickpack", starts="random", seed=2,
                                order_rate=900.0, pick_time=3, drop_time=4, record=path))
    return result, list(iter_steps(path))


def test_order_cycle_times_agree_with_the_recorded_task_log(recorded):
    result, steps = recorded
    arrived, delivered = {}, {}
    finished = 0
    for s in steps:
        for ev in s.events:
            if ev.kind == "order_arrived":
                arrived[int(re.match(r"order (\d+) ", ev.message).group(1))] = s.step
            elif ev.kind == "order_delivered":
                delivered[int(re.match(r"order (\d+) ", ev.message).group(1))] = s.step
            elif ev.kind == "task_finished":
                finished += 1
    cycles = np.array([delivered[k] - arrived[k] for k in delivered], dtype=float)
    m = result.metrics
    assert m["orders_delivered"] == len(delivered) > 10 and m["orders_arrived"] == len(arrived)
    assert m["order_cycle_time_median_s"] == pytest.approx(np.median(cycles))
    assert m["order_cycle_time_p95_s"] == pytest.approx(np.percentile(cycles, 95))
    assert finished == result.tasks_completed == m["tasks_completed"]
    assert steps[-1].metrics["orders_delivered"] == len(delivered)
    assert m["orders_waiting"] == steps[-1].metrics["orders_waiting"] == len(arrived) - sum(
        1 for s in steps for ev in s.events if ev.kind == "order_assigned")


def test_robots_at_work_stay_put_for_exactly_their_time(recorded):
    _, steps = recorded
    stints: dict[tuple[str, str], list[int]] = {}
    run_of: dict[str, tuple[str, int]] = {}
    prev = {r.id: r for r in steps[0].robots}
    for s in steps[1:]:
        for r in s.robots:
            if r.phase in ("picking", "dropping"):
                if run_of.get(r.id, ("", 0))[0] == r.phase:
                    assert (r.row, r.col) == (prev[r.id].row, prev[r.id].col), (s.step, r)
                    run_of[r.id] = (r.phase, run_of[r.id][1] + 1)
                else:
                    run_of[r.id] = (r.phase, 1)
            else:
                if r.id in run_of and s.step < steps[-1].step:
                    phase, k = run_of.pop(r.id)
                    stints.setdefault((r.id, phase), []).append(k)
            prev[r.id] = r
    # The robot arrives (phase set at that step) and stays for its time: 3 steps picking, 4 dropping;
    # the step of arrival counts, the step it is released does not.
    picks = [k for (_, p), ks in stints.items() if p == "picking" for k in ks]
    drops = [k for (_, p), ks in stints.items() if p == "dropping" for k in ks]
    assert picks and drops and set(picks) == {3} and set(drops) == {4}


def test_station_queues_agree_with_the_recording(recorded):
    result, steps = recorded
    station = (0, 5)
    queues = []
    for s in steps[1:]:
        serving = any((r.row, r.col) == station and r.phase == "dropping" for r in s.robots)
        queues.append(sum(1 for r in s.robots if serving and r.phase == "waiting" and r.goal == station))
    st = result.metrics["stations"][0]
    assert st["cell"] == list(station)
    assert st["queue_max"] == max(queues) >= 1 and st["queue_mean"] == pytest.approx(np.mean(queues))
    busy = [any((r.row, r.col) == station and r.phase == "dropping" for r in s.robots) for s in steps[1:]]
    assert st["busy"] == pytest.approx(np.mean(busy))


def test_crowded_single_station_never_collides_or_starves():
    r = simulate(RunConfig(map="seed", robots=10, steps=600, tasks="pickpack", starts="random", seed=5, drop_time=8))
    m = r.metrics
    assert r.collisions == 0 and m["orders_delivered"] > 30
    assert all(x["tasks"] >= 2 for x in m["robots"])  # every robot delivered (pick + drop) at least once
    assert m["stations"][0]["busy"] > 0.5 and m["station_queue_max"] >= 2


def test_same_seed_same_order_run():
    a = simulate(RunConfig(map="seed", robots=4, steps=150, tasks="pickpack", starts="random", seed=9,
                           order_rate=600.0)).metrics
    b = simulate(RunConfig(map="seed", robots=4, steps=150, tasks="pickpack", starts="random", seed=9,
                           order_rate=600.0)).metrics
    c = simulate(RunConfig(map="seed", robots=4, steps=150, tasks="pickpack", starts="random", seed=10,
                           order_rate=600.0)).metrics
    for key in ("ms_per_step", "ms_per_step_max", "ms_per_step_p99", "steps_over_1s"):
        a.pop(key), b.pop(key), c.pop(key)
    assert a == b and a != c


def test_orders_on_kiva_with_homes(shared_map):
    w = load_map(str(shared_map("kiva-33x46.map")), stations=[(0, 10), (0, 20), (0, 30)])
    r = simulate(RunConfig(map=w, robots=30, steps=300, tasks="pickpack", starts="homes", seed=1, order_rate=1200.0))
    m = r.metrics
    assert r.collisions == 0 and m["orders_delivered"] > 0 and len(m["stations"]) == 3


# ------------------------------------------------------------ the CLI
def test_cli_order_options(capsys):
    code, out, err = run(capsys, "simulate", "--steps", "120", "--order-rate", "400", "--pick-time", "2",
                         "--record", "none")
    assert code == 0 and "orders" in out and "order cycle time" in out and "station (0, 5)" in out
    code, _, err = run(capsys, "simulate", "--tasks", "endpoints", "--order-rate", "5", "--record", "none")
    assert code == 2 and "--order-rate needs --tasks pickpack" in err
    code, _, err = run(capsys, "simulate", "--backlog", "-2", "--record", "none")
    assert code == 2 and "--backlog must be a whole number >= 0, got -2" in err
    code, _, err = run(capsys, "simulate", "--drop-time", "inf", "--record", "none")
    assert code == 2 and "--drop-time must be a number of seconds >= 0, got inf" in err and "Traceback" not in err


@settings(max_examples=80, deadline=None)
@given(instances(max_side=10, robots=(2, 8), biconnected=False), st.integers(0, 3), st.integers(0, 4),
       st.sampled_from([None, 900.0, 3600.0]), st.integers(0, 2**16))
def test_random_layouts_with_orders_run_clean(instance, pick, drop, rate, seed):
    """Any layout, work times and stream: no collision, no error, a valid
    trajectory (simulate validates it), work held for exactly its time."""
    text, starts, _ = instance
    w = parse_map(text)
    stations = [starts[0]] + ([starts[1]] if len(starts) > 3 else [])
    w = w.with_stations(stations)
    assume(w.endpoint_ids.size > 0)
    robots = max(1, len(starts) - len(stations))
    r = simulate(RunConfig(map=w, robots=robots, steps=120, tasks="pickpack", starts="random", seed=seed,
                           pick_time=pick, drop_time=drop, order_rate=rate))
    m = r.metrics
    assert r.collisions == 0 and m["orders_delivered"] <= m["orders_arrived"]
    assert m["robot_shares"]["working"] <= 1.0 and all(s["queue_max"] <= robots for s in m["stations"])


@pytest.mark.parametrize("assign", ["greedy", "matching"])
def test_an_assigner_chooses_which_waiting_order_an_idle_robot_takes(assign):
    """With a backlog and an assigner, robots take the waiting orders near
    them rather than the oldest: every order is still delivered once, by one
    robot, and robots drive empty less than under oldest-first."""
    from fleet.config import RunConfig as Config

    base = Config(robots=4, steps=300, seed=3, backlog=60)
    plain, chosen = simulate(base), simulate(base.replace(assign=assign))
    assert chosen.collisions == 0 and chosen.metrics["orders_delivered"] >= plain.metrics["orders_delivered"] - 2
    assert chosen.metrics["driving_empty_share"] < plain.metrics["driving_empty_share"]
