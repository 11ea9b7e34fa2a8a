"""``--lorr-output`` for any run: the files PlanViz opens.

The oracle is the run's recording (read by the mcap reader) and PlanViz's
rules as its source states them (``script/util.py``: ``state_transition_mapf``
moves ``U`` to row + 1, ``D`` to row - 1, ``R`` to col + 1, ``L`` to col - 1;
``state_transition`` drives ``F`` along the heading, ``E`` 0, ``N`` 1, ``W``
2, ``S`` 3, and ``R`` turns clockwise; ``plan_config.py``'s ``load_map``
keeps ``@``, ``T`` as obstacles and ``.``, ``S``, ``E`` as free, and asserts
that every row is ``width`` long; ``load_tasks`` asserts that task ``k`` is
``tasks[k]``), written here again, not taken from ``fleet.logs``.
"""

from __future__ import annotations

import json

import pytest

from fleet.cli import main
from fleet.envs.maps import load_map
from fleet.logs import iter_steps

PLANVIZ_MAPF = {"U": (1, 0), "D": (-1, 0), "R": (0, 1), "L": (0, -1), "W": (0, 0), "T": (0, 0)}
PLANVIZ_DIRECTION = {"E": 0, "N": 1, "W": 2, "S": 3}
FORWARD = {0: (0, 1), 1: (-1, 0), 2: (0, -1), 3: (1, 0)}


def planviz_replay(data: dict) -> tuple[list[list[tuple[int, int]]], list[list[int]]]:
    """Every robot's cell and heading (PlanViz's numbers, -1 none) at every step, by PlanViz's rules."""
    heads = []
    out = []
    for start, path in zip(data["start"], data["actualPaths"], strict=True):
        r, c = int(start[0]), int(start[1])
        h = -1 if start[2] == "N/A" else PLANVIZ_DIRECTION[start[2]]
        cells, hs = [(r, c)], [h]
        for m in path.split(","):
            if data["actionModel"] == "MAPF":
                dr, dc = PLANVIZ_MAPF[m]
            elif m == "F":
                dr, dc = FORWARD[h]
            else:
                dr = dc = 0
                h = (h + 3) % 4 if m == "R" else (h + 1) % 4 if m == "C" else h
            r, c = r + dr, c + dc
            cells.append((r, c))
            hs.append(h)
        out.append(cells)
        heads.append(hs)
    return out, heads


def planviz_map(text: str) -> list[list[int]]:
    lines = text.splitlines()
    height, width = int(lines[1].split(" ")[1]), int(lines[2].split(" ")[1])
    grid = []
    for line in lines[4:]:
        row = [0 if ch in "@T" else 1 if ch in ".S" else 2 if ch == "E" else None for ch in line.strip()]
        row = [v for v in row if v is not None]
        assert len(row) == width, line
        grid.append(row)
    assert len(grid) == height
    return grid


@pytest.mark.parametrize("motion", ["grid", "turn"])
def test_any_run_is_written_as_planviz_reads_it(tmp_path, motion, capsys):
    out, rec = tmp_path / "run.json", tmp_path / "run.mcap"
    assert main(["simulate", "--map", "kiva-6x4", "--robots", "25", "--steps", "120", "--motion", motion,
                 "--lorr-output", str(out), "--record", str(rec)]) == 0
    said = capsys.readouterr().out
    assert "(its Foxglove layout: fleet layout --map kiva-6x4 --tasks pickpack)" in said  # the built-in's name
    assert f"PlanViz: python script/run.py --map {tmp_path / 'run.planviz.map'} --plan {out}" in said
    data = json.loads(out.read_text())
    assert data["actionModel"] == ("MAPF" if motion == "grid" else "MAPF_T")
    assert data["teamSize"] == 25 and data["makespan"] == 120 and "version" not in data  # PlanViz: 2023 LoRR
    grid = planviz_map((tmp_path / "run.planviz.map").read_text())
    replay, heads = planviz_replay(data)
    steps = list(iter_steps(rec))
    assert len(steps) == 121
    for s in steps:
        cells = {r.id: (r.row, r.col) for r in s.robots}
        assert [replay[i][s.step] for i in range(25)] == [cells[f"robot_{i}"] for i in range(25)], s.step
        assert all(grid[r][c] != 0 for r, c in cells.values())
        if motion == "turn":
            facing = {r.id: r.heading for r in s.robots}
            assert ["ENWS"[heads[i][s.step]] for i in range(25)] == [facing[f"robot_{i}"] for i in range(25)]
    # tasks listed by id; a finished task's cell is where its robot stands then
    assert [t[0] for t in data["tasks"]] == list(range(len(data["tasks"])))
    finished = 0
    for i, events in enumerate(data["events"]):
        held = None
        for task, step, kind in events:
            if kind == "assigned":
                held = task
            else:
                assert task == held and tuple(data["tasks"][task][1:]) == replay[i][step]
                finished += 1
    assert finished == data["numTaskFinished"] > 0


def test_the_planviz_map_is_not_written_over_an_input(tmp_path, capsys):
    (tmp_path / "run.planviz.map").write_text(load_map("kiva-6x4").to_text())  # the run's own map
    argv = ["simulate", "--map", str(tmp_path / "run.planviz.map"), "--lorr-output", str(tmp_path / "run.json")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "run.planviz.map" in err and err.startswith("fleet: error: ")
