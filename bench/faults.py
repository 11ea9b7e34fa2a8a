"""Benchmark: lifelong throughput when robots are late or break down, against two baselines.

What it measures: on ``kiva-33x46.map`` under the RHCR protocol (homes,
endpoint tasks, 1000 steps, seeds 0..4) at 100 and 200 robots, with the
faults of ``fleet.envs.faults``:

- random delays (Bernoulli, durations uniform in 2..8 steps, LoRR's warehouse
  example) at p = 0, 0.001, 0.003, 0.01, 0.03 per robot-step: the throughput
  curve;
- delays at p = 0.03 with durations 1..8, and breakdowns at one per 200
  robot-steps (MTBF 200 steps, repaired after 20): the stress cases;

each run three ways (``fleet.sim.simulate(..., fault_response=...)``):
``robust`` (the scheduler: delayed and stopped robots held in place for as
long as the env reports, plans that break replanned, PIBT for the rest),
and the baselines measured in the same run: ``replan`` (everybody planned
afresh at every new delay or breakdown) and ``wait`` (lockstep execution, as
a planner without robust execution does: the whole fleet waits while any
robot is delayed or stopped).

Figures per (robots, case, response), medians over the seeds: tasks per step,
its share of the fault-free throughput (same response, same run), the
scheduler's ms per step and its ratio to the fault-free ms per step,
collisions (the env's count), stalls (deadlock breaks), robot-steps lost to
faults. ``simulate`` checks every trajectory with ``fleet.planners.validate`` and
the fault rules (nobody moves while delayed or stopped, nobody enters a
closed cell) on every step; a broken one fails the script (exit 1).

Targets (the issue's): zero collisions and no stall at every fault rate;
at p = 0.003, at least 95 % of the fault-free throughput at 100 robots; ms
per step with faults at most 1.5 times the fault-free figure.

Needs ``../shared/maps/kiva-33x46.map`` (it says so and exits 0 without it).

Run from the repository root::

    python bench/faults.py                     # everything (about 20 minutes with --jobs 2)
    python bench/faults.py --seeds 2 --steps 300 --robots 100   # a quick look
    python bench/faults.py --json
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

# bench/ is on sys.path when a script in it runs
from _report import add_markdown, finish, print_columns, print_verdicts

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT.parent / "shared" / "maps" / "kiva-33x46.map"
ROBOTS = (100, 200)
SEEDS = 5
STEPS = 1000
RESPONSES = ("robust", "replan", "wait")
CURVE = (0.0, 0.001, 0.003, 0.01, 0.03)
#: case name -> FaultModel keyword arguments
CASES: dict[str, dict] = {
    **{f"delay p={p:g}": {"delay_p": p, "delay_steps": (2, 8)} for p in CURVE},
    "delay p=0.03, 1-8 steps": {"delay_p": 0.03, "delay_steps": (1, 8)},
    "breakdowns, MTBF 200": {"breakdown_mtbf": 200.0, "repair_steps": 20},
}
FREE = "delay p=0"
THROUGHPUT_CASE, THROUGHPUT_ROBOTS, THROUGHPUT_SHARE = "delay p=0.003", 100, 0.95
MS_RATIO = 1.5

_table: dict = {}


def _warm_up() -> None:
    """Per worker: the map, the route table, and the compiled kernels (a short
    run with faults), so that no run's ms per step carries numba's compile."""
    from fleet.config import RunConfig
    from fleet.envs.maps import load_map
    from fleet.sim import goal_table, simulate

    _table["w"] = load_map(str(MAP))
    _table["table"] = goal_table(_table["w"], "endpoints")
    simulate(RunConfig(map=_table["w"], robots=20, steps=30, tasks="endpoints", starts="homes", delay_p=0.05,
                       breakdown_mtbf=50.0), table=_table["table"])


def run_one(robots: int, case: str, response: str, seed: int, steps: int) -> dict:
    from fleet.config import RunConfig
    from fleet.envs.faults import FaultModel
    from fleet.setup import prepare
    from fleet.sim import simulate

    if "w" not in _table:
        _warm_up()
    model = FaultModel(**CASES[case])
    t0 = time.perf_counter()
    config = RunConfig(map=_table["w"], robots=robots, steps=steps, seed=seed, tasks="endpoints", starts="homes",
                       fault_response=response)
    r = simulate(setup=prepare(config, _table["table"]).replace(faults=model if model.active else None))
    f = r.metrics.get("faults", {})
    return {"robots": robots, "case": case, "response": response, "seed": seed, "throughput": r.throughput,
            "ms_per_step": r.ms_per_step, "collisions": r.collisions, "deadlocks": r.deadlocks_broken,
            "lost_share": f.get("robot_steps_lost_share", 0.0), "delays": f.get("delays", 0),
            "breakdowns": f.get("breakdowns", 0), "seconds": time.perf_counter() - t0}


def summarise(runs: list[dict]) -> dict:
    out: dict[str, Any] = {}
    cases, responses = list(CASES), list(RESPONSES)
    keys = {(r["robots"], r["case"], r["response"]) for r in runs}
    for key in sorted(keys, key=lambda k: (k[0], responses.index(k[2]), cases.index(k[1]))):
        mine = [r for r in runs if (r["robots"], r["case"], r["response"]) == key]
        free = [r for r in runs if (r["robots"], r["case"], r["response"]) == (key[0], FREE, key[2])]
        th, ms = (statistics.median(r[k] for r in mine) for k in ("throughput", "ms_per_step"))
        th0 = statistics.median(r["throughput"] for r in free) if free else float("nan")
        ms0 = statistics.median(r["ms_per_step"] for r in free) if free else float("nan")
        out["|".join(map(str, key))] = {
            "robots": key[0], "case": key[1], "response": key[2], "runs": len(mine), "throughput": th,
            "throughput_min": min(r["throughput"] for r in mine), "throughput_max": max(r["throughput"] for r in mine),
            "share_of_fault_free": th / th0 if th0 else float("nan"), "ms_per_step": ms,
            "ms_ratio": ms / ms0 if ms0 else float("nan"), "collisions": sum(r["collisions"] for r in mine),
            "stalled_runs": sum(1 for r in mine if r["deadlocks"]),
            "lost_share": statistics.median(r["lost_share"] for r in mine),
        }
    return out


def targets(res: dict) -> list[tuple[str, bool, str]]:
    s = [v for v in res["summary"].values() if v["response"] == "robust"]
    out = []
    col = sum(v["collisions"] for v in s)
    stalls = sum(v["stalled_runs"] for v in s)
    out.append(("zero collisions, robust, every case", col == 0, f"{col} collisions"))
    out.append(("no stall, robust, every case", stalls == 0, f"{stalls} runs with a deadlock break"))
    for v in s:
        if v["case"] == THROUGHPUT_CASE and v["robots"] == THROUGHPUT_ROBOTS:
            out.append((f"{THROUGHPUT_CASE} at {THROUGHPUT_ROBOTS} robots: >= {THROUGHPUT_SHARE:.0%} of fault-free",
                        v["share_of_fault_free"] >= THROUGHPUT_SHARE, f"{v['share_of_fault_free']:.1%}"))
    worst = max((v for v in s if v["case"] != FREE), key=lambda v: v["ms_ratio"], default=None)
    if worst is not None:
        out.append((f"ms per step with faults <= {MS_RATIO:g} x fault-free (worst case)",
                    worst["ms_ratio"] <= MS_RATIO,
                    f"{worst['ms_ratio']:.2f} x ({worst['case']}, {worst['robots']} robots)"))
        for v in s:
            if v["case"] != FREE and v["ms_ratio"] > MS_RATIO:
                out.append((f"  ms ratio {v['case']}, {v['robots']} robots", False, f"{v['ms_ratio']:.2f} x"))
    return out


def print_table(res: dict) -> None:
    head = ("robots", "case", "response", "tasks/step (median, min..max)", "share of fault-free", "ms/step",
            "x fault-free", "collisions", "stalled runs", "robot-steps lost")
    rows = []
    for v in res["summary"].values():
        rows.append((str(v["robots"]), v["case"], v["response"],
                     f"{v['throughput']:.3f} ({v['throughput_min']:.3f}..{v['throughput_max']:.3f})",
                     f"{v['share_of_fault_free']:.1%}", f"{v['ms_per_step']:.2f}", f"{v['ms_ratio']:.2f}",
                     str(v["collisions"]), f"{v['stalled_runs']} of {v['runs']}", f"{v['lost_share']:.1%}"))
    print(f"kiva-33x46 RHCR protocol with faults: {res['steps']} steps, seeds 0..{res['seeds'] - 1}, "
          f"{res['jobs']} run(s) at a time, {res['seconds']:.0f} s in all")
    print("share of fault-free and x fault-free: against the same response's fault-free runs of this run\n")
    print_columns(head, rows)
    print()
    print_verdicts(targets(res), "" if res["steps"] == STEPS else f"; {res['steps']} steps, not {STEPS}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, nargs="+", default=list(ROBOTS))
    ap.add_argument("--seeds", type=int, default=SEEDS, help=f"seeds 0..N-1 (default {SEEDS})")
    ap.add_argument("--steps", type=int, default=STEPS, help=f"steps per run (default {STEPS})")
    ap.add_argument("--responses", nargs="+", choices=RESPONSES, default=list(RESPONSES))
    ap.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2; ms/step includes contention)")
    ap.add_argument("--json", action="store_true")
    add_markdown(ap)
    args = ap.parse_args(argv)
    if not MAP.is_file():
        print(f"bench/faults.py needs {MAP} (the ../shared/maps/ folder beside the repository); it is absent, skipping")
        return 0
    from fleet.planners.validate import PlanError

    jobs = [(n, c, resp, s, args.steps) for n in args.robots for c in CASES for resp in args.responses
            for s in range(args.seeds)]
    t0 = time.perf_counter()
    try:
        with ProcessPoolExecutor(max_workers=max(1, args.jobs), initializer=_warm_up) as pool:
            runs = list(pool.map(run_one, *zip(*jobs, strict=True)))
    except PlanError as exc:
        print(f"CORRECTNESS FAILURE: {exc}", file=sys.stderr)
        return 1
    res = {"steps": args.steps, "seeds": args.seeds, "jobs": args.jobs, "cpus": os.cpu_count(),
           "seconds": time.perf_counter() - t0, "runs": runs}
    res["summary"] = summarise(runs)
    return finish(res, targets(res), print_table, args.json, args.markdown)


if __name__ == "__main__":
    sys.exit(main())
