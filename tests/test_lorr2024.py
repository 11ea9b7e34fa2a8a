"""The League of Robot Runners 2024 edition: its problems read, run and checked.

A 2024 problem (``"version": "2024 LoRR"``) is a pool of multi-errand tasks,
``numTasksReveal`` times ``teamSize`` of them open at a time, robots turning
with one action a step. The checks read the recording back with the mcap
reader, an oracle that shares no code with the task pool.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import fleet
from fleet.cli import main
from fleet.envs.errors import EnvError
from fleet.envs.lorr import read_problem
from fleet.logs import iter_steps

SHARED = Path(__file__).resolve().parents[2] / "shared" / "lorr" / "2024-test"
TEST_ROUND = {"city.domain/paris_1_256_250.json": 250, "game.domain/brc202d_500.json": 500,
              "random.domain/random_32_32_20_100.json": 100, "warehouse.domain/sortation_large_2000.json": 2000,
              "warehouse.domain/warehouse_large_5000.json": 5000}
MAP = "type octile\nheight 4\nwidth 8\nmap\n........\n.@@..@@.\n........\n........\n"
TASKS = [[3, 24], [16, 5, 30], [12], [1, 26], [7, 17], [25, 2]]


def _tiny(folder: Path, **more) -> Path:
    (folder / "maps").mkdir(exist_ok=True)
    (folder / "maps" / "m.map").write_text(MAP)
    (folder / "a.agents").write_text("# version for LoRR 2024\n3\n0\n7\n31\n")
    (folder / "t.tasks").write_text(f"# version for LoRR 2024\n{len(TASKS)}\n"
                                    + "".join(",".join(map(str, t)) + "\n" for t in TASKS))
    data = {"mapFile": "maps/m.map", "agentFile": "a.agents", "teamSize": 3, "taskFile": "t.tasks",
            "numTasksReveal": 1.5, "version": "2024 LoRR", **more}
    (folder / "p.json").write_text(json.dumps(data, indent=4))
    return folder / "p.json"


@pytest.mark.parametrize(("name", "team"), TEST_ROUND.items())
def test_the_test_round_problems_read_as_2024_pools(name, team):
    if not SHARED.exists():
        pytest.skip(f"{SHARED} is absent (the LoRR problems live in ../shared/lorr)")
    p = read_problem(SHARED / name)
    assert (p.edition, p.strategy, p.tasks_reveal, p.team_size, p.agent_counter) == (2024, "pool", 1.5, team, 1)
    assert p.delay is None and len(p.errands) - 1 < len(p.tasks)  # tasks of several errands


def test_a_2024_problem_with_a_2026_key_is_refused_naming_it(tmp_path):
    with pytest.raises(EnvError, match=r"p.json: line \d+: agentCounter is a 2026 key, but the problem's version is "
                                       r"'2024 LoRR'"):
        read_problem(_tiny(tmp_path, agentCounter=3))


def test_a_2024_run_keeps_its_pool_full_and_reaches_each_errand_on_its_cell(tmp_path):
    """int(1.5 * 3) = 4 tasks are open at a time; every errand the pool says a
    robot reached is the cell the recording shows that robot on at that step."""
    path = _tiny(tmp_path)
    record = tmp_path / "run.mcap"
    problem = read_problem(path)
    seen = []

    class Pool(fleet.Observer):
        def step(self, outcome):
            seen.append(len(source.open) + int((source.task_of >= 0).sum()))  # open and assigned

    setup = fleet.prepare(fleet.RunConfig(problem=str(path), steps=120, record=str(record)))
    source = setup.source
    result = fleet.simulate(setup=setup, observers=[Pool()])
    assert result.collisions == 0 and source.finished >= 10
    assert set(seen) == {4}
    cells = {s.step: {r.id: (r.row, r.col) for r in s.robots} for s in iter_steps(record)}
    tasks = {k: problem.task_cells(line) for k, _, line in source.reveal_log}
    for step, robot, task, done in source.events:
        cell = problem.warehouse.cell(int(tasks[task][done - 1]))
        assert cells[step][f"robot_{robot}"] == cell, (step, robot, task, done)


def test_fleet_simulate_reads_a_2024_problem(tmp_path, capsys):
    assert main(["simulate", "--problem", str(_tiny(tmp_path)), "--steps", "60", "--record", "none"]) == 0
    out = capsys.readouterr().out
    assert "(LoRR 2024, pool tasks)" in out and "collisions       0" in out


@pytest.mark.parametrize("incremental", [False, True])
@pytest.mark.parametrize("assign", ["greedy", "matching"])
def test_reassignment_moves_only_tasks_not_yet_opened(tmp_path, assign, incremental, monkeypatch):
    """With an assigner on a 2024 problem, a task may change robots until its
    first errand is reached, never after; every errand is reached by the
    robot the task was last given to; the pool stays full. ``incremental``:
    the same with only the robots a newly opened task might suit offered
    again (what a large fleet gets, beyond ``REOFFER_PAIRS``)."""
    if incremental:
        monkeypatch.setattr("fleet.envs.lorr_tasks.REOFFER_PAIRS", 0)
    path = _tiny(tmp_path)
    setup = fleet.prepare(fleet.RunConfig(problem=str(path), steps=150, assign=assign))
    pool = setup.source
    assert pool.reassigns
    result = fleet.simulate(setup=setup)
    assert result.collisions == 0 and pool.finished >= 10
    holder: dict[int, int] = {}
    timeline = sorted([(t, 0, r, task) for t, r, task in pool.schedule_log]
                      + [(t, 1, r, task) for t, r, task, _ in pool.events])
    opened: set[int] = set()
    moved = 0
    for _, kind, robot, task in timeline:
        if kind == 0:  # a schedule
            assert task not in opened, f"task {task} was given to robot {robot} after it was opened"
            moved += task in holder and holder[task] != robot
            holder[task] = robot
        else:  # an errand reached
            assert holder.get(task) == robot
            opened.add(task)
    assert moved > 0  # reassignment happened


def test_assign_needs_something_to_choose():
    with pytest.raises(fleet.envs.errors.FleetError, match="--assign greedy: with an endless backlog"):
        fleet.prepare(fleet.RunConfig(assign="greedy"))
    with pytest.raises(fleet.envs.errors.FleetError, match="not to endpoints tasks"):
        fleet.prepare(fleet.RunConfig(assign="matching", tasks="endpoints"))


def test_the_2024_output_replays_to_the_recorded_run(tmp_path):
    """``--lorr-output`` of a 2024 problem: the Start-Kit v2.1.2's keys; its
    ``actualPaths`` replayed by the MAPF_T rules (written out here, from the
    kit's action model) give the cells the recording shows, and every event's
    errand is the cell its robot stands on at that step."""
    path, out, record = _tiny(tmp_path), tmp_path / "out.json", tmp_path / "run.mcap"
    fleet.simulate(fleet.RunConfig(problem=str(path), steps=80, assign="matching", lorr_output=str(out),
                                   record=str(record)))
    data = json.loads(out.read_text())
    assert list(data)[:9] == ["actionModel", "version", "teamSize", "numTaskFinished", "makespan",
                              "numPlannerErrors", "numScheduleErrors", "numEntryTimeouts", "start"]
    assert data["version"] == "2024 LoRR" and data["numPlannerErrors"] == 0 and data["scheduleErrors"] == []
    moves = {"E": (0, 1), "S": (1, 0), "W": (0, -1), "N": (-1, 0)}
    turn_right = {"E": "S", "S": "W", "W": "N", "N": "E"}
    turn_left = {v: k for k, v in turn_right.items()}
    steps = {s.step: {r.id: (r.row, r.col) for r in s.robots} for s in iter_steps(record)}
    for k, ((row, col, facing), letters) in enumerate(zip(data["start"], data["actualPaths"], strict=True)):
        for t, a in enumerate(letters.split(","), start=1):
            if a == "F":
                row, col = row + moves[facing][0], col + moves[facing][1]
            elif a == "R":
                facing = turn_right[facing]
            elif a == "C":
                facing = turn_left[facing]
            assert steps[t][f"robot_{k}"] == (row, col), (k, t, a)
    cells = {task: errands for task, _, errands in data["tasks"]}
    for t, robot, task, done in data["events"]:
        assert steps[t][f"robot_{robot}"] == tuple(cells[task][2 * done - 2: 2 * done])
    assert data["numTaskFinished"] == sum(1 for _, _, task, done in data["events"] if 2 * done == len(cells[task]))


def _kit_task_manager(data: dict, problem_path: Path) -> dict:
    """The 2024 Start-Kit's task manager (v2.1.2, ``TaskManager::update_tasks``),
    written from its source for this test and sharing nothing with fleet:
    after step t's move, (a) the schedule changes logged at t are validated
    (the task open, not given twice, an opened task never taken from its
    robot) and applied, (b) each robot on its task's next errand reaches it,
    (c) the pool is filled again to ``int(numTasksReveal * teamSize)`` from
    the task file, wrapping around. Returns the events, tasks and tasks
    finished the kit would write for ``data``'s paths and schedules."""
    spec = json.loads(problem_path.read_text())
    width = int(problem_path.parent.joinpath(spec["mapFile"]).read_text().split("width")[1].split()[0])
    lines = [x for x in problem_path.parent.joinpath(spec["taskFile"]).read_text().splitlines()
             if x.strip() and not x.startswith("#")][1:]
    errands = [[int(v) for v in x.split(",")] for x in lines]
    n = data["teamSize"]
    size = int(spec["numTasksReveal"] * n)
    moves = {"E": (0, 1), "S": (1, 0), "W": (0, -1), "N": (-1, 0)}
    right = {"E": "S", "S": "W", "W": "N", "N": "E"}
    left = {v: k for k, v in right.items()}
    where = [[r, c, h] for r, c, h in data["start"]]
    paths = [p.split(",") for p in data["actualPaths"]]
    changes: dict[int, list[tuple[int, int]]] = {}
    for robot, text in enumerate(data["actualSchedule"]):
        for item in filter(None, text.split(",")):
            t, task = map(int, item.split(":"))
            changes.setdefault(t, []).append((robot, task))
    ongoing: dict[int, list] = {}  # task id -> [cells, errands done]
    tasks, events, finished, revealed = [], [], 0, 0
    holder = [-1] * n
    logs: list[list[tuple[int, int]]] = [[] for _ in range(n)]

    def reveal(t):
        nonlocal revealed
        while len(ongoing) < size:
            cells = errands[revealed % len(errands)]
            ongoing[revealed] = [cells, 0]
            tasks.append([revealed, t, [v for c in cells for v in divmod(c, width)]])
            revealed += 1

    reveal(0)
    for t in range(1, len(paths[0]) + 1):
        for robot, (r, c, h) in enumerate(where):
            a = paths[robot][t - 1]
            if a == "F":
                where[robot] = [r + moves[h][0], c + moves[h][1], h]
            elif a in "RC":
                where[robot][2] = (right if a == "R" else left)[h]
        proposed = list(holder)
        for robot, task in changes.get(t, []):
            proposed[robot] = task
        given = [x for x in proposed if x != -1]
        assert all(x in ongoing for x in given), f"step {t}: a task not open is scheduled"
        assert len(given) == len(set(given)), f"step {t}: a task is given to two robots"
        for robot, old in enumerate(holder):
            assert old == -1 or ongoing[old][1] == 0 or proposed[robot] == old, f"step {t}: robot {robot}'s task moved"
        holder = proposed
        for robot, task in enumerate(holder):  # the kit logs a robot's schedule when it differs from the last logged
            if not logs[robot] or logs[robot][-1][1] != task:
                logs[robot].append((t, task))
        for robot, task in enumerate(holder):
            if task == -1:
                continue
            cells, done = ongoing[task]
            if where[robot][0] * width + where[robot][1] == cells[done]:
                ongoing[task][1] = done = done + 1
                events.append([t, robot, task, done])
                if done == len(cells):
                    del ongoing[task]
                    holder[robot] = -1
                    finished += 1
        reveal(t)
    schedules = [",".join(f"{t}:{task}" for t, task in log) for log in logs]
    return {"events": events, "tasks": tasks, "numTaskFinished": finished, "actualSchedule": schedules}


@pytest.mark.parametrize(("assign", "reveal"), [(None, 1.5), ("greedy", 1.5), ("matching", 1.5), ("roundrobin", 1.5),
                                                ("matching", 0.5)])
def test_the_2024_output_is_what_the_kits_task_manager_makes_of_it(tmp_path, assign, reveal):
    """The schedules of a 2024 output, replayed by the kit's task manager
    (``_kit_task_manager``) with its paths, give the file's own events, tasks
    and tasks finished: every schedule is logged at the step it takes effect,
    and none is one the kit would refuse. With fewer tasks than robots (0.5 a
    robot: one task for three) the robots given nothing first are logged
    ``1:-1``, as the kit logs them."""
    path, out = _tiny(tmp_path, numTasksReveal=reveal), tmp_path / "out.json"
    fleet.simulate(fleet.RunConfig(problem=str(path), steps=120, assign=assign, lorr_output=str(out)))
    data = json.loads(out.read_text())
    kit = _kit_task_manager(data, path)
    assert all(s.startswith("1:") for s in data["actualSchedule"])  # the kit logs every robot's first schedule
    assert data["numTaskFinished"] >= (10 if reveal > 1 else 3)
    assert {k: data[k] for k in kit} == kit
    if reveal < 1:
        assert sum(s.startswith("1:-1") for s in data["actualSchedule"]) == 2


class _Learned(fleet.Observer):
    """The route states each step learned, from the scheduler's tables' own counts."""

    def __init__(self):
        self.per_step, self._last = [], 0

    def _total(self, sched) -> int:
        return sum(t.stats["learned"] * t.n_states for t in (sched.table, sched.turn_table))

    def start(self, first):
        self._last = self._total(first.scheduler)

    def step(self, outcome):
        now = self._total(outcome.scheduler)
        self.per_step.append(now - self._last)
        self._last = now


def test_route_learning_a_step_stays_within_learn_states(tmp_path):
    """``learn_states``: no step learns more route states than it allows (the
    tables' own counts); robots whose goals do not fit wait, are counted, and
    the run still finishes its tasks without a collision. Without the cap the
    first goals are learned before the first step, as before."""
    path = _tiny(tmp_path)
    w = read_problem(path).warehouse
    budget = 2 * (w.n_cells + 4 * w.n_cells)  # two goals a step, grid and turn rows
    seen = _Learned()
    r = fleet.simulate(fleet.RunConfig(problem=str(path), steps=120, learn_states=budget), observers=[seen])
    assert max(seen.per_step) <= budget and sum(seen.per_step) > budget
    assert r.collisions == 0 and r.metrics["pool"]["tasks_finished"] >= 10
    assert r.stats["waited_for_routes"] > 0
    free = fleet.simulate(fleet.RunConfig(problem=str(path), steps=120, learn_states=10**9))
    assert free.stats["waited_for_routes"] == 0
