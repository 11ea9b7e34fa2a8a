"""Benchmark: turning robots beside grid moves, RHCR protocol on kiva-33x46.

What it measures: the same runs in both motion models, in the same process
pool: ``fleet.sim.simulate(w, robots, 1000, seed=s, tasks="endpoints",
starts="homes", motion=m)`` for ``m`` in ``grid`` and ``turn`` (the League of
Robot Runners' model: forward, turn either way, wait; a turn takes a step),
seeds 0 .. ``--seeds`` - 1. Each worker learns the endpoint routes once and
runs one short warm-up of each model first, so that the numba kernels and
the tables over headings are not timed. Figures per model: tasks per step
and the scheduler's time per step (medians over the seeds), collisions and
deadlock breaks; the ratio of turn's time per step to grid's, seed by seed,
and its median.

Target (issue 12): turn's time per step at most 2 times grid's (the median
ratio); tasks per step reported beside grid's; zero collisions and no stall.

Needs ``../shared/maps/kiva-33x46.map`` (without it the script says so and
exits 0). Run from the repository root::

    python bench/turn.py                 # 100 robots, 3 seeds, 1000 steps, 2 at a time (about 2 minutes)
    python bench/turn.py --robots 60 --steps 300 --json
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import sys
from pathlib import Path

from _report import finish, print_columns, print_verdicts  # bench/ is on sys.path when a script in it runs

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT.parent / "shared" / "maps" / "kiva-33x46.map"
LIMIT = 2.0  # turn's time per step over grid's
_worker: dict = {}


def _init(path: str) -> None:
    from fleet.config import RunConfig
    from fleet.envs.maps import read_map
    from fleet.sim import goal_table, simulate

    w = read_map(path)
    _worker.update(w=w, table=goal_table(w, "endpoints"))
    for motion in ("grid", "turn"):  # warm-up: compile, learn
        simulate(RunConfig(map=w, robots=20, steps=30, seed=99, tasks="endpoints", starts="homes",
                           motion=motion), table=_worker["table"])


def _run(job: tuple[str, int, int, int]) -> dict:
    from fleet.config import RunConfig
    from fleet.sim import simulate

    motion, robots, seed, steps = job
    r = simulate(RunConfig(map=_worker["w"], robots=robots, steps=steps, seed=seed, tasks="endpoints", starts="homes",
                           motion=motion), table=_worker["table"])
    return {"motion": motion, "seed": seed, "throughput": r.throughput, "ms_per_step": r.ms_per_step,
            "collisions": r.collisions, "deadlocks": r.deadlocks_broken}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, default=100, help="fleet size (default 100)")
    ap.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 (default 3)")
    ap.add_argument("--steps", type=int, default=1000, help="steps per run (default 1000)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    args = ap.parse_args()
    if not MAP.exists():
        print(f"skipped: {MAP} is absent (the benchmark maps live in ../shared/maps)")
        return 0
    jobs = [(m, args.robots, s, args.steps) for s in range(args.seeds) for m in ("grid", "turn")]
    with multiprocessing.Pool(max(1, args.jobs), initializer=_init, initargs=(str(MAP),)) as pool:
        runs = pool.map(_run, jobs)
    by = {m: {r["seed"]: r for r in runs if r["motion"] == m} for m in ("grid", "turn")}
    ratios = [by["turn"][s]["ms_per_step"] / by["grid"][s]["ms_per_step"] for s in range(args.seeds)]
    res = {"robots": args.robots, "steps": args.steps, "seeds": args.seeds, "runs": runs,
           "median": {m: {k: statistics.median(r[k] for r in by[m].values()) for k in ("throughput", "ms_per_step")}
                      for m in by},
           "ms_ratio": ratios, "ms_ratio_median": statistics.median(ratios)}
    targets = [
        (f"turn's ms per step <= {LIMIT:g} x grid's", res["ms_ratio_median"] <= LIMIT,
         f"{res['ms_ratio_median']:.2f} x (seeds: {', '.join(f'{x:.2f}' for x in ratios)})"),
        ("zero collisions, no stall", all(r["collisions"] == 0 and r["deadlocks"] == 0 for r in runs),
         f"{sum(r['collisions'] for r in runs)} collisions, {sum(r['deadlocks'] for r in runs)} deadlock breaks"),
    ]

    def table(res: dict) -> None:
        rows = [[m, f"{res['median'][m]['throughput']:.3f}", f"{res['median'][m]['ms_per_step']:.2f}"]
                for m in ("grid", "turn")]
        print_columns(["motion", "tasks/step (median)", "ms/step (median)"], rows)
        t, g = res["median"]["turn"]["throughput"], res["median"]["grid"]["throughput"]
        print(f"\nkiva-33x46, RHCR protocol, {res['robots']} robots, {res['steps']} steps, seeds 0-{res['seeds'] - 1}; "
              f"turn's tasks per step {t / g:.1%} of grid's")
        print_verdicts(targets)

    finish(res, targets, table, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
