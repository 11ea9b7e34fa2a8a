"""Benchmark: the League of Robot Runners 2023 warehouse problems, lifelong, at scale.

What it measures: each problem of ``../shared/lorr/2023/`` named below is run
as ``fleet simulate --problem FILE.json --steps 1000 --record none --json``
does it (``fleet.sim.simulate`` with the problem's map, starts and
round-robin tasks, ``envs.lorr.LoRRTasks``; grid moves, not the
competition's turning robots), each run in a child process of its own so
that its peak memory (``ru_maxrss``) is its own. Figures per run: tasks
finished per step, the scheduler's time per step (mean, and the longest
step: the competition's limit is 1 s per step), collisions (from the env),
deadlock breaks (the scheduler's "more than half the fleet without progress
for 20 steps"), the time to the first step and the peak memory. Every
trajectory is checked step by step by ``planners.validate`` (no code shared
with the scheduler) inside the run; a broken one fails the run, and the
script exits 1.

Targets (the issue's): ``warehouse_large`` with 2,000, 4,000 and 8,000 robots
and ``sortation_large`` with 2,000 and 8,000, 1000 steps each: at most 1 s per
step at 8,000 robots (the competition's own limit per step, here on 2 cores;
checked on the mean and reported beside the longest step), zero collisions,
no stall; tasks finished per step reported for each.

``--jobs 2`` runs two problems at a time (each run is single-threaded, so two
share this 2-core machine about fairly, but memory bandwidth is shared: the
default is 1). A run is stopped after ``--timeout`` seconds (default 3600).

Needs ``../shared/lorr/`` beside the repository (without it the script says
so and exits 0).

Run from the repository root::

    python bench/lorr.py                                   # the five runs of the issue (about 30-60 minutes)
    python bench/lorr.py --problems warehouse_small_200 --steps 200   # a quick one
    python bench/lorr.py --json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from _report import finish, print_columns, print_verdicts  # bench/ is on sys.path when a script in it runs

ROOT = Path(__file__).resolve().parents[1]
LORR = ROOT.parent / "shared" / "lorr" / "2023"
PROBLEMS = ("warehouse_large_2000", "warehouse_large_4000", "warehouse_large_8000", "sortation_large_2000",
            "sortation_large_8000")
STEPS = 1000
MS_LIMIT = 1000.0  # ms per step at 8,000 robots
LIMIT_ROBOTS = 8000

_RUN = """
import json, resource, sys, time
t0 = time.perf_counter()
from envs.lorr import LoRRTasks, read_problem
from fleet.sim import simulate
problem = read_problem(sys.argv[1])
first = []
def progress(step, total):
    if step == 1:
        first.append(time.perf_counter() - t0)
r = simulate(problem.warehouse, problem.team_size, int(sys.argv[2]), tasks=LoRRTasks(problem),
             starts=problem.start_cells, record=None, progress=progress, motion=sys.argv[3],
             route_memory=sys.argv[4])
print(json.dumps({"robots": r.robots, "steps": r.steps, "tasks": r.tasks_completed, "throughput": r.throughput,
                  "ms_per_step": r.ms_per_step, "ms_per_step_max": r.metrics["ms_per_step_max"],
                  "collisions": r.collisions, "deadlocks": r.deadlocks_broken, "first_step_s": first[0],
                  "wall_s": time.perf_counter() - t0, "stats": r.stats,
                  "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9}))
"""


def run(name: str, steps: int, timeout: float, motion: str = "grid", memory: str = "1G") -> dict:
    """One problem in a child process; its figures, or its error."""
    path = LORR / f"{name}.json"
    try:
        done = subprocess.run([sys.executable, "-c", _RUN, str(path), str(steps), motion, memory], cwd=ROOT,
                              capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"name": name, "error": f"stopped after {timeout:g} s"}
    if done.returncode != 0:
        return {"name": name, "error": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "failed"}
    return {"name": name, **json.loads(done.stdout.strip().splitlines()[-1])}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", nargs="+", default=list(PROBLEMS), help="problem names (the JSON files' stems)")
    ap.add_argument("--steps", type=int, default=STEPS, help=f"steps per run (default {STEPS})")
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time (default 1)")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds before a run is stopped")
    ap.add_argument("--motion", choices=("grid", "turn"), default="grid",
                    help="grid moves (default) or the competition's turning robots")
    ap.add_argument("--route-memory", default="1G",
                    help="the route table's memory cap (default 1G; turn mode at 8,000 robots needs 2G)")
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    args = ap.parse_args()
    if not LORR.exists():
        print(f"skipped: {LORR} is absent (the LoRR problems live in ../shared/lorr)")
        return 0
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        runs = list(pool.map(lambda n: run(n, args.steps, args.timeout, args.motion, args.route_memory),
                             args.problems))
    res = {"steps": args.steps, "jobs": args.jobs, "motion": args.motion, "runs": runs}
    targets = []
    for r in runs:
        if "error" in r:
            targets.append((f"{r['name']}: runs", False, r["error"]))
            continue
        targets.append((f"{r['name']}: zero collisions, no stall", r["collisions"] == 0 and r["deadlocks"] == 0,
                        f"{r['collisions']} collisions, {r['deadlocks']} deadlock breaks"))
        if r["robots"] >= LIMIT_ROBOTS:
            targets.append((f"{r['name']}: <= {MS_LIMIT:g} ms per step", r["ms_per_step"] <= MS_LIMIT,
                            f"{r['ms_per_step']:.0f} ms mean, longest {r['ms_per_step_max']:.0f} ms"))

    def table(res: dict) -> None:
        rows = [[r["name"], "error", r["error"]] + [""] * 6 if "error" in r else
                [r["name"], str(r["robots"]), f"{r['throughput']:.2f}", f"{r['ms_per_step']:.0f}",
                 f"{r['ms_per_step_max']:.0f}", str(r["collisions"]), str(r["deadlocks"]), f"{r['first_step_s']:.1f}",
                 f"{r['peak_gb']:.2f}"] for r in res["runs"]]
        print_columns(["problem", "robots", "tasks/step", "ms/step", "longest ms", "collisions", "deadlocks",
                       "first step s", "peak GB"], rows)
        print(f"\n{res['steps']} steps each, {res['motion']} moves, {res['jobs']} run(s) at a time; "
              f"peer: the competition's limit of {MS_LIMIT:g} ms per step")
        print_verdicts(targets)

    finish(res, targets, table, args.json)
    return 1 if any("error" in r for r in runs) else 0


if __name__ == "__main__":
    sys.exit(main())
