"""LoRR 2026: execution ticks (against a swept-square geometry oracle), the
task pool, the env in tick mode (PettingZoo's own tests), and whole runs
whose Start-Kit output file is replayed here, by the Start-Kit's rules and
with no project code, and checked robot against robot, tick by tick."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from fleet.config import RunConfig
from fleet.envs.dynamics import CLOCKWISE, FORWARD, TURN_WAIT, resolve_ticks
from fleet.envs.errors import EnvError
from fleet.envs.faults import FaultModel
from fleet.envs.lorr import LoRRPool, Problem, read_problem
from fleet.envs.maps import parse_map
from fleet.envs.warehouse_v0 import parallel_env
from fleet.sim import simulate
from tests.oracle import grid_rows, passable_cells
from tests.test_env import _quiet

ROOT = Path(__file__).resolve().parents[1]
STEPS_NS = ((-1, 0), (0, 1), (1, 0), (0, -1))  # fleet's headings N, E, S, W as (dr, dc)
SK_MOVES = ((0, 1), (1, 0), (0, -1), (-1, 0))  # the Start-Kit's 0 E, 1 S, 2 W, 3 N


# ------------------------------------------------------- the geometry oracle
def corner(rc, heading, count, k, moves=STEPS_NS):
    """The top-left corner of a robot's unit square: its cell, ``count / k`` of the way ahead."""
    dr, dc = moves[heading]
    return rc[0] + dr * count / k, rc[1] + dc * count / k


def overlap(a, b, eps=1e-6) -> bool:
    """Two open unit squares (by their corners) overlap."""
    return abs(a[0] - b[0]) < 1 - eps and abs(a[1] - b[1]) < 1 - eps


def swept_clash(before, after) -> tuple[int, int] | None:
    """Two robots whose squares, moving straight from ``before`` to ``after``
    corners within the tick, overlap at some moment (sampled finely)."""
    n = len(before)
    for tau in np.linspace(0.0, 1.0, 13):
        at = [(b[0] + (a[0] - b[0]) * tau, b[1] + (a[1] - b[1]) * tau) for b, a in zip(before, after, strict=True)]
        for i in range(n):
            for j in range(i + 1, n):
                if overlap(at[i], at[j]):
                    return i, j
    return None


CORRIDORS = "......\n.@..@.\n......\n......\n"


def _random_case(rng, w, n, k):
    """Robots on distinct cells, each with a heading, a drive under way or
    not (its progress), and whether it asks to advance; consistent: no two
    drives under way into one cell, and a square part way into a cell never
    overlaps the square standing there."""
    while True:
        cells = rng.choice(w.n_cells, size=n, replace=False)
        heads = rng.integers(0, 4, size=n)
        forward = rng.random(n) < 0.8
        count = np.where(forward & (rng.random(n) < 0.5), rng.integers(1, k, size=n), 0)
        target = w.neighbors[cells, heads]
        count[target == w.shelf] = 0
        rc = w.cells[cells]
        squares = [corner(rc[i], heads[i], count[i], k) for i in range(n)]
        if any(overlap(squares[i], squares[j]) for i in range(n) for j in range(i + 1, n)):
            continue
        under = target[count > 0]
        if len(np.unique(under)) < len(under):
            continue
        return cells, heads, count, forward, rng.random(n) < 0.85


def test_resolve_ticks_never_lets_squares_overlap():
    """Random crowds on a small map: whatever advances, no two squares overlap
    at any moment of the tick (the Start-Kit's swept test), checked by plain
    geometry; and the cases the Start-Kit's probe shows are what they are."""
    w = parse_map(CORRIDORS)
    rng = np.random.default_rng(7)
    k = 3
    advanced = 0
    for _ in range(400):
        n = int(rng.integers(2, 9))
        cells, heads, count, forward, moving = _random_case(rng, w, n, k)
        ok = resolve_ticks(w, cells, heads, count, forward, k, moving)
        assert not (ok & ~(forward & moving)).any()
        rc = w.cells[cells]
        before = [corner(rc[i], heads[i], count[i], k) for i in range(n)]
        after = [corner(rc[i], heads[i], count[i] + ok[i], k) for i in range(n)]
        assert swept_clash(before, after) is None, (cells, heads, count, forward, moving, ok)
        advanced += int(ok.sum())
    assert advanced > 300  # drives do advance, not only stay safe


@pytest.mark.parametrize(("cells", "heads", "count", "moving", "expected"), [
    ([0, 1], [1, 1], [0, 0], [True, True], [True, True]),  # following, in step
    ([0, 1], [1, 1], [0, 1], [True, False], [True, False]),  # the one ahead paused a third of the way on
    ([0, 1], [1, 1], [1, 1], [True, False], [False, False]),  # ... the gap may not close below a cell
    ([0, 1], [1, 3], [0, 0], [True, True], [False, False]),  # head on
    ([2, 3], [1, 2], [0, 0], [True, True], [False, True]),  # the one ahead leaves south: blocked meanwhile
    ([0, 2], [1, 3], [0, 0], [True, True], [True, False]),  # two into one cell: the lower index
    ([0, 2], [1, 3], [0, 1], [True, True], [False, True]),  # ... unless the other is already under way
])
def test_resolve_ticks_cases(cells, heads, count, moving, expected):
    w = parse_map(CORRIDORS)
    ok = resolve_ticks(w, np.array(cells), np.array(heads), np.array(count), np.ones(len(cells), dtype=bool), 3,
                       np.array(moving))
    assert ok.tolist() == expected


# ----------------------------------------------------------- the env, ticks
def _env(**kw):
    w = parse_map("E.....\n.....E\n")
    return parallel_env(map=w, n_robots=kw.pop("n", 1), tasks="endpoints", starts=kw.pop("starts", [(0, 0)]),
                        motion="turn", agent_counter=3, shelves="block", **kw)


def test_a_drive_takes_agent_counter_ticks_and_a_delay_pauses_it():
    env = _env(faults=FaultModel(delays=((0, 5, 2),)))  # delayed in ticks 5 and 6
    obs, infos = env.reset(seed=0)
    assert obs["robot_0"]["counter"] == 0 and infos["robot_0"]["doing"] is None
    obs, _, _, _, infos = env.step({"robot_0": FORWARD})  # ticks 1-3
    assert tuple(obs["robot_0"]["cell"]) == (0, 1) and env.tick_actions[:, 0].tolist() == [FORWARD] * 3
    obs, _, _, _, infos = env.step({"robot_0": FORWARD})  # ticks 4-6: one tick done, then paused
    assert tuple(obs["robot_0"]["cell"]) == (0, 1)
    assert env.tick_actions[:, 0].tolist() == [FORWARD, TURN_WAIT, TURN_WAIT]
    assert obs["robot_0"]["counter"] == 1 and infos["robot_0"]["doing"] == "forward"
    obs, _, _, _, infos = env.step({"robot_0": CLOCKWISE})  # ticks 7-9: the drive goes on, then the turn begins
    assert tuple(obs["robot_0"]["cell"]) == (0, 2) and obs["robot_0"]["heading"] == 1
    assert env.tick_actions[:, 0].tolist() == [FORWARD, FORWARD, CLOCKWISE]
    assert infos["robot_0"]["doing"] == "clockwise" and obs["robot_0"]["counter"] == 1
    obs, _, _, _, infos = env.step({"robot_0": FORWARD})  # ticks 10-12: the turn ends, the drive begins
    assert obs["robot_0"]["heading"] == 2 and env.tick_actions[:, 0].tolist() == [CLOCKWISE, CLOCKWISE, FORWARD]
    assert env.ticks == 12


def test_a_robot_behind_a_delayed_one_is_held_not_collided():
    env = _env(n=2, starts=[(0, 0), (0, 1)], faults=FaultModel(delays=((1, 2, 4),)))
    env.reset(seed=0)
    _, rewards, _, _, infos = env.step({"robot_0": FORWARD, "robot_1": FORWARD})
    # tick 1 both a third of the way; then robot 1 pauses, and robot 0 may not close the gap
    assert env.tick_actions.tolist() == [[FORWARD, FORWARD], [TURN_WAIT, TURN_WAIT], [TURN_WAIT, TURN_WAIT]]
    assert not infos["robot_0"]["collided"] and env.tick_commands[1:, 0].tolist() == [TURN_WAIT, TURN_WAIT]


def test_tick_env_passes_pettingzoo():
    problem = _tiny_problem()
    env = parallel_env(map=problem.warehouse, n_robots=problem.team_size, tasks=LoRRPool(problem),
                       starts=problem.start_cells, motion="turn", agent_counter=3, shelves="block", max_cycles=100,
                       faults=problem.fault_model())
    _quiet(parallel_api_test, env, num_cycles=100)


def test_agent_counter_needs_the_turn_model():
    with pytest.raises(EnvError, match="agent_counter=3 .* needs motion='turn'"):
        parallel_env(map=parse_map("..."), n_robots=1, agent_counter=3)


# ---------------------------------------------------------------- the pool
TINY_MAP = "type octile\nheight 4\nwidth 8\nmap\n........\n.@@..@@.\n........\n........\n"
TINY_TASKS = [[3, 24], [16, 5, 30], [12], [1, 26]]


def _write_tiny(folder: Path, p_delay=0.05, team=3) -> Path:
    (folder / "maps").mkdir(exist_ok=True)
    (folder / "maps" / "m.map").write_text(TINY_MAP)
    (folder / "a.agents").write_text("# version for LoRR 2026\n3\n0\n7\n31\n")
    (folder / "t.tasks").write_text("# version for LoRR 2026\n4\n" + "".join(",".join(map(str, t)) + "\n"
                                                                          for t in TINY_TASKS))
    data = {"mapFile": "maps/m.map", "agentFile": "a.agents", "teamSize": team, "taskFile": "t.tasks",
            "numTasksReveal": 1.5, "version": "2026 LoRR", "agentCounter": 3, "agentSize": 1.0,
            "delayConfig": {"seed": 0, "minDelay": 2, "maxDelay": 8, "eventModel": "bernoulli", "pDelay": p_delay,
                            "durationModel": "uniform", "gaussMeanRatio": 0.5, "gaussStdRatio": 0.22}}
    (folder / "p.json").write_text(json.dumps(data))
    return folder / "p.json"


def _tiny_problem(tmp=None) -> Problem:
    import tempfile

    return read_problem(_write_tiny(Path(tmp or tempfile.mkdtemp())))


def test_pool_reveals_in_file_order_and_finishes_on_the_last_errand():
    p = _tiny_problem()
    ids = [passable_cells(TINY_MAP).index(divmod(v, 8)) for t in TINY_TASKS for v in t]
    assert p.tasks.tolist() == ids and p.errands.tolist() == [0, 2, 5, 6, 8]
    pool, rng = LoRRPool(p), np.random.default_rng(0)
    pool.reset(p.warehouse, 3, rng)
    assert [t for t, _, _ in pool.reveal_log] == [0, 1, 2, 3] and pool.size == 4  # int(1.5 * 3)
    got = pool.dispatch([0, 1, 2], p.starts.tolist(), rng)
    # Manhattan to the first errand plus the chain, by hand: robot 1 - task 2 costs 4, robot 0 - task 3
    # 5 (robot 0 - task 2 too, but task 2 is gone), robot 2 - task 0 13 (9 and 10 went to robots served)
    assert {r: int(pool.task_of[r]) for r in got} == {0: 3, 1: 2, 2: 0}
    cells = p.task_cells(0).tolist()
    assert got[2] == (cells[0], 0) and got[1] == (int(p.task_cells(2)[0]), 0)
    pool.tick(10, rng)
    assert pool.assign(2, cells[0], rng) == (cells[1], 0) and pool.finished == 0
    pool.tick(12, rng)
    assert pool.assign(2, cells[1], rng) == (-1, 7) and pool.finished == 1
    assert pool.events == [(10, 2, 0, 1), (12, 2, 0, 2)]
    assert pool.reveal_log[-1] == (4, 12, 0)  # task 4 is line 0 again (the file wraps), revealed at tick 12
    assert pool.dispatch([2], [cells[1]], rng) == {2: (int(p.task_cells(1)[0]), 0)}  # tasks 1 and 4 open: 1 nearer


def test_pool_checks_its_problem():
    with pytest.raises(EnvError, match="LoRRPool needs a LoRR 2024 or 2026 Problem"):
        LoRRPool(Problem(parse_map("..."), np.array([0]), np.array([1]), "greedy", 1, 1, Path("p.json")))


# ------------------------------------------------- whole runs, replayed here
def replay(out: dict) -> list[list[tuple[int, int, int, int]]]:
    """Every robot's ``(row, col, heading, drive)`` at every tick, from the
    output's ``start`` and ``actualPaths`` alone, by the Start-Kit's rules
    (an action takes ``agentMaxCounter`` ticks of its letter and changes the
    cell or heading on its last; ``W`` pauses it); ``drive`` is how many
    ticks of a forward drive are done (a turn stays in its cell). The
    segment headers are checked against the replay on the way."""
    k = out["agentMaxCounter"]
    states = []
    for text, start in zip(out["actualPaths"], out["start"], strict=True):
        r, c, h, cnt, doing = start[0], start[1], "ESWN".index(start[2]), 0, None
        seq = [(r, c, h, 0)]
        for seg in text.split("]")[:-1]:
            head, body = seg[2:].split("):(")
            assert tuple(int(x) for x in head.split(",")) == (len(seq) - 1, r, c, h, cnt)
            for run in body.rstrip(")").split(","):
                letter, d = run.split(" ")
                for _ in range(int(d)):
                    if letter in "FRC":
                        assert doing in (None, letter), (len(seq), doing, letter)  # fleet never switches mid-way
                        doing = letter
                        cnt += 1
                        if cnt == k:
                            cnt, doing = 0, None
                            if letter == "F":
                                r, c = r + SK_MOVES[h][0], c + SK_MOVES[h][1]
                            else:
                                h = (h + (1 if letter == "R" else 3)) % 4
                    seq.append((r, c, h, cnt if doing == "F" else 0))
        states.append(seq)
    return states


def check_output(out: dict, map_text: str, task_errands: dict[int, list[int]]) -> None:
    """The output file agrees with itself and the map: robots stay on free
    cells, no two squares ever overlap, every event is a robot on its
    errand, delayed ticks are waits, and the finished count is the events'."""
    rows = grid_rows(map_text)
    width = len(rows[0])
    states = replay(out)
    ticks = out["makespan"]
    assert all(len(s) == ticks + 1 for s in states)
    k = out["agentMaxCounter"]
    for t in range(ticks + 1):
        at = [s[t] for s in states]
        assert all(rows[r][c] not in "@T" for r, c, _, _ in at)
        squares = [corner((r, c), h, cnt, k, SK_MOVES) for r, c, h, cnt in at]
        if t:
            prev = [corner(s[t - 1][:2], s[t - 1][2], s[t - 1][3], k, SK_MOVES) for s in states]
            assert swept_clash(prev, squares) is None, t
    tasks = {tid: cells for tid, _, cells in out["tasks"]}
    for tick, robot, tid, seq in out["events"]:
        r, c, _, _ = states[robot][tick]
        errands = tasks[tid]
        assert (errands[2 * (seq - 1)], errands[2 * (seq - 1) + 1]) == (r, c), (tick, robot, tid, seq)
        assert [errands[i] * width + errands[i + 1] for i in range(0, len(errands), 2)] == task_errands[tid]
    finished = sum(1 for _, _, tid, seq in out["events"] if seq == len(tasks[tid]) // 2)
    assert finished == out["numTaskFinished"]
    for robot, intervals in enumerate(out["delayIntervals"]):
        for s, e in intervals:
            for t in range(s, min(e, ticks)):
                assert states[robot][t + 1] == states[robot][t], (robot, t)


def test_a_run_writes_an_output_the_start_kit_rules_accept(tmp_path):
    path = _write_tiny(tmp_path, p_delay=0.05)
    out_file = tmp_path / "out.json"
    r = simulate(RunConfig(problem=path, ticks=301, lorr_output=out_file))
    out = json.loads(out_file.read_text())
    assert list(out)[:11] == ["actionModel", "version", "teamSize", "numTaskFinished", "sumOfCost", "makespan",
                              "numPlannerErrors", "numScheduleErrors", "numEntryTimeouts", "agentMaxCounter",
                              "outputSegmentSize"]
    assert out["makespan"] == 301 and out["teamSize"] == 3 and out["agentMaxCounter"] == 3
    assert out["numTaskFinished"] == r.metrics["pool"]["tasks_finished"] > 5
    assert out["errors"] == [] and r.collisions == 0
    assert sum(len(v) for v in out["delayIntervals"]) == r.metrics["faults"]["delays"] > 0
    assert out["start"] == [[0, 0, "E"], [0, 7, "E"], [3, 7, "E"]]
    lines = {t[0]: TINY_TASKS[t[0] % 4] for t in out["tasks"]}
    check_output(out, TINY_MAP, lines)


def test_a_crowded_run_with_delays_has_no_collision_and_replays(tmp_path):
    """A 12 x 12 open map with 40 robots, bernoulli delays: zero collisions,
    and the replayed output has no overlap, tick by tick."""
    size = 12
    text = "type octile\nheight 12\nwidth 12\nmap\n" + "\n".join(
        "".join("@" if (r % 4 == 2 and 2 <= c <= 9 and c % 5) else "." for c in range(size)) for r in range(size))
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "m.map").write_text(text)
    cells = [(r, c) for r, c in passable_cells(text)]
    rng = np.random.default_rng(3)
    starts = rng.choice(len(cells), size=40, replace=False)
    (tmp_path / "a.agents").write_text("40\n" + "".join(f"{cells[i][0] * size + cells[i][1]}\n" for i in starts))
    tasks = [[int(cells[i][0] * size + cells[i][1]) for i in rng.choice(len(cells), size=2, replace=False)]
             for _ in range(200)]
    (tmp_path / "t.tasks").write_text("200\n" + "".join(f"{a},{b}\n" for a, b in tasks))
    (tmp_path / "p.json").write_text(json.dumps({
        "mapFile": "maps/m.map", "agentFile": "a.agents", "teamSize": 40, "taskFile": "t.tasks",
        "numTasksReveal": 1.5, "agentCounter": 3, "delayConfig": {"seed": 1, "minDelay": 2, "maxDelay": 6,
                                                                 "eventModel": "bernoulli", "pDelay": 0.01}}))
    p = read_problem(tmp_path / "p.json")
    assert p.agent_counter == 3
    r = simulate(RunConfig(problem=tmp_path / "p.json", ticks=240, lorr_output=tmp_path / "out.json"))
    out = json.loads((tmp_path / "out.json").read_text())
    assert r.collisions == 0 and out["errors"] == [] and not r.stalled
    assert out["numTaskFinished"] > 20
    check_output(out, text, {t[0]: tasks[t[0] % 200] for t in out["tasks"]})


def test_cli_runs_a_2026_problem(tmp_path):
    path = _write_tiny(tmp_path)
    out = tmp_path / "o.json"
    done = subprocess.run([sys.executable, "-m", "fleet", "simulate", "--problem", str(path), "--ticks", "120",
                           "--record", "none", "--lorr-output", str(out), "--json"], cwd=ROOT, capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    res = json.loads(done.stdout)
    assert json.loads(out.read_text())["numTaskFinished"] == res["metrics"]["pool"]["tasks_finished"]
    assert res["metrics"]["pool"]["ticks"] == 120


@pytest.mark.parametrize(("extra", "match"), [
    (["--motion", "grid", "--lorr-output", "o.json"], "--lorr-output writes the Start-Kit's output, of turning"),
    (["--delay-p", "0.1"], "--delay-p: the delays come from the problem's delayConfig"),
    (["--ticks", "0"], "--ticks must be a whole number from 1 to 100,000,000, got 0"),
    (["--ticks", "9", "--steps", "3"], "--ticks and --steps both say how long to run"),
])
def test_cli_lorr_mistakes(tmp_path, extra, match):
    path = _write_tiny(tmp_path)
    done = subprocess.run([sys.executable, "-m", "fleet", "simulate", "--problem", str(path), "--record", "none",
                           *extra], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 2 and match in done.stderr and "Traceback" not in done.stderr, done.stderr


def test_cli_ticks_needs_a_problem(tmp_path):
    done = subprocess.run([sys.executable, "-m", "fleet", "simulate", "--ticks", "9", "--record", "none"],
                          cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 2 and "--ticks is for League of Robot Runners problems" in done.stderr


def test_the_recording_shows_headings_and_errands(tmp_path):
    """/fleet/robots, read with the mcap library itself: every robot has a
    heading and, while it has a task, its errand, which agrees with the
    output's events (an errand reached moves the count on by one)."""
    from mcap.reader import make_reader

    path = _write_tiny(tmp_path, p_delay=0.0)
    p = read_problem(path)
    assert p.agent_counter == 3
    simulate(RunConfig(problem=path, record=tmp_path / "r.mcap", ticks=150, lorr_output=tmp_path / "o.json"))
    out = json.loads((tmp_path / "o.json").read_text())
    sizes = {t[0]: len(t[2]) // 2 for t in out["tasks"]}
    seen = {}
    with open(tmp_path / "r.mcap", "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=["/fleet/robots"]):
            for r in json.loads(message.data)["robots"]:
                assert r["heading"] in "NESW"
                if "errand" in r:
                    task, k, m = r["errand"]
                    assert m == sizes[task] and 1 <= k <= m
                    seen[(int(r["id"].split("_")[1]), task, k)] = True
    reached = {(robot, task, seq) for _, robot, task, seq in out["events"]}
    # a robot on errand k of a task has reached errands 1 .. k-1 of it
    assert all((robot, task, k - 1) in reached for robot, task, k in seen if k > 1)
    assert any(k > 1 for _, _, k in seen)


def test_a_2023_run_writes_the_2023_start_kit_layout(tmp_path):
    """A 2023 problem's output has the 2023 Start-Kit's keys and forms; its
    actualPaths, replayed here by the 2023 rules (one action a step), keep
    robots apart and put every robot on its task when it is finished."""
    text = "type octile\nheight 3\nwidth 5\nmap\n.....\n.@.@.\n.....\n"
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "m.map").write_text(text)
    (tmp_path / "a.agents").write_text("2\n0\n4\n")
    (tmp_path / "t.tasks").write_text("4\n14\n10\n2\n12\n")
    (tmp_path / "p.json").write_text(json.dumps({"mapFile": "maps/m.map", "agentFile": "a.agents", "teamSize": 2,
                                                 "taskFile": "t.tasks", "taskAssignmentStrategy": "roundrobin"}))
    done = subprocess.run([sys.executable, "-m", "fleet", "simulate", "--problem", str(tmp_path / "p.json"),
                           "--steps", "60", "--record", "none", "--lorr-output", str(tmp_path / "o.json")],
                          cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    out = json.loads((tmp_path / "o.json").read_text())
    assert list(out) == ["actionModel", "AllValid", "teamSize", "start", "numTaskFinished", "sumOfCost", "makespan",
                         "actualPaths", "plannerPaths", "plannerTimes", "errors", "events", "tasks"]
    assert out["AllValid"] == "Yes" and out["sumOfCost"] == 120 and out["makespan"] == 60
    cells = {task: (r, c) for task, r, c in out["tasks"]}
    at = [(s[0], s[1], "ESWN".index(s[2])) for s in out["start"]]
    paths = [p.split(",") for p in out["actualPaths"]]
    assert all(len(p) == 60 for p in paths)
    finished = {(t, robot, task) for robot, evs in enumerate(out["events"]) for task, t, what in evs
                if what == "finished"}
    for t in range(60):
        before = [(r, c) for r, c, _ in at]
        nxt = []
        for (r, c, h), letter in zip(at, (p[t] for p in paths), strict=True):
            if letter == "F":
                r, c = r + SK_MOVES[h][0], c + SK_MOVES[h][1]
            elif letter in "RC":
                h = (h + (1 if letter == "R" else 3)) % 4
            assert grid_rows(text)[r][c] != "@"
            nxt.append((r, c, h))
        at = nxt
        now = [(r, c) for r, c, _ in at]
        assert len(set(now)) == len(now)
        assert not any(now[i] == before[j] and now[j] == before[i] for i in range(2) for j in range(i))
        for step, robot, task in finished:
            if step == t + 1:
                assert now[robot] == cells[task]
    assert len(finished) == out["numTaskFinished"] > 5


@pytest.mark.parametrize("assign", ["greedy", "matching"])
def test_the_2026_dispatcher_can_be_an_assigner_and_keeps_tasks_with_their_robots(tmp_path, assign):
    """``--assign`` on a 2026 problem: the pool's assignment is the assigner's,
    costed by the route table, and the 2026 rule holds (a task once given stays
    with its robot: one schedule per task); the output still replays."""
    import fleet

    path = _write_tiny(tmp_path, p_delay=0.0)
    setup = fleet.prepare(fleet.RunConfig(problem=str(path), ticks=301, assign=assign,
                                          lorr_output=str(tmp_path / "out.json")))
    pool = setup.source
    assert pool.assigner.name == assign and pool.assigner.costs is not None and not pool.reassigns
    r = fleet.simulate(setup=setup)
    given = [task for _, _, task in pool.schedule_log if task >= 0]
    assert len(given) == len(set(given)) and r.collisions == 0 and pool.finished > 5
    assert pool.assigner.costs.stats["from_table"] > 0
    out = json.loads((tmp_path / "out.json").read_text())
    check_output(out, TINY_MAP, {t[0]: TINY_TASKS[t[0] % 4] for t in out["tasks"]})


def test_the_summary_prints_the_lorr_outputs_timeouts_and_longest_call(tmp_path):
    """The printed summary says what the output file says of the planner's
    calls (issue 24: 24 timeouts on fulfill-example_2500 went unsaid): the
    count over the 1 s limit and the longest call, recounted here from the
    file's plannerTimes; and a call over the limit is counted."""
    from fleet.logs.lorr import LoRROutput
    from tests.test_bad_input import tiny_problem

    done = subprocess.run([sys.executable, "-m", "fleet", "simulate", "--problem", str(tiny_problem(tmp_path)),
                           "--steps", "30", "--record", "none", "--lorr-output", str(tmp_path / "o.json")],
                          cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    times = json.loads((tmp_path / "o.json").read_text())["plannerTimes"]
    (line,) = [x for x in done.stdout.splitlines() if "LoRR timeouts" in x]
    over = sum(t > 1.0 for t in times)
    assert line.split() == ["LoRR", "timeouts", str(over), "planner", "call" if over == 1 else "calls", "over", "the",
                            "1", "s", "limit", "(numEntryTimeouts),", "longest", "call",
                            f"{1000 * max(times):.0f}", "ms"]
    out = LoRROutput(tmp_path / "x.json", [(0, 0)], [0], 1)
    out.planner_times = [0.2, 1.0000004, 1.5, 0.9]  # the second is 1.0 as the file holds it: not over
    assert out.timing() == {"entry_timeouts": 1, "time_limit_s": 1.0, "longest_call_ms": 1500.0}
