"""Faults (``fleet.envs.faults``) in the world, the loop and the scheduler.

Oracles that share no code with the scheduler or the env's fault code:

* PettingZoo's own API and seed tests on an env with faults;
* ``fleet.planners.validate.validate_paths`` on the whole trajectory, with
  positions read from the observations;
* the robots' infos before a step (``delayed``, ``stopped``) against their
  positions after it, and the closed cells from the global state's layer:
  nobody moves while delayed or stopped, nobody enters a closed cell;
* networkx on the map text for which goals a closure cuts off.
"""

from __future__ import annotations

import json
from dataclasses import replace

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from fleet.cli import main
from fleet.config import RunConfig
from fleet.envs import warehouse_v0
from fleet.envs.errors import EnvError
from fleet.envs.faults import FaultModel, Faults, parse_closure, parse_steps
from fleet.envs.generate import kiva_layout
from fleet.envs.maps import Kind, parse_map
from fleet.envs.warehouse_v0 import parallel_env
from fleet.planners.lifelong import LifelongScheduler
from fleet.planners.validate import validate_paths
from fleet.setup import prepare
from fleet.sim import SchedulerPolicy, goal_table, simulate
from tests.oracle import grid_graph
from tests.test_env import _quiet

FAULTY = FaultModel(delay_p=0.05, delay_steps=(1, 4), breakdown_mtbf=60, repair_steps=5)


# ============================================================ the model
def test_pettingzoo_api_and_seed_tests_with_faults():
    kw = dict(n_robots=6, tasks="pickpack", faults=FAULTY)
    _quiet(parallel_api_test, parallel_env(**kw), num_cycles=300)
    _quiet(api_test, warehouse_v0.env(**kw), num_cycles=300)
    parallel_seed_test(lambda: parallel_env(**kw))


def test_the_state_has_fault_layers_only_with_faults():
    plain, faulty = parallel_env(n_robots=3), parallel_env(n_robots=3, faults=FAULTY)
    assert plain.state_space.shape[0] == 3 and faulty.state_space.shape[0] == 5
    assert parallel_env(n_robots=3, faults=FaultModel()).state_space.shape[0] == 3  # nothing can go wrong


def test_bad_fault_settings_are_named():
    with pytest.raises(EnvError, match="delay probability"):
        FaultModel(delay_p=1.5)
    with pytest.raises(EnvError, match="delay model"):
        FaultModel(delay_model="gamma")
    with pytest.raises(EnvError, match="MIN-MAX"):
        parse_steps("2-x")
    with pytest.raises(EnvError, match="need 1 <= MIN <= MAX"):
        parse_steps("8-2")
    with pytest.raises(EnvError, match="R,C@FROM-TO"):
        parse_closure("3;4@1-2")
    with pytest.raises(EnvError, match="0 <= FROM < TO"):
        parse_closure("3,4@9-2")
    assert parse_closure("3,4@10-") == ((3, 4), 10, None) and parse_closure("3,4") == ((3, 4), 0, None)
    with pytest.raises(EnvError, match="breakdown of robot 9: the fleet has robots 0 .. 3"):
        Faults(FaultModel(breakdowns=((9, 3),)), n_robots=4, n_cells=10)


def test_durations_stay_in_bounds_and_rates_match_the_model():
    n, steps = 200, 400
    for durations in ("uniform", "gaussian"):
        f = Faults(FaultModel(delay_p=0.01, delay_steps=(2, 8), delay_durations=durations), n, 50, seed=0)
        lengths = []
        for t in range(1, steps + 1):
            lengths += [s for kind, _, s in f.advance(t, np.arange(n)) if kind == "delay"]
        assert min(lengths) >= 2 and max(lengths) <= 8
        # each step about n * p of the robots free to be delayed are hit
        assert 0.5 * n * 0.01 * steps < len(lengths) < 1.5 * n * 0.01 * steps
    f = Faults(FaultModel(delay_p=0.01, delay_model="poisson"), n, 50, seed=1)
    events = sum(sum(1 for e in f.advance(t, np.arange(n)) if e[0] == "delay") for t in range(1, steps + 1))
    assert 0.7 * n * 0.01 * steps < events < 1.3 * n * 0.01 * steps


def test_one_seed_gives_one_fault_run_and_the_tasks_of_the_run_without_faults():
    def run(faults, seed):
        e = parallel_env(n_robots=8, tasks="endpoints", faults=faults, max_cycles=50)
        obs, infos = e.reset(seed=seed)
        rng = np.random.default_rng(seed)
        log = [sorted((a, i["goal"]) for a, i in infos.items())]
        while e.agents:
            obs, _, _, _, infos = e.step({a: int(rng.integers(5)) for a in e.agents})
            log.append((list(e.fault_events), sorted((a, tuple(o["cell"])) for a, o in obs.items())))
        return log

    assert run(FAULTY, 3) == run(FAULTY, 3)
    assert run(FAULTY, 3) != run(FAULTY, 4)
    assert run(FAULTY, 3)[0] == run(None, 3)[0]  # the first tasks do not depend on the faults


def test_a_delayed_or_stopped_robot_never_moves_and_nobody_enters_a_closed_cell():
    text = "........\n.@@..@@.\n........\n.@@..@@.\n........\n"
    w = parse_map(text)
    closed_rc = (2, 3)
    model = FaultModel(delay_p=0.2, delay_steps=(1, 3), breakdown_mtbf=30, repair_steps=4,
                       closures=((w.cell_id(closed_rc), 5, 40),))
    e = parallel_env(map=w, n_robots=10, tasks="endpoints", faults=model, max_cycles=120, shelves="block")
    obs, infos = e.reset(seed=11)
    rng = np.random.default_rng(0)
    frozen_steps = closed_entries = 0
    while e.agents:
        state = e.state()
        before = {a: tuple(obs[a]["cell"]) for a in e.agents}
        old = infos
        obs, _, _, _, infos = e.step({a: int(rng.integers(5)) for a in e.agents})  # any action at all
        for a, cell in before.items():
            after = tuple(obs[a]["cell"])
            if old[a]["delayed"] or old[a]["stopped"]:
                frozen_steps += 1
                assert after == cell, (a, old[a])
                assert old[a]["action_mask"].tolist() == [0, 0, 0, 0, 1]
            if after != cell and state[4][after]:
                closed_entries += 1
    assert frozen_steps > 50 and closed_entries == 0


# ============================================================ the loop
def run_loop(w, n, steps, faults, seed=0, tasks="endpoints", response="robust"):
    """The simulation loop written out here: the env, the scheduler behind
    the policy adapter, and the outside checks on every step."""
    env = parallel_env(map=w, n_robots=n, tasks=tasks, starts="random", faults=faults, max_cycles=steps,
                       shelves="block")
    obs, infos = env.reset(seed=seed)
    names = list(env.possible_agents)
    policy = SchedulerPolicy(w, LifelongScheduler(w, goal_table(w, tasks), seed=seed), names, response)
    policy.faults(env.fault_events, env.state)
    paths = {a: [tuple(obs[a]["cell"])] for a in names}
    finished = collisions = 0
    live = set(env.agents)
    while env.agents:
        state, old = env.state(), infos
        actions = policy.env_actions(env)  # the robots still in the run
        obs, rewards, _, _, infos = env.step(actions)
        policy.faults(env.fault_events, env.state)
        moves = {}
        for a in names:
            if a not in live:
                continue
            cell = tuple(obs[a]["cell"])
            if old[a]["delayed"] or old[a]["stopped"]:
                assert cell == paths[a][-1], f"{a} moved while delayed or stopped"
            if cell != paths[a][-1] and state.shape[0] == 5:
                assert not state[4][cell], f"{a} entered the closed cell {cell}"
            moves[a] = (paths[a][-1], cell)
            paths[a].append(cell)
        # the robots in the run: never two in one cell, never two swapping cells
        after = [m[1] for m in moves.values()]
        assert len(set(after)) == len(after), "two robots in one cell"
        assert not {(b, a) for a, b in moves.values() if a != b} & {m for m in moves.values() if m[0] != m[1]}
        live = set(env.agents)
        finished += sum(1 for r in rewards.values() if r > 0)
        collisions += sum(1 for i in infos.values() if i["collided"])
    if tasks != "single":  # nobody leaves: the whole trajectory, by the plan validator
        validate_paths(w, list(paths.values()))
    return finished, collisions, policy.scheduler


@st.composite
def layouts_and_faults(draw):
    blocks = (draw(st.integers(1, 3)), draw(st.integers(1, 3)))
    shelf = (1, draw(st.integers(2, 6)))
    w = kiva_layout(blocks=blocks, shelf=shelf, aisle=draw(st.integers(1, 2)), homes=())
    n = draw(st.integers(2, max(2, min(20, w.n_cells // 4))))
    kinds = w.kinds[w.cells[:, 0], w.cells[:, 1]]
    aisles = np.flatnonzero(kinds != Kind.STATION).tolist()
    closures = []
    for _ in range(draw(st.integers(0, 2))):
        cell = draw(st.sampled_from(aisles))
        start = draw(st.integers(0, 40))
        closures.append((cell, start, start + draw(st.integers(1, 60))))
    model = FaultModel(
        delay_p=draw(st.sampled_from([0.0, 0.01, 0.05])),
        delay_model=draw(st.sampled_from(["bernoulli", "poisson"])),
        delay_steps=(1, draw(st.integers(1, 8))),
        breakdown_mtbf=draw(st.sampled_from([None, 50.0, 200.0])),
        repair_steps=draw(st.integers(1, 15)),
        closures=tuple(closures),
    )
    return w, n, model, draw(st.integers(0, 1000))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(layouts_and_faults())
def test_property_no_collision_and_no_move_while_frozen_under_any_faults(case):
    w, n, model, seed = case
    finished, collisions, scheduler = run_loop(w, n, 120, model, seed=seed)
    assert collisions == 0
    assert scheduler.stats["deadlocks"] == 0, scheduler.events[-3:]


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(layouts_and_faults())
def test_property_every_trip_ends_once_the_faults_end(case):
    w, n, model, seed = case
    model = replace(model, until=40, closures=tuple((c, s, min(e, 60)) for c, s, e in model.closures if s < 59))
    if not w.station_ids.size:
        return
    n = min(n, len(w.station_ids) * 3)
    finished, collisions, _ = run_loop(w, n, 400, model, seed=seed, tasks="single")
    assert collisions == 0 and finished == n  # every robot reached its station


def test_one_seed_gives_one_simulated_run(shared_map):
    path = str(shared_map("kiva-33x46.map"))
    a, b = (simulate(setup=prepare(RunConfig(map=path, robots=40, steps=150, seed=2, tasks="endpoints",
                                             starts="homes")).replace(faults=FAULTY)) for _ in range(2))
    assert a.tasks_completed == b.tasks_completed and a.metrics["faults"] == b.metrics["faults"]
    assert a.metrics["robots"] == b.metrics["robots"]


# ========================================================= named cases
def test_a_delay_mid_corridor_with_a_queue_behind_and_robots_coming_the_other_way():
    # A one-lane corridor with a siding at each end; stations at both ends.
    text = "P.........P\n.@@@@.@@@@.\n...........\n"
    w = parse_map(text)
    env_starts = [(0, 3), (0, 2), (0, 1), (0, 7), (0, 8)]  # three heading right, two heading left
    goals = {0: (0, 10), 1: (0, 10), 2: (0, 10), 3: (0, 0), 4: (0, 0)}
    from fleet.envs.tasks import SingleTrip

    class Fixed(SingleTrip):
        def assign(self, robot, cell, rng):
            if cell == w.cell_id(goals[robot]):
                return None
            return w.cell_id(goals[robot]), 1

    model = FaultModel(delays=((0, 2, 6),))  # the front robot stops mid-corridor for 6 steps
    env = parallel_env(map=w, n_robots=5, tasks=Fixed(), starts=env_starts, faults=model, max_cycles=200,
                       shelves="block")
    obs, infos = env.reset(seed=0)
    names = list(env.possible_agents)
    policy = SchedulerPolicy(w, LifelongScheduler(w, goal_table(w, "single"), seed=0), names)
    paths = {a: [tuple(obs[a]["cell"])] for a in names}
    delayed_at = []
    while env.agents:
        old, live = infos, list(env.agents)
        obs, _, _, _, infos = env.step(policy.env_actions(env))
        for a in live:
            cell = tuple(obs[a]["cell"])
            if old[a]["delayed"]:
                delayed_at.append(cell)
                assert cell == paths[a][-1]
            paths[a].append(cell)
        after = [paths[a][-1] for a in live]
        assert len(set(after)) == len(after)
        assert not any(i["collided"] for i in infos.values())
    assert len(delayed_at) == 6
    assert all(paths[f"robot_{i}"][-1] == goals[i] for i in range(5))  # everybody got through


def test_a_breakdown_on_a_station_cell():
    w = kiva_layout(stations={"left": 2})
    station = int(w.station_ids[0])
    # robot 0 starts on the station and breaks down there at once, for 60 steps
    model = FaultModel(breakdowns=((0, 1),), repair_steps=60)
    starts = [w.cell(station)] + [w.cell(int(c)) for c in w.home_ids[:11]]
    r = simulate(setup=prepare(RunConfig(map=w, robots=12, steps=300, seed=1)).replace(starts=starts, faults=model))
    assert r.collisions == 0 and not r.stalled
    assert r.metrics["faults"]["breakdowns"] == 1 and r.metrics["faults"]["robot_steps_lost"] == 60
    assert r.tasks_completed > 20


def test_a_closure_that_cuts_the_map_in_two():
    # Two rooms joined by one door at (1, 4); the door closes from step 5 to step 80.
    text = "....@....\n.........\n....@....\n"
    w = parse_map(text)
    door = w.cell_id((1, 4))
    g = grid_graph(text)
    g.remove_node((1, 4))
    left = nx.node_connected_component(g, (0, 0))
    model = FaultModel(closures=((door, 5, 80),))
    finished, collisions, scheduler = run_loop(w, 6, 200, model, seed=4)
    assert collisions == 0
    cut = [text for t, kind, text in scheduler.events if kind == "unreachable"]
    assert cut  # robots sent across were reported ...
    for message in cut:  # ... and each really was cut off: goal and robot in different rooms
        goal = eval(message.split("goal ")[1].split(" from")[0])  # noqa: S307 - our own message
        at = eval(message.split("from ")[1].split(":")[0])  # noqa: S307
        assert (goal in left) != (at in left) or goal == (1, 4) or at == (1, 4)
    assert finished > 10  # the rest of the fleet went on, and the cut-off ones after the door opened


# ============================================================ command line
def test_fleet_simulate_with_faults_prints_them(capsys, shared_map):
    path = str(shared_map("kiva-33x46.map"))
    assert main(["simulate", "--map", path, "--robots", "30", "--steps", "80", "--tasks", "endpoints",
                 "--delay-p", "0.01", "--breakdown-mtbf", "200", "--close", "5,7@10-50", "--record", "none"]) == 0
    out = capsys.readouterr().out
    assert "faults" in out and "delays" in out and "collisions       0" in out


def test_bad_fault_options_name_the_value(capsys, shared_map):
    path = str(shared_map("kiva-33x46.map"))
    for args, message in [
        (["--delay-p", "2"], "--delay-p must be a chance between 0 and 1, got 2.0"),
        (["--repair-steps", "soon", "--breakdown-mtbf", "9"], "--repair-steps 'soon'"),
        (["--close", "6,7@30-"], "line 11, column 8: --close 6,7@30-: the cell (6, 7) is on a shelf"),
        (["--breakdown", "3:10"], "--breakdown '3:10': expected ROBOT@STEP"),
        (["--breakdown", "7@10"], "breakdown of robot 7: the fleet has robots 0 .. 2"),
    ]:
        assert main(["simulate", "--map", path, "--robots", "3", "--steps", "5", "--tasks", "endpoints", "--record",
                     "none", *args]) == 2
        assert message in capsys.readouterr().err
    with pytest.raises(SystemExit) as done:  # argparse's own error: one line, exit 2
        main(["simulate", "--delay-p", "0.1,0.2"])
    assert done.value.code == 2 and "one value here: lists are for fleet sweep" in capsys.readouterr().err


def test_fleet_sweep_over_delay_rates(tmp_path, shared_map):
    path = str(shared_map("kiva-33x46.map"))
    assert main(["sweep", "--map", path, "--tasks", "endpoints", "--starts", "homes", "--robots", "30", "--seeds",
                 "0-1", "--steps", "60", "--delay-p", "0,0.03", "--out", str(tmp_path), "--json"]) == 0
    rows = (tmp_path / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 4 and rows[0].startswith("robots,fault_rate,seed")
    summary = json.loads((tmp_path / "summary.json").read_text())
    by_rate = {p["fault_rate"]: p for p in summary["sizes"]}
    assert set(by_rate) == {0.0, 0.03}
    assert by_rate[0.03]["robot_steps_lost_share"] > 0 == by_rate[0.0]["robot_steps_lost_share"]


def test_faults_from_a_config_file(tmp_path, capsys, shared_map):
    cfg = tmp_path / "run.toml"
    cfg.write_text(f'map = "{shared_map("kiva-33x46.map")}"\ntasks = "endpoints"\nrobots = 20\nsteps = 40\n'
                   'delay_p = 0.02\nrepair_steps = "never"\nbreakdown_mtbf = 100\nclose = ["5,7@10-30"]\n'
                   'record = "none"\n')
    assert main(["simulate", "--config", str(cfg)]) == 0
    assert "breakdowns" in capsys.readouterr().out
    cfg.write_text('close = "5,7"\n')
    assert main(["simulate", "--config", str(cfg)]) == 2
    assert "line 1: close must be list" in capsys.readouterr().err


def test_the_recording_shows_the_faults(tmp_path, shared_map):
    from mcap.reader import make_reader

    from fleet.logs import iter_steps, read_warehouse

    w = parse_map(shared_map("kiva-33x46.map").read_text())
    path = tmp_path / "run.mcap"
    model = FaultModel(delay_p=0.02, breakdown_mtbf=100, repair_steps=10,
                       closures=((w.cell_id((5, 7)), 0, 30), (w.cell_id((5, 9)), 10, None)))
    simulate(setup=prepare(RunConfig(map=w, robots=30, steps=60, seed=1, tasks="endpoints", starts="homes",
                                     record=path)).replace(faults=model))
    with open(path, "rb") as f:
        reader = make_reader(f)
        maps = [m.log_time for _, _, m in reader.iter_messages(topics=["/map"])]
        f.seek(0)
        logs = [m.data for _, _, m in make_reader(f).iter_messages(topics=["/fleet/events"])]
    assert len(maps) == 3  # the start (one cell closed from step 0), the second closure, the reopening
    assert read_warehouse(path).content_hash == w.content_hash  # the kinds are the map's, closed or not
    for kind in (b"delay:", b"breakdown:", b"repaired:", b"closed:", b"reopened:"):
        assert any(kind in data for data in logs), kind
    phases = {r.phase for s in iter_steps(path) for r in s.robots}
    assert {"delayed", "stopped"} <= phases
