"""fleet plan and fleet regress from the command line: outputs, failures, errors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from fleet.cli import main
from fleet.envs.maps import read_map
from fleet.planners.validate import validate_paths
from fleet.regress import ScenarioFileError, load_scenario
from tests.oracle import bfs_table

SCENARIOS = Path(__file__).parent / "scenarios"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_plan_json_on_the_benchmark_scenario(capsys, shared_map):
    mp, sc = shared_map("warehouse-10-20-10-2-1.map"), shared_map("warehouse-10-20-10-2-1-even-1.scen")
    code, out, _ = run(capsys, "plan", "--map", str(mp), "--scen", str(sc), "--agents", "20", "--json")
    data = json.loads(out)
    assert code == 0 and data["solved"] and len(data["paths"]) == 20
    assert set(data) >= {"solved", "sum_of_costs", "makespan", "seconds", "lower_bound", "paths"}
    # The lower bound is the sum of BFS distances, computed here from the map text.
    lines = sc.read_text().splitlines()[1:21]
    starts = [(int(f[5]), int(f[4])) for f in (ln.split("\t") for ln in lines)]
    goals = [(int(f[7]), int(f[6])) for f in (ln.split("\t") for ln in lines)]
    text = mp.read_text()
    from tests.oracle import passable_cells

    cells = passable_cells(text)
    bound = sum(int(bfs_table(text, [g])[0][cells.index(s)]) for s, g in zip(starts, goals, strict=True))
    assert data["lower_bound"] == bound <= data["sum_of_costs"]
    paths = [[tuple(c) for c in p] for p in data["paths"]]
    assert [p[0] for p in paths] == starts and [p[-1] for p in paths] == goals
    assert validate_paths(read_map(mp), paths) == data["makespan"]


def test_plan_reports_an_unsolvable_instance(capsys, tmp_path):
    """Two robots that must swap on a line: no plan exists (exit 1, the plan
    says why); two robots with one goal is a mistake in the file (exit 2)."""
    mapfile = tmp_path / "two.map"
    mapfile.write_text("type octile\nheight 1\nwidth 5\nmap\n.....\n")
    scen = tmp_path / "two.scen"
    scen.write_text("version 1\n0\ttwo.map\t5\t1\t0\t0\t4\t0\t4\n0\ttwo.map\t5\t1\t4\t0\t0\t0\t4\n")
    code, out, _ = run(capsys, "plan", "--map", str(mapfile), "--scen", str(scen), "--json")
    data = json.loads(out)
    assert code == 1 and data["solved"] is False and data["reason"].startswith("no plan exists")
    code, out, _ = run(capsys, "plan", "--map", str(mapfile), "--scen", str(scen))
    assert code == 1 and out.startswith("not solved: no plan exists")
    scen.write_text("version 1\n0\ttwo.map\t5\t1\t0\t0\t4\t0\t4\n0\ttwo.map\t5\t1\t1\t0\t4\t0\t3\n")
    code, out, err = run(capsys, "plan", "--map", str(mapfile), "--scen", str(scen), "--json")
    assert code == 2 and out == "" and err.strip() == (f"fleet: error: {scen}: line 3: goal (0, 4) is also the goal of "
                                                        "the agent on line 2: two robots cannot share one")


def test_plan_bad_input(capsys, tmp_path, shared_map):
    code, _, err = run(capsys, "plan", "--map", "seed", "--scen", str(tmp_path / "none.scen"))
    assert code == 2 and "none.scen: no such scenario file" in err
    sc = shared_map("warehouse-10-20-10-2-1-even-1.scen")
    code, _, err = run(capsys, "plan", "--map", str(shared_map("warehouse-10-20-10-2-1.map")), "--scen", str(sc),
                       "--agents", "9999")
    assert code == 2 and "--agents 9999" in err and "has 450 agents" in err


def test_the_projects_own_scenarios_pass(capsys):
    code, out, _ = run(capsys, "regress", str(SCENARIOS))
    assert code == 0, out
    assert out.strip().splitlines()[-1] == "5 passed, 0 failed"


def test_regress_fails_on_a_regression_and_update_accepts_it(capsys, tmp_path):
    for name in ("rotation.toml", "rotation.baseline.json", "corridor-siding.toml", "corridor-siding.baseline.json"):
        shutil.copy(SCENARIOS / name, tmp_path / name)
    baseline = tmp_path / "rotation.baseline.json"
    data = json.loads(baseline.read_text())
    data["sum_of_costs"] -= 1  # pretend it used to be cheaper
    baseline.write_text(json.dumps(data))
    code, out, _ = run(capsys, "regress", str(tmp_path))
    assert code == 1 and "sum_of_costs 4 against baseline 3 (tolerance 0%)" in out
    assert out.strip().splitlines()[-1] == "1 passed, 1 failed"
    code, out, _ = run(capsys, "regress", str(tmp_path), "--update")
    assert code == 0 and json.loads(baseline.read_text())["sum_of_costs"] == 4


def test_regress_flags_a_baseline_beaten_beyond_its_tolerance_as_stale(capsys, tmp_path):
    """A result better than the baseline by more than the tolerance fails as
    STALE (a later regression of that size would pass unseen), with the
    command that refreshes it; within the tolerance it passes."""
    for name in ("rotation.toml", "rotation.baseline.json"):
        shutil.copy(SCENARIOS / name, tmp_path / name)
    baseline = tmp_path / "rotation.baseline.json"
    data = json.loads(baseline.read_text())
    data["sum_of_costs"] += 2  # pretend it used to cost more: 4 now against 6
    baseline.write_text(json.dumps(data))
    code, out, _ = run(capsys, "regress", str(tmp_path))
    lines = out.strip().splitlines()
    assert code == 1 and "sum_of_costs 4 against baseline 6, -33%: better than the tolerance (0%) allows" in out
    assert "STALE" in out and lines[-2:] == ["0 passed, 0 failed, 1 stale", "refresh the stale baselines once the "
                                              f"change is accepted: fleet regress {tmp_path} --update"]
    scenario = tmp_path / "rotation.toml"
    scenario.write_text(scenario.read_text().replace("sum_of_costs = 0.0", "sum_of_costs = 0.5"))
    code, out, _ = run(capsys, "regress", str(tmp_path))
    assert code == 0 and out.strip().splitlines()[-1] == "1 passed, 0 failed"


def test_regress_without_baseline_fails(capsys, tmp_path):
    shutil.copy(SCENARIOS / "rotation.toml", tmp_path / "rotation.toml")
    code, out, _ = run(capsys, "regress", str(tmp_path))
    assert code == 1 and "no baseline (run with --update to record one)" in out


@pytest.mark.parametrize(
    "text, message",
    [
        ("mode = 'one-shot'\ngrid = '...'\nstarts = [[0, 0]]\ngoals = [[0, 2]]\ncolour = 1\n",
         r"unknown key 'colour'"),
        ("mode = 'sideways'\ngrid = '...'\n", r"mode must be 'one-shot' or 'lifelong', got 'sideways'"),
        ("mode = 'one-shot'\ngrid = '...'\nstarts = [[0, 0]]\n", r"a one-shot scenario needs 'starts' and 'goals'"),
        ("mode = 'one-shot'\nstarts = [[0, 0]]\ngoals = [[0, 1]]\n", r"give the map as 'map'"),
        ("mode = 'one-shot'\ngrid = '...'\nstarts = [[0]]\ngoals = [[0, 1]]\n",
         r"starts must be a list of \[row, col\]"),
        ("mode = = 'x'\n", r"not valid TOML"),
    ],
)
def test_bad_scenario_files(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioFileError, match=message):
        load_scenario(path)


def test_bad_scenario_from_the_command_line(capsys, tmp_path):
    (tmp_path / "bad.toml").write_text("mode = 'lifelong'\nmap = 'nowhere.map'\n")
    code, _, err = run(capsys, "regress", str(tmp_path))
    assert code == 2 and "nowhere.map: no such map file" in err and "Traceback" not in err
