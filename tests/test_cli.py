"""The ``fleet`` command line: outputs a user relies on, and clear errors without tracebacks."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from fleet.cli import main
from fleet.envs.maps import parse_map, read_map
from tests.oracle import bfs_table, passable_cells

TUTORIAL_3_9 = "[[3, 9], [2, 9], [1, 9], [1, 8], [1, 7], [1, 6], [1, 5], [0, 5]]"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_route_prints_the_tutorials_path(capsys):
    code, out, _ = run(capsys, "route", "--map", "seed", "--from", "3,9")
    assert code == 0 and out.strip() == TUTORIAL_3_9


def test_console_script_is_installed():
    exe = shutil.which("fleet")
    cmd = [exe] if exe else [sys.executable, "-m", "fleet"]
    done = subprocess.run([*cmd, "route", "--map", "seed", "--from", "3,9"], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == TUTORIAL_3_9


def test_route_json_and_reversed(capsys):
    code, out, _ = run(capsys, "route", "--from", "9,5", "--json")
    data = json.loads(out)
    assert code == 0 and data["goal"] == [0, 5] and data["length"] == 17 and len(data["path"]) == 18
    code, out, _ = run(capsys, "route", "--from", "5,2", "--from-station", "--json")
    data = json.loads(out)
    assert data["path"][0] == [0, 5] and data["path"][-1] == [5, 2] and data["length"] == 12


def test_route_all_covers_every_aisle_cell_with_a_shortest_route(capsys):
    code, out, _ = run(capsys, "route", "--all", "--json")
    routes = json.loads(out)["routes"]
    text = read_map_text()
    cells = passable_cells(text)
    bfs = dict(zip(cells, bfs_table(text, [(0, 5)])[0], strict=True))
    assert code == 0 and len(routes) == 56
    for r in routes:
        assert r["path"][0] == r["from"] and r["path"][-1] == r["goal"] == [0, 5]
        assert len(r["path"]) - 1 == bfs[tuple(r["from"])]
    code, out, _ = run(capsys, "route", "--all")
    assert len(out.strip().splitlines()) == 56


def read_map_text() -> str:
    from importlib import resources

    return resources.files("fleet.envs").joinpath("data", "seed.map").read_text()


def test_route_to_any_goal_cell(capsys):
    code, out, _ = run(capsys, "route", "--from", "9,0", "--goal", "1,1", "--json")
    data = json.loads(out)
    text = read_map_text()
    bfs = bfs_table(text, [(1, 1)])[0][passable_cells(text).index((9, 0))]
    assert code == 0 and data["goal"] == [1, 1] and data["length"] == bfs


def test_train_then_route_with_the_table(capsys, tmp_path):
    out_path = tmp_path / "q.npz"
    code, out, _ = run(capsys, "train", "--map", "seed", "--until-optimal", "--out", str(out_path), "--json")
    data = json.loads(out)
    assert code == 0 and out_path.exists()
    assert data["goals"] == 1 and data["optimal_fraction"] == 1.0 and data["seconds"] >= 0 and data["episodes"] > 0
    code, out, _ = run(capsys, "route", "--from", "3,9", "--table", str(out_path))
    assert code == 0 and out.strip() == TUTORIAL_3_9
    # A table against another map is refused.
    code, _, err = run(capsys, "route", "--from", "3,9", "--table", str(out_path), "--stations", "9,0")
    assert code == 2 and "trained on another map" in err and "Traceback" not in err


def test_train_with_stations_and_endpoint_goals(capsys, tmp_path, shared_map):
    path = shared_map("warehouse-10-20-10-2-1.map")
    code, out, _ = run(capsys, "train", "--map", str(path), "--stations", "1,1;61,159", "--until-optimal",
                       "--bfs-check", "--out", str(tmp_path / "w.npz"), "--json")
    data = json.loads(out)
    assert code == 0 and data["goals"] == 2 and data["optimal_fraction"] == 1.0 and data["mode"] == "prioritised"
    code, out, _ = run(capsys, "train", "--map", "seed", "--goals", "endpoints", "--until-optimal",
                       "--out", str(tmp_path / "e.npz"), "--json")
    assert json.loads(out)["goals"] == 56 and json.loads(out)["optimal_fraction"] == 1.0


def test_map_show_and_generate(capsys, tmp_path):
    code, out, _ = run(capsys, "map", "show", "seed")
    assert code == 0 and "@@@@@P@@@@@" in out and "packaging station 1" in out and "11 rows x 11 columns" in out
    code, out, _ = run(capsys, "map", "generate", "--blocks", "2x2", "--shelf", "1x4", "--stations-on", "left:2")
    assert code == 0
    w = parse_map(out)
    assert len(w.stations) == 2 and w.endpoint_ids.size > 0
    path = tmp_path / "layout.map"
    path.write_text(out)
    assert read_map(path).content_hash == w.content_hash
    code, out, _ = run(capsys, "route", "--map", str(path), "--all", "--json")
    assert code == 0 and len(json.loads(out)["routes"]) == w.n_cells - 2


@pytest.mark.parametrize(
    "argv, message",
    [
        (["route", "--from", "2,2"], r"seed.map: line 7, column 3: --from (2, 2) is on a shelf"),
        (["route", "--from", "3;9"], r"--from: expected R,C (row, column), got '3'"),
        (["route", "--from", "30,9"], r"--from (30, 9) is off the map"),
        (["route", "--map", "nowhere.map", "--from", "1,1"], r"nowhere.map: no such map file"),
        (["route", "--from", "1,1", "--table", "missing.npz"], r"missing.npz: no such table file"),
        (["route", "--from", "1,1", "--stations", "2,2"], r"--stations station (2, 2) is on a shelf"),
        (["route", "--from", "1,1", "--goal", "0,0"], r"--goal (0, 0) is on a shelf"),
        (["map", "generate", "--blocks", "0x3"], r"--blocks"),
        (["map", "generate", "--stations-on", "up:1"], r"--stations-on: unknown wall 'up'"),
    ],
)
def test_user_mistakes_get_one_clear_line(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.startswith("fleet: error: ") and message in err and "Traceback" not in err


def test_map_without_stations_says_how_to_add_them(capsys, tmp_path):
    path = tmp_path / "plain.map"
    path.write_text("type octile\nheight 2\nwidth 3\nmap\n...\n.@.\n")
    code, _, err = run(capsys, "route", "--map", str(path), "--from", "0,0")
    assert code == 2 and "no packaging station" in err and "--stations" in err
    code, out, _ = run(capsys, "route", "--map", str(path), "--from", "1,0", "--stations", "0,2")
    assert code == 0 and json.loads(out.strip()) == [[1, 0], [0, 0], [0, 1], [0, 2]]


def test_simulate_records_and_inspect_checks(capsys, tmp_path):
    run_file = tmp_path / "run.mcap"
    code, out, _ = run(capsys, "simulate", "--robots", "3", "--steps", "40", "--record", str(run_file), "--json")
    data = json.loads(out)
    assert code == 0 and data["steps"] == 40 and data["collisions"] == 0 and "ms_per_step" in data
    assert data["tasks_completed"] >= 1 and run_file.exists()
    from fleet.logs import iter_steps

    steps = list(iter_steps(run_file))
    assert len(steps) == 41 and steps[-1].metrics["tasks_completed"] == data["tasks_completed"]
    code, out, _ = run(capsys, "inspect", str(run_file))
    assert code == 0 and "[ok] conflicts" in out and "FAIL" not in out
    code, out, _ = run(capsys, "inspect", str(run_file), "--json")
    assert code == 0 and json.loads(out)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(run_file.read_bytes()[: run_file.stat().st_size * 2 // 3])
    code, _, err = run(capsys, "inspect", str(cut))
    assert code == 2 and "truncated at byte" in err and "--recover" in err
    fixed = tmp_path / "fixed.mcap"
    code, out, _ = run(capsys, "inspect", str(cut), "--recover", str(fixed))
    assert code == 0 and out.startswith("kept ")
    code, out, _ = run(capsys, "inspect", str(fixed))
    assert code == 0


def test_simulate_draws_the_congestion_heatmap(capsys, tmp_path):
    png = tmp_path / "heat.png"
    code, out, _ = run(capsys, "simulate", "--robots", "6", "--steps", "60", "--record", "none", "--heatmap", str(png),
                       "--json")
    data = json.loads(out)
    assert code == 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data["metrics"]["congestion"]) == 11 and data["record"] is None


def test_readme_first_command_runs_the_simulation_with_its_defaults(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(capsys, "simulate")
    lines = out.splitlines()
    assert code == 0 and lines[0] == "seed: 4 robots, pickpack tasks, 500 steps, seed 0"
    assert "collisions       0" in out and "recording        runs/seed.mcap" in out
    from fleet.logs import iter_steps

    steps = list(iter_steps(tmp_path / "runs" / "seed.mcap"))
    assert len(steps) == 501 and len(steps[-1].robots) == 4
    done = int(lines[1].split()[2])
    assert steps[-1].metrics["tasks_completed"] == done
    # tasks completed equals the task_finished events in the recording
    assert sum(1 for s in steps for e in s.events if e.kind == "task_finished") == done


def test_simulate_defaults_and_bad_input(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(capsys, "simulate", "--steps", "20")
    assert code == 0 and (tmp_path / "runs" / "seed.mcap").exists() and "tasks completed" in out
    code, _, err = run(capsys, "simulate", "--robots", "0")
    assert code == 2 and "--robots must be a whole number >= 1, got 0" in err
    code, _, err = run(capsys, "simulate", "--robots", "99", "--record", "none")
    assert code == 2 and "n_robots=99 is more than the 56 free cells of seed" in err
    plain = tmp_path / "plain.map"
    plain.write_text("....\n.@..\n")
    code, _, err = run(capsys, "simulate", "--map", str(plain), "--record", "none")
    assert code == 2 and "pickpack tasks need packaging stations" in err and "--tasks endpoints" in err
    code, _, err = run(capsys, "inspect", str(tmp_path / "nothing.mcap"))
    assert code == 2 and "nothing.mcap: no such recording file" in err


@pytest.mark.parametrize(
    "text, message",
    [
        ('robots = 5\ncolour = "red"\n', r"cfg.toml: line 2: unknown key 'colour' (expected one of map, stations"),
        ('robots = "five"\n', r"cfg.toml: line 1: robots must be int, got 'five'"),
        ('steps = 10\ntasks = "dance"\n', r"cfg.toml: line 2: tasks must be one of pickpack, endpoints, got 'dance'"),
        ("steps = = 10\n", r"cfg.toml: Invalid value (at line 1, column 9)"),
        ('robots = 3\n\norder_rate = "fast"\n', r"cfg.toml: line 3: order_rate must be int or float, got 'fast'"),
        ("robots = true\n", r"cfg.toml: line 1: robots must be int, got True"),
        ("learn_congestion = 1\n", r"cfg.toml: line 1: learn_congestion must be bool, got 1"),
    ],
)
def test_bad_config_file_names_the_key_and_line(capsys, tmp_path, text, message):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(text)
    code, out, err = run(capsys, "simulate", "--config", str(cfg), "--record", "none")
    assert code == 2 and message in err and "Traceback" not in err


def test_config_file_and_command_line(capsys, tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text('robots = 5\nsteps = 40\ntasks = "endpoints"\nrecord = "none"\n')
    code, out, _ = run(capsys, "simulate", "--config", str(cfg), "--json")
    data = json.loads(out)
    assert code == 0 and data["robots"] == 5 and data["steps"] == 40 and data["record"] is None
    code, out, _ = run(capsys, "simulate", "--config", str(cfg), "--robots", "3", "--json")
    assert json.loads(out)["robots"] == 3  # the command line wins


def test_simulate_learns_congestion_on_request(capsys, tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text('robots = 8\nsteps = 250\ntasks = "endpoints"\nrecord = "none"\nlearn_congestion = true\n')
    code, out, _ = run(capsys, "simulate", "--config", str(cfg), "--json")
    data = json.loads(out)
    assert code == 0 and data["stats"]["relearned"] == 2 and data["collisions"] == 0
    code, out, _ = run(capsys, "simulate", "--steps", "120", "--record", "none", "--learn-congestion")
    assert code == 0 and "learned again 1 time from where robots waited" in out


def _tiny_problem(tmp_path, strategy="roundrobin"):
    (tmp_path / "t.map").write_text("type octile\nheight 3\nwidth 5\nmap\n.E...\n.@.@S\n.....\n")
    (tmp_path / "t.agents").write_text("2\n0\n14\n")  # (0, 0) and (2, 4)
    (tmp_path / "t.tasks").write_text("4\n1\n9\n10\n4\n")
    (tmp_path / "t.json").write_text(json.dumps({"mapFile": "t.map", "agentFile": "t.agents", "taskFile": "t.tasks",
                                                 "teamSize": 2, "taskAssignmentStrategy": strategy}))
    return tmp_path / "t.json"


def test_simulate_a_lorr_problem(capsys, tmp_path):
    problem = _tiny_problem(tmp_path)
    code, out, err = run(capsys, "simulate", "--problem", str(problem), "--steps", "60", "--record",
                         str(tmp_path / "p.mcap"), "--json")
    data = json.loads(out)
    assert code == 0 and data["robots"] == 2 and data["collisions"] == 0 and data["tasks_completed"] > 4
    code, out, _ = run(capsys, "simulate", "--problem", str(problem), "--steps", "10", "--record", "none")
    assert code == 0 and out.startswith("t (LoRR 2023, roundrobin tasks), turning robots: 2 robots on t, 10 steps")
    code, out, _ = run(capsys, "simulate", "--problem", str(problem), "--steps", "10", "--record", "none",
                       "--motion", "grid")
    assert code == 0 and out.startswith("t (LoRR 2023, roundrobin tasks): 2 robots on t, 10 steps")
    # The problem fixes the map, robots, starts and tasks; naming one of them too is a mistake.
    code, _, err = run(capsys, "simulate", "--problem", str(problem), "--robots=3")
    assert code == 2 and "--robots: the map, robots, starts and tasks come from --problem" in err
    (tmp_path / "t.tasks").write_text("4\n1\n9\n6\n4\n")  # 6 = (1, 1), a shelf
    code, _, err = run(capsys, "simulate", "--problem", str(problem), "--record", "none")
    assert code == 2 and "t.tasks: line 4" in err and "Traceback" not in err


def test_learn_congestion_refuses_a_map_too_large_for_its_dense_table(capsys, monkeypatch):
    import fleet.setup

    monkeypatch.setattr(fleet.setup, "DENSE_PAIRS", 1000)  # the seed map: 56 endpoints and 1 station x 57 cells
    code, _, err = run(capsys, "simulate", "--learn-congestion", "--record", "none", "--steps", "5")
    assert code == 2 and "57 goals x 57 cells of seed is more than it takes (1,000" in err


def test_bare_fleet_prints_the_help_and_each_subcommand_has_a_description_and_example(capsys):
    code, out, err = run(capsys)
    assert code == 0 and out.startswith("usage: fleet") and "simulate" in out and not err
    for name in ("train", "route", "plan", "regress", "simulate", "sweep", "inspect", "layout", "map"):
        with pytest.raises(SystemExit) as done:
            main([name, "--help"])
        assert done.value.code == 0
        out = capsys.readouterr().out
        description = out.split("\n\n")[1]
        assert description.strip().endswith(".") and len(description.strip().splitlines()) == 1, (name, out)
        assert f"examples:\n  fleet {name}" in out, name


def test_every_example_in_the_help_is_accepted_by_its_own_parser(capsys):
    """The examples of each subcommand's --help, and of simulate's and
    sweep's settings (checked as a run checks them), parse."""
    import shlex

    from fleet.cli import build_parser
    from fleet.config import from_arguments

    seen = 0
    names = ("train", "route", "plan", "regress", "simulate", "sweep", "inspect", "view", "render", "layout", "map")
    for name in names:
        with pytest.raises(SystemExit):
            main([name, "--help"])
        examples = capsys.readouterr().out.split("examples:\n")[1]
        for line in examples.splitlines():
            args = shlex.split(line, comments=True)[1:]
            args = args[: next((k for k, a in enumerate(args) if a in (">", "|", "&&")), len(args))]
            assert args[0] == name, line
            parsed = build_parser().parse_args(args)
            if name == "simulate":
                from_arguments(parsed)
            seen += 1
    assert seen > len(names), seen


def test_the_default_each_settings_help_names_is_accepted_as_its_value():
    """A help that says "(default V)" names a value its own option accepts."""
    import re

    from fleet.cli import build_parser
    from fleet.config import from_arguments, option, settings

    named = {}
    for key, f in settings().items():
        m = re.search(r"\(default:? ([\w.-]+)[;:,)]", f.metadata["help"])
        if m and f.metadata["types"] != (bool,):
            named[key] = m.group(1)
    assert {"steps", "breakdown_mtbf", "route_memory", "delay_steps"} <= set(named), named
    for key, value in named.items():
        from_arguments(build_parser().parse_args(["simulate", option(key), value]))
    from fleet.cli_run import _fault_axis

    sweep = build_parser()._subparsers._group_actions[0].choices["sweep"]
    for flag in ("--delay-p", "--breakdown-mtbf"):  # and sweep's fault lists: their default and example
        action = next(a for a in sweep._actions if flag in a.option_strings)
        values = re.findall(r"\(default:? ([\w.-]+)[;:,)]|e\.g\. ([\d.,]+\d)", action.help)
        assert len(values) == 2, (flag, action.help)
        for value in ("".join(v) for v in values):
            _fault_axis(sweep.parse_args(["--map", "seed", flag, value]))


@pytest.mark.parametrize(("argv", "message"), [
    (["--starts", "homes"], "starts='homes' but seed has no robot homes ('r' cells) (use --starts random)"),
    (["--starts", "random", "--tasks", "pickpack", "--map", "MAP"], "pickpack tasks need packaging stations"),
    (["--starts", "random", "--steps", "0"], "--steps must be a whole number from 1 to 100,000,000, got 0"),
    (["--starts", "random", "--robots", "200"], "n_robots=200 is more than the"),
])
def test_sweep_checks_its_settings_once_before_any_run(capsys, tmp_path, argv, message):
    nostations = tmp_path / "m.map"
    nostations.write_text("type octile\nheight 2\nwidth 4\nmap\n.e..\n..e.\n")
    argv = [str(nostations) if a == "MAP" else a for a in argv]
    code, out, err = run(capsys, "sweep", "--out", str(tmp_path / "out"), "--robots", "2", "--seeds", "0-3", *argv)
    assert code == 2 and err.count("\n") == 1 and message in err and "failed" not in out, err
    assert not (tmp_path / "out").exists()


def test_plan_calls_the_bound_a_lower_bound_only_for_a_certified_table(capsys, tmp_path):
    (tmp_path / "m.map").write_text("type octile\nheight 3\nwidth 6\nmap\n......\n.@@@@.\n......\n")
    (tmp_path / "m.scen").write_text("version 1\n0\tm.map\t6\t3\t0\t0\t5\t2\t7\n0\tm.map\t6\t3\t5\t0\t0\t2\t7\n")
    m, scen = str(tmp_path / "m.map"), str(tmp_path / "m.scen")
    code, out, _ = run(capsys, "plan", "--map", m, "--scen", scen)
    assert code == 0 and "(1.0000 x the lower bound 14)" in out
    code, _, _ = run(capsys, "train", "--map", m, "--goal", "2,5", "--goal", "2,0", "--mode", "tutorial",
                     "--episodes", "100", "--out", str(tmp_path / "q.npz"))
    assert code == 0
    code, out, _ = run(capsys, "plan", "--map", m, "--scen", scen, "--table", str(tmp_path / "q.npz"),
                       "--time-limit", "2")
    assert code == 0 and "the sum of the table's trips (not a lower bound: the table is not optimal)" in out


def test_plan_improve_alone_runs_to_the_time_limit(capsys, tmp_path, monkeypatch):
    """``--improve`` without seconds improves until ``--time-limit``; with
    seconds, until then; without it, not at all."""
    from fleet.planners.scheduler import Scheduler

    (tmp_path / "m.map").write_text("type octile\nheight 3\nwidth 6\nmap\n......\n.@@@@.\n......\n")
    (tmp_path / "m.scen").write_text("version 1\n0\tm.map\t6\t3\t0\t0\t5\t2\t7\n")
    asked = []
    solve = Scheduler.solve

    def spy(self, starts, goals, time_limit=30.0, improve=0.0, progress=None):
        asked.append((time_limit, improve))
        return solve(self, starts, goals, time_limit, 0.0, progress)

    monkeypatch.setattr(Scheduler, "solve", spy)
    scen = ["plan", "--scen", str(tmp_path / "m.scen"), "--quiet"]
    for extra in (["--improve", "--time-limit", "7"], ["--time-limit", "7", "--improve", "3"], ["--time-limit", "7"]):
        assert run(capsys, *scen, *extra)[0] == 0
    assert asked == [(7.0, 7.0), (7.0, 3.0), (7.0, 0.0)]


def test_plan_json_is_written_a_path_at_a_time_in_json_dumps_own_form(capsys, tmp_path):
    """``fleet plan --json`` streams its paths; the text is exactly what one
    ``json.dumps`` of the whole result would give, and the paths are the
    plan's, cell by cell, start to goal."""
    (tmp_path / "m.map").write_text("type octile\nheight 3\nwidth 6\nmap\n......\n.@@@@.\n......\n")
    (tmp_path / "m.scen").write_text("version 1\n0\tm.map\t6\t3\t0\t0\t5\t2\t7\n0\tm.map\t6\t3\t5\t0\t0\t2\t7\n")
    code, out, err = run(capsys, "plan", "--map", str(tmp_path / "m.map"), "--scen", str(tmp_path / "m.scen"),
                         "--json")
    data = json.loads(out)
    assert code == 0 and out == json.dumps(data) + "\n" and data["solved"] and not data["interrupted"]
    assert [p[0] for p in data["paths"]] == [[0, 0], [0, 5]] and [p[-1] for p in data["paths"]] == [[2, 5], [2, 0]]
    assert "first plan: sum of costs 14" in err  # the progress goes to stderr


def test_layout_writes_the_shipped_layout(capsys, tmp_path):
    from importlib import resources

    shipped = resources.files("fleet.logs").joinpath("foxglove-layout.json").read_text()
    code, out, _ = run(capsys, "layout", "--out", str(tmp_path / "l.json"))
    assert code == 0 and (tmp_path / "l.json").read_text() == shipped and "Import from file" in out
    code, _, _ = run(capsys, "layout", "--out", str(tmp_path))  # a folder: the file in it
    assert code == 0 and json.loads((tmp_path / "foxglove-layout.json").read_text()) == json.loads(shipped)
    code, _, err = run(capsys, "layout", "--out", str(tmp_path / "no" / "l.json"))
    assert code == 2 and "no such folder" in err
    code, out, _ = run(capsys, "simulate", "--steps", "3", "--record", str(tmp_path / "r.mcap"))
    assert code == 0 and "(its Foxglove layout: fleet layout --tasks pickpack)" in out


def _in_a_terminal(argv: list[str], cwd) -> str:
    """Run ``fleet ARGV`` with a pseudo-terminal as its stdout and stderr; all it wrote."""
    import fcntl
    import os
    import pty
    import struct
    import subprocess
    import termios

    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))  # 30 rows, 100 columns
    done = subprocess.Popen([sys.executable, "-m", "fleet", *argv], stdout=follower, stderr=follower, cwd=cwd,
                            env={**os.environ, "COLUMNS": "100"})
    os.close(follower)
    out = b""
    while True:
        try:
            chunk = os.read(leader, 65536)
        except OSError:  # the child closed its end
            break
        if not chunk:
            break
        out += chunk
    done.wait(timeout=120)
    os.close(leader)
    return out.decode("utf-8", errors="replace")


def _screen(text: str) -> list[str]:
    """The lines a terminal shows: each line as left after its last carriage return."""
    return [line.split("\r")[-1].rstrip() for line in text.replace("\r\n", "\n").split("\n")]


@pytest.mark.skipif(sys.platform == "win32", reason="pseudo-terminals are POSIX")
def test_progress_shows_for_long_work_and_leaves_the_terminal_clean(tmp_path):
    text = _in_a_terminal(["simulate", "--steps", "6000", "--record", "none"], tmp_path)
    assert "simulating 4 robots" in text and "it/s" in text  # the bar was drawn (the run takes over a second)
    shown = _screen(text)
    assert any(line.startswith("seed: 4 robots, pickpack tasks, 6000 steps") for line in shown), shown
    assert not any("it/s" in line or "simulating" in line for line in shown), shown
    quiet = _in_a_terminal(["simulate", "--steps", "6000", "--record", "none", "--quiet"], tmp_path)
    assert "simulating" not in quiet and "seed: 4 robots" in quiet
    short = _in_a_terminal(["simulate", "--steps", "20", "--record", "none"], tmp_path)
    assert "simulating" not in short  # work under a second: no bar at all


def test_sweep_with_a_wrong_ray_address_fails_at_once_naming_it(capsys, tmp_path):
    import time

    t0 = time.perf_counter()
    code, _, err = run(capsys, "sweep", "--map", "seed", "--robots", "2", "--seeds", "0", "--steps", "5",
                       "--starts", "random", "--engine", "ray", "--address", "127.0.0.1:9", "--out", str(tmp_path))
    assert code == 2 and err.count("\n") == 1 and "--address 127.0.0.1:9: no Ray cluster answers there" in err
    assert time.perf_counter() - t0 < 10
    code, _, err = run(capsys, "sweep", "--map", "seed", "--robots", "2", "--seeds", "0", "--starts", "random",
                       "--engine", "ray", "--address", "nowhere", "--out", str(tmp_path))
    assert code == 2 and "--address nowhere: expected HOST:PORT" in err


def test_the_first_run_says_the_kernels_are_compiling_and_a_cached_one_does_not(tmp_path, monkeypatch, capsys):
    """``kernel_cache.cold`` reads numba's own cache index: a fresh kernel is cold
    until its first call has compiled and saved it."""
    import importlib.util

    from fleet.planners import kernel_cache

    src = tmp_path / "tiny_kernel.py"
    src.write_text("import numba\n\n@numba.njit(cache=True)\ndef twice(x):\n    return 2 * x\n")
    spec = importlib.util.spec_from_file_location("tiny_kernel", src)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert kernel_cache.cold([mod.twice])
    assert mod.twice(21) == 42
    assert not kernel_cache.cold([mod.twice])
    argv = ["simulate", "--robots", "2", "--steps", "2", "--record", "none"]
    for cold in (True, False):
        monkeypatch.setattr(kernel_cache, "cold", lambda kernels, cold=cold: cold)
        code, _, err = run(capsys, *argv)
        assert code == 0 and ("compiling the planner's kernels" in err) == cold
