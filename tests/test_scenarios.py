"""MovingAI .scen reader: x is the column, y the row; errors name the line."""

from __future__ import annotations

import pytest

from fleet.envs.errors import ScenarioError
from fleet.envs.maps import parse_map, read_map
from fleet.envs.scenarios import check_scen, parse_scen, read_scen


def test_reads_the_benchmark_scenario(shared_map):
    path = shared_map("warehouse-10-20-10-2-1-even-1.scen")
    agents = read_scen(path)
    assert len(agents) == 450
    # Line 2: "23  warehouse-10-20-10-2-1.map  161  63  69  39  139  11  95.65685425"
    fields = path.read_text().splitlines()[1].split("\t")
    first = agents[0]
    assert first.start == (int(fields[5]), int(fields[4])) == (39, 69)
    assert first.goal == (int(fields[7]), int(fields[6])) == (11, 139)
    assert first.bucket == 23 and first.map_size == (63, 161) and first.line == 2
    assert first.optimal_length == pytest.approx(95.65685425)
    w = read_map(shared_map("warehouse-10-20-10-2-1.map"))
    check_scen(agents, w, str(path))
    for ag in agents:
        assert w.index[ag.start] >= 0 and w.index[ag.goal] >= 0


@pytest.mark.parametrize(
    "text, message",
    [
        ("version 1\n0\tm.map\t3\t2\t0\t1\t2\n", r"<scen>: line 2: expected 9 fields"),
        ("version 1\n0\tm.map\t3\t2\tx\t1\t2\t0\t3.0\n", r"<scen>: line 2: start x must be a number, got 'x'"),
        ("version 1\n", r"<scen>: no agents in the scenario"),
    ],
)
def test_bad_scenario_text(text, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scen(text)


def test_scenario_that_does_not_fit_its_map():
    w = parse_map("..@\n...\n")
    ok = parse_scen("version 1\n0\tm.map\t3\t2\t0\t1\t1\t0\t2\n")
    check_scen(ok, w)
    on_shelf = parse_scen("version 1\n0\tm.map\t3\t2\t0\t0\t2\t0\t2\n")
    where = r"\(map: row 0, column 2\)"
    with pytest.raises(ScenarioError, match=r"line 2: goal \(0, 2\) \(x=2, y=0\) is on a shelf " + where):
        check_scen(on_shelf, w)
    off = parse_scen("version 1\n0\tm.map\t3\t2\t5\t0\t0\t0\t2\n")
    with pytest.raises(ScenarioError, match=r"line 2: start \(0, 5\) is off the map"):
        check_scen(off, w)
    wrong = parse_scen("version 1\n0\tm.map\t4\t2\t0\t0\t0\t1\t1\n")
    with pytest.raises(ScenarioError, match=r"line 2: the scenario is for a 4 x 2 map \(width x height\)"):
        check_scen(wrong, w)


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match=r"none\.scen: no such scenario file"):
        read_scen(tmp_path / "none.scen")
