"""Benchmark: PlanViz, the League of Robot Runners' viewer, opens fleet's ``--lorr-output`` of any run.

For a grid run and a turning run (``--motion``) on a map that is not a LoRR
problem's (default the built-in ``kiva-6x4``, ``--robots`` 40, ``--steps``
200), fleet writes the run with ``--lorr-output`` (the 2023 format and
``run.planviz.map``, ``fleet.logs.planviz``) and ``--record``. PlanViz's own
``script/run.py`` classes (``PlanConfig2023``, which reads the map, the paths,
the errors, the events and the tasks, and ``PlanViz2023``, its window) then
load the files in a child process under a virtual X display (``xvfb-run``),
and the robots' states PlanViz computed (its ``exec_paths``: row, column and
heading at every step) are compared with the recording, read by the mcap
reader. Printed per run: robots x steps, PlanViz's load time beside the time
``fleet view`` takes to write its page of the same recording, and whether
every state matches. Exit 1 when one does not.

The peer is found through ``FLEET_PLANVIZ`` (or ``--planviz``): the folder of
a PlanViz source tree (github.com/MAPF-Competition/PlanViz, with its
``script/``), whose Python needs are installed by
``bench/peers/build_planviz.sh PLANVIZ_SRC VENV`` (then ``FLEET_PLANVIZ_PYTHON
=VENV/bin/python``; the default is this Python). Without it, or without
``xvfb-run`` (Debian: ``apt-get install xvfb``), the script says so and exits 0.

Run from the repository root::

    FLEET_PLANVIZ=PLANVIZ_SRC python bench/planviz.py
    FLEET_PLANVIZ=PLANVIZ_SRC python bench/planviz.py --map ../shared/lorr/2023/maps/warehouse_large.map \\
        --robots 1000 --steps 200 --motion grid
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fleet.cli import main as fleet_main
from fleet.logs import iter_steps
from fleet.logs.planviz import map_beside
from fleet.logs.trajectories import read_trajectories
from fleet.view import write_view

# PlanViz's heading numbers (script/util.py DIRECTION: E 0, N 1, W 2, S 3)
PLANVIZ_HEADING = "ENWS"

DRIVER = r"""
import json, math, sys, time
sys.path.insert(0, sys.argv[1])
from plan_config import PlanConfig2023
from plan_viz import PlanViz2023
t = time.perf_counter()
pcf = PlanConfig2023(sys.argv[2], sys.argv[3], math.inf, 0, math.inf, None, None, None, [], "", [], "")
PlanViz2023(pcf, True, True, False, False, False)
pcf.window.update()
seconds = time.perf_counter() - t
states = [[list(s) for s in pcf.exec_paths[a]] for a in range(pcf.team_size)]
with open(sys.argv[4], "w") as f:
    json.dump({"seconds": seconds, "states": states, "tasks": len(pcf.tasks)}, f)
"""


def run_one(planviz: Path, python: str, map_name: str, robots: int, steps: int, motion: str, tmp: Path) -> dict:
    out, rec = tmp / f"{motion}.json", tmp / f"{motion}.mcap"
    argv = ["simulate", "--map", map_name, "--robots", str(robots), "--steps", str(steps), "--motion", motion,
            "--tasks", "endpoints", "--starts", "random", "--lorr-output", str(out), "--record", str(rec), "--quiet"]
    with contextlib.redirect_stdout(io.StringIO()):
        status = fleet_main(argv)
    if status != 0:
        raise SystemExit(f"fleet {' '.join(argv)} failed")
    t = time.perf_counter()
    write_view(read_trajectories(rec), tmp / f"{motion}.html")
    view_s = time.perf_counter() - t
    got = tmp / f"{motion}.planviz.json"
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1600x1000x24", python, "-c", DRIVER, str(planviz / "script"),
           str(map_beside(out)), str(out), str(got)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=3600, cwd=planviz / "script")
    if proc.returncode != 0 or not got.exists():
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
        return {"motion": motion, "robots": robots, "steps": steps, "ok": False, "why": " | ".join(tail)}
    seen = json.loads(got.read_text())
    mismatches = 0
    for s in iter_steps(rec):
        for r in s.robots:
            k = int(r.id.split("_")[1])
            row, col, head = seen["states"][k][s.step]
            want_head = -1 if r.heading is None else PLANVIZ_HEADING.index(r.heading)
            mismatches += (row, col, head) != (r.row, r.col, want_head)
    return {"motion": motion, "robots": robots, "steps": steps, "ok": mismatches == 0, "mismatches": mismatches,
            "planviz_s": seen["seconds"], "view_s": view_s, "tasks": seen["tasks"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planviz", default=os.environ.get("FLEET_PLANVIZ"), help="PlanViz's source folder")
    ap.add_argument("--python", default=os.environ.get("FLEET_PLANVIZ_PYTHON", sys.executable),
                    help="the Python that runs PlanViz (default FLEET_PLANVIZ_PYTHON, else this one)")
    ap.add_argument("--map", default="kiva-6x4")
    ap.add_argument("--robots", type=int, default=40)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--motion", nargs="+", default=["grid", "turn"], choices=("grid", "turn"))
    args = ap.parse_args(argv)
    if not args.planviz or not (Path(args.planviz) / "script" / "run.py").exists():
        print("PlanViz not found: set FLEET_PLANVIZ (or --planviz) to a PlanViz source folder "
              "(github.com/MAPF-Competition/PlanViz); see bench/README.md. Nothing run.")
        return 0
    if shutil.which("xvfb-run") is None:
        print("xvfb-run not found (Debian: apt-get install xvfb): PlanViz needs a display. Nothing run.")
        return 0
    print(f"PlanViz at {args.planviz}, run by {args.python}; map {args.map}")
    print(f"{'motion':>6} {'robots x steps':>15} {'PlanViz load s':>15} {'fleet view s':>13}  states equal")
    bad = 0
    with tempfile.TemporaryDirectory() as d:
        for motion in args.motion:
            r = run_one(Path(args.planviz).resolve(), args.python, args.map, args.robots, args.steps, motion, Path(d))
            if not r["ok"] and "why" in r:
                print(f"{motion:>6} {args.robots:>6} x {args.steps:<7} PlanViz failed: {r['why']}")
                bad += 1
                continue
            verdict = "yes" if r["ok"] else f"NO ({r['mismatches']} robot-steps differ)"
            print(f"{motion:>6} {args.robots:>6} x {args.steps:<7} {r['planviz_s']:>15.2f} {r['view_s']:>13.2f}  "
                  f"{verdict}")
            bad += not r["ok"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
