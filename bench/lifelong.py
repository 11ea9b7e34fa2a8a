"""Benchmark: lifelong warehouse throughput, the scheduler against RHCR (PBS) and lifelong pypibt.

What it measures: tasks finished per step on ``kiva-33x46.map`` under the
RHCR protocol (Li et al., AAAI 2021), with the planning time per step, the
share of the free-flow bound, collisions and deadlock breaks.

Protocol, per robot count (60, 100, 140, 200) and seed (0 .. ``--seeds`` - 1):

- ``fleet.sim.simulate(w, robots, 1000, seed=s, tasks="endpoints",
  starts="homes", table=table)`` with the default window 32 and replanning
  every 16 steps: robots start on random distinct ``r`` home cells (beyond the
  map's 192 homes the rest start on random free cells, as the env does);
  every goal is a uniformly random ``e`` pick endpoint, and a robot that
  reaches it gets the next;
- throughput = tasks finished / steps; ms per step = the scheduler's time
  (``SimResult.ms_per_step``, the env's own step not included); share of
  free flow = throughput / ``fleet.sim.free_flow(w, robots)`` (robots / the
  mean BFS distance between distinct endpoints; the issue gives robots / 22.8);
- collisions come from the env; "deadlocks broken" counts the scheduler's
  jam breaks (more than half the fleet without progress over 20 steps); a run
  with none "never stalled";
- the runs go to ``--jobs`` worker processes (default 1, so that ms per step
  is not inflated by a second run on this 2-core machine; ``--jobs 2`` halves
  the wall time and leaves throughput unchanged), each building the shared
  Q-table once (``fleet.sim.goal_table(w, "endpoints")``, all 480 endpoints);
- figures are the median over the seeds, with min..max.

``simulate`` checks every trajectory with ``fleet.planners.validate`` (no code
shared with the scheduler); a broken one is a correctness failure: the script
prints it and exits 1.

Peers, from the issue (measured on this machine by its author, not in this
run): RHCR with PBS (C++) 2.27 tasks per step at 60 robots in 3.8 ms per
step and 3.31 at 100 in 41 ms per step; at 140 it stopped at step 500 ("too
many traffic jams"). Lifelong pypibt (Python): 1.79 / 2.33 / 2.57 / 2.67 at
60 / 100 / 140 / 200.

Targets (medians): at least 2.4 / 3.6 / 4.2 / 4.8 tasks per step at 60 /
100 / 140 / 200 robots, at most 10 ms per step at 100 robots, zero
collisions and never stalled in every run. A missed target is printed as
MISSED with its figure; the script still exits 0.

Needs: numpy, networkx and the project; ``../shared/maps/`` beside the
repository (without it the script says so and exits 0).

Run from the repository root::

    python bench/lifelong.py                          # 4 counts x 3 seeds x 1000 steps (about a minute)
    python bench/lifelong.py --steps 200 --robots 60  # a quick run
    python bench/lifelong.py --seeds 5 --json         # more seeds, every figure as one JSON object
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from _report import add_markdown, finish, print_results, spread  # bench/ is on sys.path when a script in it runs

from fleet.config import RunConfig
from fleet.envs.maps import Warehouse, read_map
from fleet.planners.qlearning import QTable
from fleet.planners.validate import PlanError
from fleet.sim import free_flow, goal_table, simulate

MAPS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "maps"
MAP_NAME = "kiva-33x46.map"
ROBOTS = (60, 100, 140, 200)
STEPS = 1000
SEEDS = 3
PROCESSES = 1
TARGETS = {60: 2.4, 100: 3.6, 140: 4.2, 200: 4.8}  # tasks per step (median)
MS_TARGET_ROBOTS, MS_TARGET = 100, 10.0  # ms per step (median) at 100 robots
ISSUE_MEAN_DISTANCE = 22.8  # the issue's free-flow bound: robots / 22.8
RHCR = {  # RHCR with PBS (C++), from the issue
    60: "2.27 in 3.8 ms/step",
    100: "3.31 in 41 ms/step",
    140: "stopped at step 500: too many traffic jams",
}
PYPIBT = {60: 1.79, 100: 2.33, 140: 2.57, 200: 2.67}  # lifelong pypibt (Python), from the issue
ISSUE_FREE_FLOW = {60: 2.63, 100: 4.38, 140: 6.13, 200: 8.76}

# One per worker process: the map and its Q-table, built once by ``_init``.
_worker: dict[str, Any] = {}


def log(msg: str) -> None:
    """Progress on stderr, so that ``--json`` output stays one object."""
    print(msg, file=sys.stderr, flush=True)


def med(xs: list[float]) -> dict[str, float]:
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs)}


# ------------------------------------------------------------------ workers
def _init(map_path: str) -> None:
    """Worker start: read the map and build the shared endpoint Q-table once."""
    t0 = time.perf_counter()
    w = read_map(map_path)
    table = goal_table(w, "endpoints")
    _worker.update(warehouse=w, table=table, table_seconds=time.perf_counter() - t0)


def _run(job: tuple[int, int, int]) -> dict[str, Any]:
    """One simulation: ``(robots, seed, steps)`` -> its figures."""
    robots, seed, steps = job
    w: Warehouse = _worker["warehouse"]
    table: QTable = _worker["table"]
    r = simulate(RunConfig(map=w, robots=robots, steps=steps, seed=seed, tasks="endpoints",
                           starts="homes"), table=table)
    return {
        "robots": robots,
        "seed": seed,
        "steps": r.steps,
        "tasks_completed": r.tasks_completed,
        "throughput": r.throughput,
        "ms_per_step": r.ms_per_step,
        "collisions": r.collisions,
        "deadlocks_broken": r.deadlocks_broken,
        "stalled": r.stalled,
        "seconds": r.seconds,
        "stats": r.stats,
        "table_seconds": _worker["table_seconds"],
    }


def run_all(robots: list[int], seeds: int, steps: int, jobs_n: int = PROCESSES) -> list[dict[str, Any]]:
    """Every (robots, seed) run on ``jobs_n`` workers, the longest first."""
    jobs = [(n, s, steps) for n in sorted(robots, reverse=True) for s in range(seeds)]
    out = []
    with multiprocessing.Pool(jobs_n, initializer=_init, initargs=(str(MAPS_DIR / MAP_NAME),)) as pool:
        for r in pool.imap_unordered(_run, jobs):
            log(
                f"{r['robots']} robots, seed {r['seed']}: {r['throughput']:.3f} tasks/step, "
                f"{r['ms_per_step']:.1f} ms/step, {r['seconds']:.1f} s"
            )
            out.append(r)
    return sorted(out, key=lambda r: (r["robots"], r["seed"]))


# ------------------------------------------------------------------ report
def summarise(runs: list[dict[str, Any]], w: Warehouse) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for n in sorted({r["robots"] for r in runs}):
        mine = [r for r in runs if r["robots"] == n]
        ff = free_flow(w, n)
        out[str(n)] = {
            "throughput": med([r["throughput"] for r in mine]),
            "ms_per_step": med([r["ms_per_step"] for r in mine]),
            "free_flow": ff,
            "free_flow_issue": ISSUE_FREE_FLOW.get(n, n / ISSUE_MEAN_DISTANCE),
            "share_of_free_flow": med([r["throughput"] / ff for r in mine]),
            "collisions": sum(r["collisions"] for r in mine),
            "deadlocks_broken": med([r["deadlocks_broken"] for r in mine]),
            "never_stalled": sum(not r["stalled"] for r in mine),
            "runs": len(mine),
            "peers": {"rhcr_pbs": RHCR.get(n), "pypibt": PYPIBT.get(n)},
        }
    return out


def targets(res: dict[str, Any]) -> list[tuple[str, bool, str]]:
    """(name, met, figure) for every target whose robot count was run."""
    out = []
    s = res["summary"]
    for n, goal in TARGETS.items():
        if str(n) in s:
            t = s[str(n)]["throughput"]
            figure = f"{t['median']:.3f} ({t['min']:.3f}..{t['max']:.3f})"
            out.append((f"{n} robots: >= {goal:g} tasks/step", t["median"] >= goal, figure))
    if str(MS_TARGET_ROBOTS) in s:
        ms = s[str(MS_TARGET_ROBOTS)]["ms_per_step"]
        figure = f"{ms['median']:.2f} ms ({ms['min']:.2f}..{ms['max']:.2f})"
        out.append((f"{MS_TARGET_ROBOTS} robots: <= {MS_TARGET:g} ms/step", ms["median"] <= MS_TARGET, figure))
    runs = res["runs"]
    collisions = sum(r["collisions"] for r in runs)
    out.append(("zero collisions", collisions == 0, f"{collisions} in {len(runs)} runs"))
    stalled = sum(r["stalled"] for r in runs)
    out.append(("never stalled (no deadlock breaks)", stalled == 0, f"{stalled} of {len(runs)} runs stalled"))
    return out


def print_table(res: dict[str, Any]) -> None:
    head = (
        "robots",
        "tasks/step",
        "target",
        "RHCR PBS (C++)",
        "pypibt (Python)",
        "free-flow bound (issue)",
        "share of free flow",
        "ms/step",
        "target",
        "collisions",
        "deadlocks broken",
        "never stalled",
    )
    rows = []
    for key, s in res["summary"].items():
        n = int(key)
        rows.append(
            (
                key,
                spread(s["throughput"]),
                f">= {TARGETS[n]:g}" if n in TARGETS else "-",
                RHCR.get(n, "-"),
                f"{PYPIBT[n]:.2f}" if n in PYPIBT else "-",
                f"{s['free_flow']:.2f} ({s['free_flow_issue']:.2f})",
                f"{s['share_of_free_flow']['median']:.0%} "
                f"({s['share_of_free_flow']['min']:.0%}..{s['share_of_free_flow']['max']:.0%})",
                spread(s["ms_per_step"], ".2f"),
                f"<= {MS_TARGET:g}" if n == MS_TARGET_ROBOTS else "",
                f"{s['collisions']}",
                spread(s["deadlocks_broken"], "g"),
                f"{s['never_stalled']} of {s['runs']} runs",
            )
        )
    print(
        f"lifelong MAPF on {MAP_NAME} (RHCR protocol): starts='homes', tasks='endpoints', {res['steps']} steps, "
        f"seeds 0..{res['seeds'] - 1}, median (min..max)"
    )
    print(
        f"ms/step: scheduler time only; {res['processes']} worker process(es), each with one Q-table "
        f"(goal_table, {res['table_seconds']:.2f} s to build); {res['processes']} run(s) at a time on {res['cpus']} "
        "CPUs (with 2 at a time, ms/step includes their contention)"
    )
    print("free-flow bound: robots / mean BFS distance between endpoints (fleet.sim.free_flow); issue's beside it")
    print("peers: the issue's figures (1000 steps), measured on this machine by its author\n")
    print_results(head, rows, targets(res), res["steps"], STEPS)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=STEPS, help=f"steps per run (default {STEPS})")
    ap.add_argument(
        "--robots",
        type=int,
        nargs="+",
        default=list(ROBOTS),
        help=f"robot counts (default {' '.join(map(str, ROBOTS))})",
    )
    ap.add_argument("--seeds", type=int, default=SEEDS, help=f"seeds 0..N-1 per count (default {SEEDS})")
    ap.add_argument("--jobs", type=int, default=PROCESSES,
                    help=f"worker processes (default {PROCESSES}; 2 inflates ms/step through contention)")
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    add_markdown(ap)
    args = ap.parse_args(argv)
    if args.steps < 1 or args.seeds < 1 or min(args.robots) < 1:
        ap.error("--steps, --seeds and --robots must be positive")
    path = MAPS_DIR / MAP_NAME
    if not path.is_file():
        print(
            f"bench/lifelong.py needs {path} (the ../shared/maps/ folder beside the repository); it is absent, skipping"
        )
        return 0
    t0 = time.perf_counter()
    try:
        runs = run_all(sorted(set(args.robots)), args.seeds, args.steps, max(1, args.jobs))
    except PlanError as exc:
        print(f"CORRECTNESS FAILURE: the trajectory breaks a rule: {exc}", file=sys.stderr)
        return 1
    res: dict[str, Any] = {
        "map": MAP_NAME,
        "steps": args.steps,
        "seeds": args.seeds,
        "processes": max(1, args.jobs),
        "cpus": os.cpu_count(),
        "table_seconds": statistics.median(r["table_seconds"] for r in runs),
        "seconds": time.perf_counter() - t0,
        "runs": runs,
    }
    res["summary"] = summarise(runs, read_map(path))
    return finish(res, targets(res), print_table, args.json, args.markdown)


if __name__ == "__main__":
    sys.exit(main())
