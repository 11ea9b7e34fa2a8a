"""Benchmark: the anytime planner on dense fleets, beside the default planner in the same run.

What it measures: issue 20's dense random-32-32-20 instances (``bench/instances.py``:
TR23-random's map and task file, N robots at seeded random distinct free
cells, round-robin tasks, turning robots), each run twice in child
processes of their own: once with the default planner (WHCA* plans executed
by PIBT), once with the anytime planner (``--step-budget SECONDS`` or
``--step-iterations N``: EPIBT over operations guided by the same plans,
then windowed LNS; with ``--no-lanes-too`` a third time, without its
crisscross lanes, ``fleet.planners.guidance``). Per run: tasks per step, the issue's target rate (the
best known per step on the competition's own instances of that size),
deadlock breaks (stalls), collisions, mean / 99th percentile / longest
planning time per step, for a budget in seconds the steps over it, and the
lone-robot bound (``fleet.planners.bfs.lone_tasks``: the tasks a step if every
robot were alone on the map, following its round-robin tasks at full speed,
turns counted). Every trajectory is checked by ``fleet.planners.validate`` inside the run.

Run from the repository root::

    python bench/anytime.py                                  # 200 / 400 / 600 / 800 robots, 1,000 steps (2,000 at 800)
    python bench/anytime.py --robots 400 600 --steps 300 --step-iterations 0
    python bench/anytime.py --problems ../shared/lorr/2023-test/random.domain/TR23-random.json --steps 600
    python bench/anytime.py --lns-rate --robots 400            # the LNS on one thread and on two
    python bench/anytime.py --robots 600 --steps 300 --no-lanes-too  # with and without the lanes

Needs ``../shared/lorr/`` beside the repository (without it it says so and
exits 0). The default planner is single-threaded; the anytime planner's
LNS works in two bands at once, on two threads. ``--jobs 2`` runs two at a
time (then they share the machine and its memory bandwidth: read the ratios).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

# bench/ is on sys.path when a script in it runs
from _report import add_markdown, markdown, print_columns, print_verdicts
from instances import TR23_RANDOM, write_instance

ROOT = Path(__file__).resolve().parents[1]
#: the issue's targets, tasks per step on random-32-32-20 (the best known on the competition's instances)
TARGET = {200: 6.1, 400: 7.4, 600: 5.9, 800: 3.0}

_RUN = """
import json, sys
import numpy as np
from fleet.config import RunConfig
from fleet.envs.lorr import read_problem
from fleet.sim import simulate
from fleet.planners.bfs import lone_tasks
p = read_problem(sys.argv[1])
kw = json.loads(sys.argv[3])
lone = int(lone_tasks(p.warehouse, p.starts, np.ones(p.team_size, dtype=np.int64), p.tasks, int(sys.argv[2])).sum())
r = simulate(RunConfig(problem=sys.argv[1], steps=int(sys.argv[2]), **kw))  # the problem's robots turn
m = r.metrics
print(json.dumps({"robots": r.robots, "steps": r.steps, "tasks": r.tasks_completed, "per_step": r.throughput,
                  "ms": r.ms_per_step, "p99": m["ms_per_step_p99"], "max": m["ms_per_step_max"],
                  "collisions": r.collisions, "deadlocks": r.deadlocks_broken,
                  "budget": m.get("step_budget"), "lone_per_step": lone / max(1, r.steps)}))
"""


_RATE = """
import json, sys, time
import numpy as np
from fleet.config import RunConfig
from fleet.sim import simulate
from fleet.planners.operations import OperationScheduler
made = []
class Kept(OperationScheduler):
    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        made.append(self)
    def _improve(self, t_in, args, guide, working):
        self.kept = (args, guide, working)
        super()._improve(t_in, args, guide, working)
import fleet.planners.operations
fleet.planners.operations.OperationScheduler = Kept  # what fleet.loop imports when a budget is set
r = simulate(RunConfig(problem=sys.argv[1], steps=int(sys.argv[2]), step_iterations=50))
s = made[-1]
args, guide, working = s.kept
iterations, reps = 2000, int(sys.argv[3])
seconds = {1: [], 2: []}
made_ = {1: [], 2: []}
for rep in range(reps + 1):
    for threads in (1, 2):
        s.threads = threads
        stats = np.zeros((threads, 3))
        t0 = time.perf_counter()
        s._lns_call(iterations, args, guide, working, stats)
        if rep:  # the first round warms the kernels
            seconds[threads].append(time.perf_counter() - t0)
            made_[threads].append(stats[:, 0].sum())
rate = {t: float(np.median(np.array(made_[t]) / np.array(seconds[t]))) for t in (1, 2)}
print(json.dumps({"robots": r.robots, "step": r.steps, "reps": reps, "iterations": iterations, "rate": rate}))
"""


def lns_rate(problem: Path, steps: int, timeout: float, reps: int = 15) -> int:
    """The LNS's neighbourhoods a second on one thread and on two (its
    bands): the state after ``steps`` steps (``--step-iterations 50``), the
    same 2,000 iterations from it ``reps`` times each way, alternating; medians."""
    done = subprocess.run([sys.executable, "-c", _RATE, str(problem), str(steps), str(reps)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        print("error: " + (done.stderr.strip().splitlines() or ["failed"])[-1])
        return 1
    r = json.loads(done.stdout.strip().splitlines()[-1])
    one, two = r["rate"]["1"], r["rate"]["2"]
    print_columns(["threads", "LNS neighbourhoods a second (median)"], [["1", f"{one:,.0f}"], ["2", f"{two:,.0f}"]])
    print(f"\nspeed-up from one thread to two: {two / one:.2f} x ({problem.stem}, the state after {r['step']} "
          f"steps, {r['iterations']:,} iterations from it, {r['reps']} times each way, alternating)")
    return 0


def run(problem: Path, steps: int, kw: dict, timeout: float) -> dict:
    try:
        done = subprocess.run([sys.executable, "-c", _RUN, str(problem), str(steps), json.dumps(kw)], cwd=ROOT,
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"stopped after {timeout:g} s"}
    if done.returncode != 0:
        return {"error": (done.stderr.strip().splitlines() or ["failed"])[-1]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[200, 400, 600, 800])
    ap.add_argument("--problems", type=Path, nargs="*", default=[], help="LoRR problem files to run as they are")
    ap.add_argument("--steps", type=int, help="steps per run (default 1,000, 2,000 at 800 robots)")
    budget = ap.add_mutually_exclusive_group()
    budget.add_argument("--step-budget", type=float, help="seconds per step for the anytime planner (default 0.25)")
    budget.add_argument("--step-iterations", type=int, help="LNS neighbourhoods per step instead of a time budget")
    ap.add_argument("--no-lanes-too", action="store_true",
                    help="also run the anytime planner without its lanes (lanes=0), beside it")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=7200.0)
    ap.add_argument("--json", action="store_true")
    add_markdown(ap)
    ap.add_argument("--lns-rate", action="store_true",
                    help="instead: the LNS's neighbourhoods a second on one thread and on two (the first --robots "
                         "size, from its state after --steps steps, default 50)")
    args = ap.parse_args(argv)
    if not TR23_RANDOM.exists():
        print(f"{TR23_RANDOM} is absent (the LoRR problems belong in ../shared/lorr/): nothing to measure")
        return 0
    if args.lns_rate:
        with tempfile.TemporaryDirectory(prefix="fleet-dense-") as tmp:
            return lns_rate(write_instance(TR23_RANDOM, args.robots[0], Path(tmp)), args.steps or 50, args.timeout)
    kw = {"step_iterations": args.step_iterations} if args.step_iterations is not None else \
        {"step_budget": args.step_budget if args.step_budget is not None else 0.25}
    with tempfile.TemporaryDirectory(prefix="fleet-dense-") as tmp:
        cases = [(write_instance(TR23_RANDOM, n, Path(tmp)), n) for n in args.robots if n not in (100,)]
        cases += [(p, None) for p in args.problems]
        jobs = []
        for path, n in cases:
            steps = args.steps or (2000 if n == 800 else 1000)
            jobs += [(path, n, steps, {}), (path, n, steps, kw)]
            if args.no_lanes_too:
                jobs.append((path, n, steps, {**kw, "lanes": 0}))
        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            results = list(pool.map(lambda j: run(j[0], j[2], j[3], args.timeout), jobs))
    rows, targets, out = [], [], []
    for (path, n, steps, k), res in zip(jobs, results, strict=True):
        name = path.stem
        planner = "default" if not k else ", ".join(f"{a}={b}" for a, b in k.items())
        out.append({"problem": name, "planner": planner, **res})
        if "error" in res:
            rows.append([name, planner, str(steps), "error: " + res["error"], "", "", "", "", "", ""])
            continue
        over = res["budget"]["steps_over_10pct"] if res.get("budget") and res["budget"]["seconds"] else ""
        rows.append([name, planner, str(res["steps"]), f"{res['per_step']:.2f}", str(res["deadlocks"]),
                     str(res["collisions"]), f"{res['ms']:.0f} / {res['p99']:.0f} / {res['max']:.0f}", str(over),
                     f"{TARGET[n]:.1f}" if n in TARGET else "", f"{res['lone_per_step']:.2f}"])
        if k == kw and n in TARGET:
            base = next(r for (p2, _, _, k2), r in zip(jobs, results, strict=True) if p2 == path and not k2)
            ratio = res["per_step"] / base["per_step"] if "per_step" in base and base["per_step"] else float("nan")
            targets.append((f"{n} robots: >= {TARGET[n]} tasks per step, no stall", res["per_step"] >= TARGET[n]
                            and res["deadlocks"] == 0, f"{res['per_step']:.2f} per step, {res['deadlocks']} stalls, "
                            f"{ratio:.2f} x the default planner's {base.get('per_step', float('nan')):.2f}"))
    if args.json:
        print(json.dumps({"runs": out, "targets": [{"target": a, "met": b, "figure": c} for a, b, c in targets]},
                         indent=2))
        return 0
    with markdown(args.markdown) if args.markdown else contextlib.nullcontext():
        print_columns(["problem", "planner", "steps", "tasks/step", "stalls", "collisions", "ms mean/p99/max",
                       "steps >10% over", "target", "lone-robot bound"], rows)
        print("\nlone-robot bound: tasks a step if every robot were alone on the map, at full speed, turns counted "
              "(fleet.planners.bfs.lone_tasks)\n")
        print_verdicts(targets)
    return 0


if __name__ == "__main__":
    sys.exit(main())
