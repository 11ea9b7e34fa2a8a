"""LoRR 2023 problems: the reader (every error pinned), the three assignment
orders against hand-computed lists, the env run on a problem, and the real
problems of ../shared/lorr checked against their text, not the project's parser."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from fleet.envs.errors import EnvError, FleetError
from fleet.envs.lorr import LoRRTasks, Problem, read_problem
from fleet.envs.maps import parse_map
from fleet.envs.tasks import TO_PICK, TaskSource
from fleet.envs.warehouse_v0 import parallel_env
from tests.oracle import grid_rows, passable_cells
from tests.test_env import _quiet

LORR = Path(__file__).resolve().parents[2] / "shared" / "lorr"
WAIT = 4

# 3 x 5, obstacles '@' and 'T', task letters 'S' and 'E'; linear index = row * 5 + col.
TINY_MAP = """type octile
height 3
width 5
map
.@S..
..@E.
T....
"""
TINY_WIDTH = 5


def write_problem(folder: Path, agents="2\n0\n4\n", tasks="3\n2\n8\n14\n", map_text=TINY_MAP, name="p",
                  **keys) -> Path:
    """Write a problem (map, agents, tasks, JSON) into ``folder``; ``keys``
    override the JSON's (``None`` drops a key)."""
    (folder / "maps").mkdir(exist_ok=True)
    (folder / "maps" / f"{name}.map").write_text(map_text)
    (folder / f"{name}.agents").write_bytes(agents.encode() if isinstance(agents, str) else agents)
    (folder / f"{name}.tasks").write_bytes(tasks.encode() if isinstance(tasks, str) else tasks)
    data = {"mapFile": f"maps/{name}.map", "agentFile": f"{name}.agents", "teamSize": 2, "taskFile": f"{name}.tasks",
            "numTasksReveal": 1, "taskAssignmentStrategy": "roundrobin"}
    data.update(keys)
    data = {k: v for k, v in data.items() if v is not None}
    path = folder / f"{name}.json"
    path.write_text(json.dumps(data, indent=4))
    return path


def counted(values) -> str:
    return f"{len(values)}\n" + "".join(f"{v}\n" for v in values)


def oracle_id(map_text: str, linear: int, width: int) -> int:
    """The cell id of a linear index, from the map text: its rank among passable cells, row-major."""
    return passable_cells(map_text).index(divmod(linear, width))


# ------------------------------------------------------------------ reading
def test_reads_a_tiny_problem_and_converts_linear_indices(tmp_path):
    starts, tasks = [0, 4, 11, 8], [2, 8, 14, 5, 6, 9]
    path = write_problem(tmp_path, agents=counted(starts), tasks=counted(tasks), teamSize=4,
                         taskAssignmentStrategy="greedy", numTasksReveal=2)
    p = read_problem(path)
    assert p.team_size == 4 and p.strategy == "greedy" and p.tasks_reveal == 2 and p.source == path
    assert p.starts.dtype == np.int32 and p.tasks.dtype == np.int32
    assert p.starts.tolist() == [oracle_id(TINY_MAP, v, TINY_WIDTH) for v in starts]
    assert p.tasks.tolist() == [oracle_id(TINY_MAP, v, TINY_WIDTH) for v in tasks]
    assert p.start_cells == tuple(divmod(v, TINY_WIDTH) for v in starts)
    assert p.name == "p"
    assert not p.starts.flags.writeable and not p.tasks.flags.writeable
    assert repr(p) == (f"Problem(source={str(path)!r}, map=Warehouse(name='p', shape=(3, 5), cells=12, stations=0), "
                       "team_size=4, tasks=6, strategy='greedy', tasks_reveal=2)")


def test_defaults_spellings_comments_and_line_endings(tmp_path):
    path = write_problem(tmp_path, numTasksReveal=None, taskAssignmentStrategy=None)
    p = read_problem(path)
    assert (p.tasks_reveal, p.strategy) == (1, "roundrobin")  # the format doc's (=1) and (=roundrobin)
    assert read_problem(write_problem(tmp_path, taskAssignmentStrategy="roundrobin_fixed")).strategy \
        == "roundrobin-fixed"  # the Start-Kit's spelling
    p = read_problem(write_problem(tmp_path, agents="# starts\n2\n# robot 0\n0\n4\n\n\n",
                                   tasks=b"3\r\n2\r\n8\r\n14"))
    assert p.start_cells == ((0, 0), (0, 4)) and p.warehouse.cells_of(p.tasks) == ((0, 2), (1, 3), (2, 4))
    with pytest.raises(EnvError, match=r"p\.agents: line 5: start 7 is \(row, col\) = \(1, 2\)"):
        read_problem(write_problem(tmp_path, agents="# starts\n2\n# robot 0\n0\n7\n"))  # lines keep their numbers


def test_more_agents_than_team_size_uses_the_first(tmp_path):
    p = read_problem(write_problem(tmp_path, agents=counted([4, 0, 3, 3]), teamSize=2))
    assert p.start_cells == ((0, 4), (0, 0))  # the Start-Kit's read_int_vec(agentFile, teamSize); 3, 3 unused


def _json_bytes(data: bytes):
    def make(folder):
        path = write_problem(folder)
        path.write_bytes(data)
        return path
    return make


def _json_text(text: str):
    return _json_bytes(text.encode())


def _with(**changes):
    """A problem whose JSON keys or files differ from ``write_problem``'s defaults."""
    return lambda folder: write_problem(folder, **changes)


ERRORS = [
    ("no problem", lambda f: f / "nope.json", r"nope\.json: no such problem file"),
    ("bad json", _json_text('{\n  "mapFile": "maps/p.map",\n  "teamSize": ,\n}'),
     r"p\.json: line 3, column 15: bad JSON \(Expecting value\)"),
    ("not an object", _json_text("[1, 2]"), r"p\.json: expected a JSON object of problem keys, got a list"),
    ("not utf-8", _json_bytes(b'{"mapFile": "\xff"}'),
     r"p\.json: line 1: not a JSON text file \(byte 13 is not UTF-8\)"),
    ("missing mapFile", _with(mapFile=None), r"p\.json: missing key 'mapFile' \(expected a path\)"),
    ("missing teamSize", _with(teamSize=None), r"p\.json: missing key 'teamSize' \(expected an integer\)"),
    ("missing taskFile", _with(taskFile=None), r"missing key 'taskFile'"),
    ("teamSize text", _with(teamSize="2"), r"p\.json: line 4: teamSize must be an integer, got '2'"),
    ("teamSize bool", _with(teamSize=True), r"line 4: teamSize must be an integer, got True"),
    ("teamSize float", _with(teamSize=2.0), r"line 4: teamSize must be an integer, got 2\.0"),
    ("teamSize zero", _with(teamSize=0), r"line 4: teamSize must be at least 1, got 0"),
    ("mapFile number", _with(mapFile=3), r"p\.json: line 2: mapFile must be a path, got 3"),
    ("mapFile empty", _with(mapFile=" "), r"line 2: mapFile is empty"),
    ("no map", _with(mapFile="maps/nope.map"), r"p\.json: line 2: mapFile 'maps/nope\.map': no such map \("),
    ("no agents", _with(agentFile="nope.agents"), r"line 3: agentFile 'nope\.agents': no such agents file"),
    ("no tasks file", _with(taskFile="nope.tasks"), r"line 5: taskFile 'nope\.tasks': no such tasks file"),
    ("unknown strategy", _with(taskAssignmentStrategy="fifo"),
     r"line 7: unknown taskAssignmentStrategy 'fifo' \(expected one of greedy, roundrobin, roundrobin-fixed\)"),
    ("strategy number", _with(taskAssignmentStrategy=1), r"unknown taskAssignmentStrategy 1"),
    ("reveal zero", _with(numTasksReveal=0), r"line 6: numTasksReveal must be an integer of at least 1, got 0"),
    ("reveal text", _with(numTasksReveal="1"), r"numTasksReveal must be an integer of at least 1, got '1'"),
    ("reveal fraction", _with(numTasksReveal=1.5), r"line 6: numTasksReveal 1\.5 is fractional, the task-pool "
     r"multiplier of the 2024 and 2026 editions, but the problem names neither"),
    ("2026 reveal", _with(agentCounter=3, numTasksReveal=0), r"line 6: numTasksReveal must be a number above 0"),
    ("2026 counter", _with(agentCounter=0), r"line 8: agentCounter must be an integer from 1 to 1000 .*got 0"),
    ("2026 size", _with(agentSize=1.5), r"line 8: agentSize must be a number above 0 and at most 1.*got 1\.5"),
    ("2026 delay object", _with(delayConfig=[1]), r"line 8: delayConfig must be an object .*got \[1\]"),
    ("2026 delay key", _with(delayConfig={"pDelays": 0.1}), r"line 8: unknown delayConfig key 'pDelays'"),
    ("2026 delay p", _with(delayConfig={"pDelay": 2}), r"line 8: delayConfig pDelay must be a number from 0 to 1, "
     r"got 2"),
    ("2026 delay model", _with(delayConfig={"eventModel": "gauss"}), r"eventModel must be 'bernoulli' or "
     r"'poisson', got 'gauss'"),
    ("2026 delay range", _with(delayConfig={"minDelay": 5, "maxDelay": 2}), r"maxDelay 2 is below minDelay 5"),
    ("2026 errands blank", _with(tasks="3\n2,8\n\n14\n", agentCounter=3),
     r"p\.tasks: line 3: expected one task \(its errands' linear cell indices, comma-separated\), got a blank line"),
    ("2026 errands count", _with(tasks="3\n2,8\n14\n", agentCounter=3), r"says 3 tasks, but 2 follow"),
    ("bad map", _with(map_text=".@x\n"), r"p\.map: line 1, column 3: unknown cell 'x'.*\(the mapFile of .*p\.json\)"),
    ("team larger", _with(teamSize=3), r"p\.agents: line 1: 2 robots, fewer than teamSize 3 \(.*p\.json: line 4\)"),
    ("count over", _with(agents="3\n0\n4\n"), r"p\.agents: line 1: says 3 robots, but 2 follow \(lines 2 to 3\)"),
    ("count under", _with(tasks="2\n2\n8\n14\n"), r"p\.tasks: line 1: says 2 tasks, but 3 follow \(lines 2 to 4\)"),
    ("count none", _with(agents="2\n"), r"p\.agents: line 1: says 2 robots, but 0 follow$"),
    ("count negative", _with(tasks="-1\n"), r"p\.tasks: line 1: the number of tasks must be at least 0, got -1"),
    ("no tasks", _with(tasks="0\n"), r"p\.tasks: line 1: no tasks \(the count is 0\)"),
    ("empty", _with(agents=""), r"p\.agents: no numbers in the file \(expected the number of robots on its first"),
    ("blank", _with(agents="\n\n"), r"p\.agents: no numbers in the file"),
    ("count word", _with(agents="two\n0\n4\n"),
     r"p\.agents: line 1, column 1: expected the number of robots, got 'two'"),
    ("letters", _with(agents="2\n0\nx4\n"),
     r"p\.agents: line 3, column 1: expected one start \(a linear cell index row \* width \+ col\), got 'x4'"),
    ("fraction", _with(tasks="3\n2\n8.5\n14\n"), r"p\.tasks: line 3, column 2: expected one task .*got '8\.5'"),
    ("inner minus", _with(tasks="3\n2\n8-1\n14\n"), r"p\.tasks: line 3, column 2: expected one task .*got '8-1'"),
    ("lone minus", _with(tasks="3\n2\n-\n14\n"), r"p\.tasks: line 3, column 1: expected one task .*got '-'"),
    ("minus at end", _with(tasks="3\n2\n8\n-"), r"p\.tasks: line 4, column 1: .*got '-'"),
    ("two numbers", _with(agents="2\n0 4\n4\n"), r"p\.agents: line 2: expected one start .*got '0 4'"),
    ("two counts", _with(agents="2 3\n0\n4\n"), r"p\.agents: line 1: expected the number of robots, got '2 3'"),
    ("blank inside", _with(agents="2\n0\n\n4\n"), r"p\.agents: line 3: expected one start .*got a blank line"),
    ("blank first", _with(agents="\n2\n0\n4\n"), r"p\.agents: line 1: expected the number of robots, got a blank"),
    ("non-ascii", _with(tasks="3\n2\n8\n1٤\n".encode()), r"p\.tasks: line 4, column 2: expected one task"),
    ("too large", _with(tasks="3\n2\n8\n1234567890123456789012\n"),
     r"p\.tasks: line 4: '1234567890123456789012' is too large for a cell index"),
    ("negative", _with(agents="2\n-1\n4\n"),
     r"p\.agents: line 2: start -1 is off the map: \(row, col\) = \(-1, 4\) on a 3 x 5 map \(indices 0 to 14\)"),
    ("off the map", _with(tasks="3\n2\n15\n14\n"),
     r"p\.tasks: line 3: task 15 is off the map: \(row, col\) = \(3, 0\)"),
    ("obstacle start", _with(agents="2\n0\n1\n"),
     r"p\.agents: line 3: start 1 is \(row, col\) = \(0, 1\), an obstacle \(.*p\.map: line 5, column 2\)"),
    ("tree task", _with(tasks="3\n2\n10\n14\n"),
     r"p\.tasks: line 3: task 10 is \(row, col\) = \(2, 0\), an obstacle \(.*p\.map: line 7, column 1\)"),
    ("unused agent off the map", _with(agents="3\n0\n4\n99\n"), r"p\.agents: line 4: start 99 is off the map"),
    ("same start", _with(agents=counted([0, 4, 3, 4]), teamSize=4),
     r"p\.agents: line 5: robot 3 starts on 4 \(row, col\) = \(0, 4\), where robot 1 \(line 3\) starts too"),
    ("errands", _with(tasks="3\n2\n8,9\n14\n"),
     r"p\.tasks: line 3: '8,9' is a task of several errands, which only a LoRR 2026 problem has"),
]


@pytest.mark.parametrize(("make", "match"), [e[1:] for e in ERRORS], ids=[e[0] for e in ERRORS])
def test_errors_name_file_line_and_value(tmp_path, make, match):
    path = make(tmp_path)
    with pytest.raises(EnvError, match=match) as caught:
        read_problem(path)
    assert isinstance(caught.value, FleetError)


def test_a_bad_line_deep_in_a_big_file_is_named(tmp_path):
    tasks = [2, 8, 14] * 100_000
    text = counted(tasks).splitlines()
    text[250_001] = "8x"
    with pytest.raises(EnvError, match=r"p\.tasks: line 250002, column 2: expected one task .*got '8x'"):
        read_problem(write_problem(tmp_path, tasks="\n".join(text) + "\n"))
    text[250_001] = "7"
    with pytest.raises(EnvError, match=r"p\.tasks: line 250002: task 7 is \(row, col\) = \(1, 2\), an obstacle"):
        read_problem(write_problem(tmp_path, tasks="\n".join(text) + "\n"))
    text[250_001] = "3"  # (0, 3), passable
    assert len(read_problem(write_problem(tmp_path, tasks="\n".join(text) + "\n")).tasks) == 300_000


def test_problem_checks_its_fields():
    w = parse_map("...")
    with pytest.raises(EnvError, match=r"strategy must be one of greedy, roundrobin, roundrobin-fixed \(2023\) "
                                       r"or 'pool' \(2026\), got 'fifo'"):
        Problem(w, [0], [1], "fifo", 1, 1, Path("p.json"))
    with pytest.raises(EnvError, match="2 starts for team_size 1"):
        Problem(w, [0, 1], [1], "greedy", 1, 1, Path("p.json"))
    with pytest.raises(EnvError, match=r"tasks must be cell ids of the map \(0 to 2\)"):
        Problem(w, [0], [3], "greedy", 1, 1, Path("p.json"))


# ---------------------------------------------------------- assignment
def _source(strategy, n, m, reveal=1):
    """A LoRRTasks on a 1 x 10 corridor whose task j (in file order) is at cell 9 - j,
    so that a goal cell tells its task's line."""
    w = parse_map("." * 10)
    problem = Problem(w, np.arange(n), 9 - np.arange(m), strategy, n, reveal, Path("p.json"))
    src = LoRRTasks(problem)
    rng = np.random.default_rng(0)
    src.reset(w, n, rng)
    return src, rng


def _line(task):
    return None if task is None else 9 - task[0]


def test_roundrobin_wraps_round_the_file():
    src, rng = _source("roundrobin", n=2, m=5)
    assert src.lifelong and isinstance(src, TaskSource)
    # robot i's k-th task is line (i + 2k) mod 5 of the file
    assert [_line(src.assign(0, 0, rng)) for _ in range(7)] == [0, 2, 4, 1, 3, 0, 2]
    assert [_line(src.assign(1, 0, rng)) for _ in range(6)] == [1, 3, 0, 2, 4, 1]
    assert src.assign(0, 0, rng)[1] == TO_PICK
    # ids count tasks as revealed: robot 0 then 1 at reset, then in the order asked
    src, rng = _source("roundrobin", n=2, m=5)
    assert src.task_ids().tolist() == [0, 1]
    src.assign(0, 0, rng), src.assign(1, 0, rng)  # the first tasks
    src.assign(1, 0, rng)
    assert src.task_ids().tolist() == [0, 2]
    src.assign(0, 0, rng)
    src.assign(0, 0, rng)
    assert src.task_ids().tolist() == [4, 2]


def test_roundrobin_fixed_stops_at_the_end_of_the_file():
    src, rng = _source("roundrobin-fixed", n=2, m=5)
    assert not src.lifelong
    assert [_line(src.assign(0, 0, rng)) for _ in range(5)] == [0, 2, 4, None, None]
    lines, ids = [], []
    for _ in range(3):
        lines.append(_line(src.assign(1, 0, rng)))
        ids.append(int(src.task_ids()[1]))
    assert lines == [1, 3, None]
    assert ids == [3, 4, -1]  # the Start-Kit numbers robot 0's three tasks 0..2, then robot 1's
    src, rng = _source("roundrobin-fixed", n=3, m=2)  # robot 2 has no task at all
    assert [_line(src.assign(i, 0, rng)) for i in range(3)] == [0, 1, None]


def test_greedy_gives_the_next_line_to_whoever_asks():
    src, rng = _source("greedy", n=2, m=5)
    assert not src.lifelong
    assert [_line(src.assign(0, 0, rng)), _line(src.assign(1, 0, rng))] == [0, 1]
    assert [_line(src.assign(r, 0, rng)) for r in (1, 1, 0, 0, 1)] == [2, 3, 4, None, None]
    src, rng = _source("greedy", n=2, m=3)
    src.assign(0, 0, rng), src.assign(1, 0, rng)
    assert _line(src.assign(1, 0, rng)) == 2 and src.task_ids().tolist() == [0, 2]  # ids are file lines


def test_reveal_holds_several_tasks_per_robot():
    src, rng = _source("roundrobin", n=2, m=5, reveal=2)
    cell = {j: 9 - j for j in range(5)}
    # at reset robot 0 sees lines 0, 2 (ids 0, 1), then robot 1 lines 1, 3 (ids 2, 3)
    assert src.revealed(0) == [(0, cell[0]), (1, cell[2])] and src.revealed(1) == [(2, cell[1]), (3, cell[3])]
    assert _line(src.assign(0, 0, rng)) == 0
    assert _line(src.assign(0, 0, rng)) == 2 and src.revealed(0) == [(1, cell[2]), (4, cell[4])]
    src, rng = _source("greedy", n=2, m=5, reveal=2)
    assert [t for t, _ in src.revealed(0)] == [0, 1] and [t for t, _ in src.revealed(1)] == [2, 3]
    src.assign(0, 0, rng), src.assign(1, 0, rng)
    assert [_line(src.assign(0, 0, rng)) for _ in range(3)] == [1, 4, None]


def test_source_checks_its_problem_and_env():
    src, rng = _source("greedy", n=2, m=3)
    with pytest.raises(EnvError, match=r"p\.json: the problem has teamSize 2 but the environment has n_robots=3"):
        src.reset(src.problem.warehouse, 3, rng)
    with pytest.raises(EnvError, match=r"the environment's map Warehouse\(.*shape=\(1, 9\).*is not the problem's"):
        src.reset(parse_map("." * 9), 2, rng)
    src.reset(parse_map("." * 10), 2, rng)  # an equal map is fine
    with pytest.raises(EnvError, match="LoRRTasks needs a Problem"):
        LoRRTasks("p.json")


# ------------------------------------------------------------------ the env
def _env(problem, **kwargs):
    return parallel_env(map=problem.warehouse, n_robots=problem.team_size, tasks=LoRRTasks(problem),
                        starts=problem.start_cells, shelves="block", **kwargs)


def test_env_runs_a_tiny_problem(tmp_path):
    # one robot on a corridor 0..4: tasks at 0 (where it starts), 0 again, 2, 4
    corridor = "type octile\nheight 1\nwidth 5\nmap\n.....\n"
    p = read_problem(write_problem(tmp_path, map_text=corridor, agents="1\n0\n", tasks=counted([0, 0, 2, 4]),
                                   teamSize=1, taskAssignmentStrategy="roundrobin-fixed"))
    e = _env(p)
    _, infos = e.reset(seed=0)
    assert infos["robot_0"]["goal"] == (0, 0) and e.tasks.task_ids().tolist() == [0]
    goals, done = [], []
    for action in (WAIT, WAIT, 1, 1, WAIT, 1, 1):  # a task on its own cell is finished by a step there, one a step
        _, _, terms, _, infos = e.step({"robot_0": action})
        goals.append(infos["robot_0"]["goal"])
        done.append(infos["robot_0"]["tasks_completed"])
    assert goals == [(0, 0), (0, 2), (0, 2), (0, 4), (0, 4), (0, 4), None]
    assert done == [1, 2, 2, 3, 3, 3, 4]
    assert terms == {"robot_0": True} and e.tasks.task_ids().tolist() == [-1]


def test_env_on_a_tiny_problem_passes_pettingzoo(tmp_path):
    open_map = "type octile\nheight 4\nwidth 6\nmap\n......\n.@@.S.\n..E...\n......\n"
    p = read_problem(write_problem(tmp_path, map_text=open_map, agents=counted([0, 5, 18, 23]),
                                   tasks=counted([4, 14, 2, 20, 9, 16, 11]), teamSize=4))
    _quiet(parallel_api_test, _env(p, max_cycles=200), num_cycles=200)


# --------------------------------------------------- the real 2023 problems
def _shared(*parts) -> Path:
    path = LORR.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} is absent (the LoRR problems live in ../shared/lorr)")
    return path


def _numbers(path: Path) -> list[int]:
    lines = path.read_text().split("\n")
    n = int(lines[0])
    return [int(x) for x in lines[1:n + 1]]


def _map_oracle(path: Path) -> tuple[int, np.ndarray, np.ndarray]:
    """(width, passable by linear index, cell id by linear index) from the map text."""
    rows = grid_rows(path.read_text())
    passable = np.array([ch not in "@T" for row in rows for ch in row])
    return len(rows[0]), passable, np.cumsum(passable) - 1


def test_every_2023_problem_reads_and_matches_its_text():
    folder = _shared("2023")
    problems = sorted(folder.glob("*.json"))
    assert len(problems) == 27
    maps, tasks_of = {}, {}
    for path in problems:
        data = json.loads(path.read_text())
        p = read_problem(path)
        assert p.team_size == data["teamSize"] == len(p.starts), path
        assert p.strategy == data["taskAssignmentStrategy"] and p.tasks_reveal == data["numTasksReveal"]
        if data["mapFile"] not in maps:
            maps[data["mapFile"]] = _map_oracle(folder / data["mapFile"])
        width, passable, ids = maps[data["mapFile"]]
        assert p.warehouse.width == width
        starts = np.array(_numbers(folder / data["agentFile"])[: data["teamSize"]])
        assert passable[starts].all(), path
        assert len(set(starts.tolist())) == len(starts), path
        assert p.starts.tolist() == ids[starts].tolist(), path
        if data["taskFile"] not in tasks_of:
            tasks_of[data["taskFile"]] = np.array(_numbers(folder / data["taskFile"]))
        tasks = tasks_of[data["taskFile"]]
        assert passable[tasks].all(), path
        assert np.array_equal(p.tasks, ids[tasks]), path
        assert [divmod(int(v), width) for v in starts[:5]] == list(p.start_cells[:5])


def test_the_2026_problem_reads_and_matches_its_text():
    path = _shared("2026", "fulfill-example_2500.json")
    data = json.loads(path.read_text())
    p = read_problem(path)
    assert (p.edition, p.strategy, p.team_size, p.agent_counter, p.agent_size, p.tasks_reveal) == \
        (2026, "pool", data["teamSize"], data["agentCounter"], data["agentSize"], data["numTasksReveal"])
    d = data["delayConfig"]
    assert (p.delay.seed, p.delay.min_delay, p.delay.max_delay, p.delay.event_model, p.delay.p_delay,
            p.delay.duration_model, p.delay.gauss_mean_ratio, p.delay.gauss_std_ratio) == \
        (d["seed"], d["minDelay"], d["maxDelay"], d["eventModel"], d["pDelay"], d["durationModel"],
         d["gaussMeanRatio"], d["gaussStdRatio"])
    width, passable, ids = _map_oracle(path.parent / data["mapFile"])
    lines = [ln for ln in (path.parent / data["taskFile"]).read_text().split("\n") if ln and not ln.startswith("#")]
    tasks = [[int(x) for x in ln.split(",")] for ln in lines[1:]]
    assert int(lines[0]) == len(tasks) == p.n_tasks
    for k in (0, 1, len(tasks) // 2, len(tasks) - 1):
        assert p.task_cells(k).tolist() == [int(ids[v]) for v in tasks[k]]
    assert np.diff(p.errands).tolist() == [len(t) for t in tasks]
    agents = [int(ln) for ln in (path.parent / data["agentFile"]).read_text().split("\n")
              if ln and not ln.startswith("#")][1:]
    assert p.starts.tolist() == [int(ids[v]) for v in agents[: p.team_size]]
    assert all(passable[v] for t in tasks for v in t)


def test_warehouse_small_10_in_the_env():
    path = _shared("2023", "warehouse_small_10.json")
    p = read_problem(path)
    width, _, _ = _map_oracle(path.parent / "maps" / "warehouse_small.map")
    tasks = _numbers(path.parent / "tasks" / "warehouse_small.tasks")
    starts = _numbers(path.parent / "agents" / "warehouse_small_10.agents")
    assert all(s != t for s, t in zip(starts, tasks[:10], strict=True))  # so that nobody finishes a task by waiting
    expected = {f"robot_{i}": divmod(tasks[i], width) for i in range(10)}  # roundrobin: robot i's first is line i
    e = _env(p)
    _, infos = e.reset(seed=0)
    assert {a: info["goal"] for a, info in infos.items()} == expected
    for _ in range(3):
        _, _, _, _, infos = e.step({a: WAIT for a in e.agents})
        assert {a: info["goal"] for a, info in infos.items()} == expected
    assert e.tasks.task_ids().tolist() == list(range(10))
    _quiet(parallel_api_test, _env(p, max_cycles=300), num_cycles=300)


def test_assign_roundrobin_is_what_a_roundrobin_file_does_and_nothing_else_applies(tmp_path):
    """``--assign roundrobin`` on a 2023 round-robin problem is that problem's own
    run; any assigner on a greedy-strategy file, or greedy on either, is refused
    naming the file's strategy."""
    import fleet

    rr = write_problem(tmp_path, name="rr")
    greedy = write_problem(tmp_path, name="g", taskAssignmentStrategy="greedy")
    own = fleet.simulate(fleet.RunConfig(problem=str(rr), steps=40)).metrics
    chosen = fleet.simulate(fleet.RunConfig(problem=str(rr), steps=40, assign="roundrobin")).metrics
    timing = ("ms_per_step", "ms_per_step_max", "ms_per_step_p99", "steps_over_1s")
    assert {k: v for k, v in own.items() if k not in timing} == {k: v for k, v in chosen.items() if k not in timing}
    assert own["tasks_completed"] > 0
    for path, assign, strategy in ((greedy, "roundrobin", "greedy"), (rr, "greedy", "roundrobin")):
        with pytest.raises(fleet.envs.errors.FleetError, match=rf"--assign {assign}: .*\({strategy}\)"):
            fleet.prepare(fleet.RunConfig(problem=str(path), assign=assign))
