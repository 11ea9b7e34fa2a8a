"""fleet.logs.lorr_output: the Start-Kit output decoder, by the kit's rules, against what fleet recorded.

The rule cases are worked out by hand from the Start-Kit's source
(``ActionModelWithRotate::result_state`` of v1.1.5 and v3.1.0). The runs
decode fleet's own ``--lorr-output`` and compare it, step by step, with the
trajectory the same run recorded in its MCAP file (read back with
``fleet.logs.reader.iter_steps``), which the decoder shares no code with.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fleet.envs.lorr import read_problem
from fleet.envs.maps import parse_map
from fleet.logs import RecordingError
from fleet.logs.lorr_output import HEADINGS, check_output, decode_paths
from fleet.logs.reader import iter_steps

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "lorr"
PROBLEM_2023 = SHARED / "2023" / "warehouse_small_50.json"
PROBLEM_2026 = SHARED / "2026" / "fulfill-example_2500.json"


def _out23(path: str, start=(2, 2, "E")) -> dict:
    return {"actionModel": "MAPF_T", "start": [list(start)], "actualPaths": [path], "events": [[]], "tasks": [],
            "numTaskFinished": 0}


def _out26(body: str, k: int, start=(2, 2, "E")) -> dict:
    return {"version": "2026 LoRR", "agentMaxCounter": k, "start": [list(start)],
            "actualPaths": [f"[(0,{start[0]},{start[1]},{HEADINGS.index(start[2])},0):({body})]"]}


@pytest.mark.parametrize(("path", "start", "expected"), [
    # one action a step: F drives a cell the way the robot faces, R turns clockwise, C counter-clockwise
    ("F,F", (2, 2, "E"), [(2, 3, 0), (2, 4, 0)]),
    ("R,F,R,F", (2, 2, "E"), [(2, 2, 1), (3, 2, 1), (3, 2, 2), (3, 1, 2)]),
    ("C,F,C,C,F", (2, 2, "E"), [(2, 2, 3), (1, 2, 3), (1, 2, 2), (1, 2, 1), (2, 2, 1)]),
    ("W,T,F", (2, 2, "N"), [(2, 2, 3), (2, 2, 3), (1, 2, 3)]),   # W waits, T (planner timed out) stays
    ("C", (0, 0, "E"), [(0, 0, 3)]),
    ("", (4, 1, "W"), []),
])
def test_2023_rules(path, start, expected):
    p = decode_paths(_out23(path, start))
    assert p.edition == "2023" and p.ticks_per_action == 1 and p.ticks == len(expected)
    assert [tuple(s) for s in p.states[0].tolist()] == [(start[0], start[1], HEADINGS.index(start[2])), *expected]


@pytest.mark.parametrize(("body", "k", "expected"), [
    # a drive takes k ticks and the cell changes on the last; the counter counts the ticks done
    ("F 3", 3, [(2, 2, 0, 1), (2, 2, 0, 2), (2, 3, 0, 0)]),
    # a W pauses a turn under way; the F after it continues the turn, not a drive
    ("R 1,W 2,F 1,F 2", 2, [(2, 2, 0, 1), (2, 2, 0, 1), (2, 2, 0, 1), (2, 2, 1, 0), (2, 2, 1, 1), (3, 2, 1, 0)]),
    # C then F: the letter after a finished action starts afresh
    ("C 2,F 2", 2, [(2, 2, 0, 1), (2, 2, 3, 0), (2, 2, 3, 1), (1, 2, 3, 0)]),
    # with k = 1 the 2026 form replays as the 2023 one
    ("F 1,R 1,F 1", 1, [(2, 3, 0, 0), (2, 3, 1, 0), (3, 3, 1, 0)]),
    # a T while a drive is under way continues it (only a W pauses)
    ("F 1,T 1", 2, [(2, 2, 0, 1), (2, 3, 0, 0)]),
])
def test_2026_rules(body, k, expected):
    p = decode_paths(_out26(body, k))
    assert p.edition == "2026" and p.ticks_per_action == k
    got = [(*s, c) for s, c in zip(p.states[0, 1:].tolist(), p.counters[0, 1:].tolist(), strict=True)]
    assert got == expected


def test_the_2023_kit_s_south_start_with_its_extra_letter():
    """The 2023 kit writes a south-facing start as [row, col, "S", "W"]: it is a robot facing south."""
    out = _out23("F")
    out["start"] = [[1, 1, "S", "W"]]
    assert decode_paths(out).states[0].tolist() == [[1, 1, 1], [2, 1, 1]]


@pytest.mark.parametrize(("out", "match"), [
    (_out23("F,X"), r"actualPaths\[0\]: unknown action 'X' \(expected one of F R C W T\)"),
    (_out26("F three", 3), r"actualPaths\[0\]: segment 0: 'F three' is not 'A d'"),
    ({**_out26("F 1", 1), "actualPaths": ["[(0,2,2,0,0):(F 1)]junk"]}, r"actualPaths\[0\]: character 19: expected"),
    ({**_out26("F 1", 1), "actualPaths": ["[(0,2,3,0,0):(F 1)]"]}, r"the first segment's header \[0, 2, 3, 0, 0\]"),
    ({**_out23("F"), "start": [[1, 1, "Q"]]}, r"start: robot 0: \[1, 1, 'Q'\] is not \[row, col, heading letter\]"),
    ({**_out23("F"), "start": []}, r"start: expected one \[row, col, heading\] per robot \(1\)"),
    ({"start": [[0, 0, "E"]]}, r"actualPaths: expected a list of one path string per robot"),
    ({**_out23("F"), "start": [[0, 0, "E"], [0, 1, "E"]], "actualPaths": ["F", "F,F"]}, r"different lengths"),
    ({**_out26("F 1", 0)}, r"agentMaxCounter must be at least 1, got 0"),
])
def test_bad_files_say_what_is_wrong(out, match):
    with pytest.raises(RecordingError, match=match):
        decode_paths(out)


# ------------------------------------------------ fleet's runs, against the MCAP
def _simulate(problem: Path, folder: Path, *length: str) -> dict:
    """``fleet simulate --problem`` recording to ``folder/run.mcap`` and writing ``folder/out.json``: the output."""
    done = subprocess.run([sys.executable, "-m", "fleet", "simulate", "--problem", str(problem), *length,
                           "--record", str(folder / "run.mcap"), "--lorr-output", str(folder / "out.json")],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads((folder / "out.json").read_text())


def _recorded(mcap: Path, k: int, robots: int) -> tuple[list[int], np.ndarray]:
    """The MCAP's steps and ``(steps, robots, 3)`` ``(row, col, Start-Kit heading)``."""
    steps, states = [], []
    for s in iter_steps(mcap):
        assert len(s.robots) == robots
        steps.append(s.step * k)
        states.append([(r.row, r.col, HEADINGS.index(r.heading)) for r in s.robots])
    return steps, np.array(states, dtype=np.int64)


def _assert_matches_recording(out: dict, mcap: Path, robots: int) -> None:
    paths = decode_paths(out)
    ticks, recorded = _recorded(mcap, paths.ticks_per_action, robots)
    assert ticks[-1] == paths.ticks and len(ticks) > 5
    np.testing.assert_array_equal(paths.states[:, ticks].transpose(1, 0, 2), recorded)
    moved = (paths.states[:, 1:, :2] != paths.states[:, :-1, :2]).any(axis=2).sum()
    assert moved > robots  # a run in which robots go somewhere, so the comparison has teeth


@pytest.mark.skipif(not PROBLEM_2023.exists(), reason=f"{PROBLEM_2023} is absent")
def test_a_2023_run_decodes_to_its_recording(tmp_path):
    p = read_problem(PROBLEM_2023)
    out = _simulate(PROBLEM_2023, tmp_path, "--steps", "40")
    assert "version" not in out and out["actualPaths"][0].count(",") == 39
    _assert_matches_recording(out, tmp_path / "run.mcap", p.team_size)
    assert check_output(out, p.warehouse) == []
    assert out["numTaskFinished"] > 0


@pytest.mark.skipif(not PROBLEM_2026.exists(), reason=f"{PROBLEM_2026} is absent")
def test_the_2026_example_decodes_to_its_recording(tmp_path):
    p = read_problem(PROBLEM_2026)
    out = _simulate(PROBLEM_2026, tmp_path, "--ticks", "24")
    assert out["agentMaxCounter"] == 3 and out["makespan"] == 24
    _assert_matches_recording(out, tmp_path / "run.mcap", p.team_size)
    assert check_output(out, p.warehouse) == []


TINY = "type octile\nheight 5\nwidth 9\nmap\n.........\n.@@.@@.@.\n.........\n.@@.@@.@.\n.........\n"


def _tiny_2026(tmp_path: Path) -> Path:
    """Six robots on a 5 x 9 map, three-errand tasks, delays: a few hundred ticks run in a second."""
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "m.map").write_text(TINY)
    free = [r * 9 + c for r, row in enumerate(TINY.splitlines()[4:]) for c, ch in enumerate(row) if ch == "."]
    rng = np.random.default_rng(5)
    (tmp_path / "a.agents").write_text("6\n" + "".join(f"{x}\n" for x in free[:6]))
    tasks = [",".join(str(x) for x in rng.choice(free, size=3, replace=False)) for _ in range(60)]
    (tmp_path / "t.tasks").write_text("60\n" + "".join(f"{t}\n" for t in tasks))
    (tmp_path / "p.json").write_text(json.dumps({
        "mapFile": "maps/m.map", "agentFile": "a.agents", "teamSize": 6, "taskFile": "t.tasks", "numTasksReveal": 1.5,
        "agentCounter": 3, "delayConfig": {"seed": 2, "minDelay": 2, "maxDelay": 6, "eventModel": "bernoulli",
                                           "pDelay": 0.02}}))
    return tmp_path / "p.json"


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tiny")
    problem = _tiny_2026(tmp)
    return _simulate(problem, tmp, "--ticks", "330"), tmp / "run.mcap", read_problem(problem)


def test_a_long_2026_run_decodes_across_segments(tiny_run):
    """Four segments of 100 ticks: fleet writes each segment's true state in
    its header, and the replay from the start reaches every one of them."""
    out, mcap, p = tiny_run
    _assert_matches_recording(out, mcap, p.team_size)
    paths = decode_paths(out)
    assert paths.snapshots.shape == (6, 4, 5)
    for seg in range(4):
        t = 100 * seg
        assert (paths.snapshots[:, seg, 0] == t).all()
        np.testing.assert_array_equal(paths.snapshots[:, seg, 1:4], paths.states[:, t])
        np.testing.assert_array_equal(paths.snapshots[:, seg, 4], paths.counters[:, t])
    assert (paths.counters > 0).any() and sum(len(d) for d in out["delayIntervals"]) > 0
    assert check_output(out, p.warehouse) == []
    assert out["numTaskFinished"] > 3


def _constant(out: dict, robot: int, letter: str) -> str:
    """A path of one letter all along, in the file's segments, from the robot's start."""
    r, c, h = out["start"][robot]
    ticks, size = out["makespan"], out["outputSegmentSize"]
    return "".join(f"[({t},{r},{c},{HEADINGS.index(h)},0):({letter} {min(size, ticks - t)})]"
                   for t in range(0, ticks, size))


def test_the_check_finds_each_kind_of_fault(tiny_run):
    out, _, p = tiny_run
    # a robot driven into a shelf: started on (0, 1) facing south, its first drive ends on the shelf (1, 1)
    walled = copy.deepcopy(out)
    walled["start"][0] = [0, 1, "S"]
    walled["actualPaths"][0] = walled["plannerPaths"][0] = _constant(walled, 0, "F")
    assert any(line.startswith("off the free cells: robot 0 after tick 3: (1, 1) is a shelf")
               for line in check_output(walled, p.warehouse))
    # an event moved a tick early: the robot is not yet on its errand
    early = copy.deepcopy(out)
    early["events"][0][0] -= 1
    tick, robot, task, done = out["events"][0]
    assert any(line.startswith(f"event: robot {robot} after tick {tick - 1}") for line in check_output(early))
    # one event fewer than numTaskFinished counts
    counted = copy.deepcopy(out)
    counted["numTaskFinished"] += 1
    assert f"numTaskFinished is {out['numTaskFinished'] + 1}" in " ".join(check_output(counted))
    # a robot that drives during its delay
    robot, s = next((i, iv[0]) for i, spans in enumerate(out["delayIntervals"]) for iv in spans)
    delayed = copy.deepcopy(out)
    delayed["actualPaths"][robot] = delayed["plannerPaths"][robot] = _constant(out, robot, "C")
    assert any(line.startswith(f"delay: robot {robot}, tick {s}: C while delayed")
               for line in check_output(delayed) if line.startswith("delay"))
    # an action that was never planned
    unplanned = copy.deepcopy(out)
    unplanned["plannerPaths"][0] = unplanned["plannerPaths"][0].replace("F ", "C ", 1)
    assert any(line.startswith("not as planned: robot 0") for line in check_output(unplanned))


def test_the_check_finds_two_robots_on_one_cell():
    out = {"actionModel": "MAPF_T", "start": [[0, 0, "E"], [0, 2, "W"]], "actualPaths": ["F,W", "F,W"],
           "events": [[], []], "tasks": [], "numTaskFinished": 0}
    assert check_output(out)[0] == "collision: after tick 1: robots [0, 1] are all on (0, 1)"
    out["start"][1] = [0, 1, "W"]
    out["actualPaths"] = ["F,W", "F,W"]
    assert check_output(out)[0].startswith("collision: tick 0: robot 0 swapped cells with another, at (0, 0)")
    out["actualPaths"] = ["W,W", "W,W"]
    assert check_output(out, parse_map("..\n.@\n", name="m")) == []
