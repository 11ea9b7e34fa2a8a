"""Benchmark: learned congestion-aware routes against plain shortest routes, lifelong on kiva-33x46.

What it measures: whether re-learning the shared Q-table from where robots
wait (``fleet.planners.congestion.CongestionLearner``, the ``retable`` hook of
``fleet.sim.simulate``) raises throughput over the plain shortest-route table.

Protocol (the RHCR protocol of ``bench/lifelong.py``), per robot count (60,
100, 140, 200) and seed (``--first-seed`` .. ``--first-seed + --seeds - 1``,
by default 0 .. 2):

- plain arm: ``fleet.sim.simulate(w, robots, 1000, seed=s, tasks="endpoints",
  starts="homes", table=plain, retable=None)``;
- congestion arm, one per setting: the same call with
  ``retable=CongestionLearner(plain, alpha=A, period=P, memory=M)``, a fresh
  learner per run: every P steps the cell costs ``1 + A * rho`` (``rho``
  robots waiting in the cell per step, an average that keeps M of the old
  estimate each period) are learned by undiscounted Q-learning and the
  scheduler routes by the new table from the next step on;
- both arms run the same seeds in the same process, one run at a time; the
  plain table is learned once (``fleet.sim.goal_table(w, "endpoints", dense=True)``, all
  480 endpoints) and shared by every run;
- throughput = tasks finished / steps; the figures are medians over the seeds
  with min..max, the ratio of the medians, and the paired ratio (congestion /
  plain on the same seed) with its min..max, which is the seed-to-seed noise
  to read a gain against; collisions come from the env and must be 0;
  "relearn s" is the median time of one re-learning.

``simulate`` checks every trajectory with ``fleet.planners.validate`` (no code
shared with the scheduler or the learner); a broken one is a correctness
failure: the script prints it and exits 1.

Targets, per setting at 140 and 200 robots: congestion throughput above plain
on every seed (paired ratio > 1 for all seeds), and zero collisions in every
run. A miss prints MISSED with its figure; the script still exits 0.

Needs: numpy, networkx and the project; ``../shared/maps/kiva-33x46.map``
beside the repository (without it the script says so and exits 0).

Run from the repository root::

    python bench/congestion.py                                  # 4 counts x 3 seeds x 2 arms (about 4 minutes)
    python bench/congestion.py --robots 140 200 --seeds 5       # the counts that matter, more seeds
    python bench/congestion.py --alpha 16 32 --period 100 200   # a grid of settings against one plain arm
    python bench/congestion.py --first-seed 3 --seeds 5         # fresh seeds, to confirm a tuned setting
    python bench/congestion.py --steps 200 --robots 60 --seeds 1  # a quick run
"""

from __future__ import annotations

import argparse
import itertools
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from _report import finish, print_results, spread  # bench/ is on sys.path when a script in it runs

from fleet.config import RunConfig
from fleet.envs.maps import read_map
from fleet.planners.congestion import CongestionLearner
from fleet.planners.validate import PlanError
from fleet.sim import goal_table, simulate

MAPS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "maps"
MAP_NAME = "kiva-33x46.map"
ROBOTS = (60, 100, 140, 200)
TARGET_ROBOTS = (140, 200)
STEPS = 1000
SEEDS = 3
ALPHA, PERIOD, MEMORY = 32.0, 100, 0.5  # the recommended setting


def log(msg: str) -> None:
    """Progress on stderr, so that ``--json`` output stays one object."""
    print(msg, file=sys.stderr, flush=True)


def med(xs: list[float]) -> dict[str, float]:
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs)}


def setting_name(alpha: float, period: int, memory: float) -> str:
    return f"alpha={alpha:g} period={period} memory={memory:g}"


def _one(w, table, robots: int, seed: int, steps: int, learner: CongestionLearner | None) -> dict[str, Any]:
    r = simulate(RunConfig(map=w, robots=robots, steps=steps, seed=seed, tasks="endpoints",
                           starts="homes"), table=table, retable=learner)
    out = {
        "robots": robots,
        "seed": seed,
        "throughput": r.throughput,
        "tasks_completed": r.tasks_completed,
        "collisions": r.collisions,
        "deadlocks_broken": r.deadlocks_broken,
        "ms_per_step": r.ms_per_step,
        "seconds": r.seconds,
    }
    if learner is not None:
        hist = learner.history
        out["relearns"] = len(hist)
        out["relearn_seconds"] = statistics.median(h.seconds for h in hist) if hist else 0.0
        out["rejected"] = sum(not h.accepted for h in hist)
        out["longer_routes"] = hist[-1].longer if hist else 0.0
        out["max_cost"] = hist[-1].max_cost if hist else 1.0
    return out


Setting = tuple[float, int, float]  # (alpha, period, memory)


def run_all(robots: list[int], seeds: list[int], steps: int, settings: list[Setting]) -> dict[str, Any]:
    """Every (robots, seed): the plain arm, then each setting's congestion arm."""
    w = read_map(MAPS_DIR / MAP_NAME)
    t0 = time.perf_counter()
    table = goal_table(w, "endpoints", dense=True)  # the dense table CongestionLearner learns again from
    table_seconds = time.perf_counter() - t0
    plain: list[dict[str, Any]] = []
    learned: dict[str, list[dict[str, Any]]] = {setting_name(*s): [] for s in settings}
    for n in sorted(robots, reverse=True):
        for seed in seeds:
            r = _one(w, table, n, seed, steps, None)
            log(f"{n} robots, seed {seed}, plain: {r['throughput']:.3f} tasks/step, {r['seconds']:.1f} s")
            plain.append(r)
            for alpha, period, memory in settings:
                name = setting_name(alpha, period, memory)
                learner = CongestionLearner(table, alpha=alpha, period=period, memory=memory)
                c = _one(w, table, n, seed, steps, learner)
                log(
                    f"{n} robots, seed {seed}, {name}: {c['throughput']:.3f} tasks/step "
                    f"({c['throughput'] / r['throughput']:.4f} x plain), {c['seconds']:.1f} s, "
                    f"{c['relearns']} relearns of {c['relearn_seconds']:.2f} s"
                )
                learned[name].append(c)
    return {"table_seconds": table_seconds, "plain": plain, "congestion": learned}


def summarise(res: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    plain = {(r["robots"], r["seed"]): r for r in res["plain"]}
    for name, runs in res["congestion"].items():
        per: dict[str, Any] = {}
        for n in sorted({r["robots"] for r in runs}):
            mine = sorted((r for r in runs if r["robots"] == n), key=lambda r: r["seed"])
            base = [plain[(n, r["seed"])] for r in mine]
            tp_p = med([b["throughput"] for b in base])
            tp_c = med([r["throughput"] for r in mine])
            per[str(n)] = {
                "plain": tp_p,
                "congestion": tp_c,
                "ratio_of_medians": tp_c["median"] / tp_p["median"],
                "paired_ratio": med([r["throughput"] / b["throughput"] for r, b in zip(mine, base, strict=True)]),
                "collisions_plain": sum(b["collisions"] for b in base),
                "collisions_congestion": sum(r["collisions"] for r in mine),
                "relearn_seconds": statistics.median(r["relearn_seconds"] for r in mine),
                "relearns": statistics.median(r["relearns"] for r in mine),
                "rejected": sum(r["rejected"] for r in mine),
                "longer_routes": med([r["longer_routes"] for r in mine]),
                "max_cost": med([r["max_cost"] for r in mine]),
                "runs": len(mine),
            }
        out[name] = per
    return out


def targets(res: dict[str, Any]) -> list[tuple[str, bool, str]]:
    out = []
    for name, per in res["summary"].items():
        for n in TARGET_ROBOTS:
            if str(n) in per:
                p = per[str(n)]["paired_ratio"]
                out.append((
                    f"{name}, {n} robots: above plain on every seed",
                    p["min"] > 1.0,
                    f"paired ratio {p['median']:.4f} ({p['min']:.4f}..{p['max']:.4f})",
                ))
    runs = res["plain"] + [r for rs in res["congestion"].values() for r in rs]
    collisions = sum(r["collisions"] for r in runs)
    out.append(("zero collisions", collisions == 0, f"{collisions} in {len(runs)} runs"))
    return out


def print_table(res: dict[str, Any]) -> None:
    head = ("setting", "robots", "plain tasks/step", "congestion tasks/step", "ratio of medians",
            "paired ratio", "collisions", "relearn s", "routes longer", "max cost")
    rows = []
    for name, per in res["summary"].items():
        for key, s in per.items():
            rows.append((
                name, key, spread(s["plain"]), spread(s["congestion"]), f"{s['ratio_of_medians']:.4f}",
                spread(s["paired_ratio"], ".4f"), f"{s['collisions_plain']} / {s['collisions_congestion']}",
                f"{s['relearn_seconds']:.2f} x {s['relearns']:g}", f"{s['longer_routes']['median']:.1%}",
                f"{s['max_cost']['median']:.2f}",
            ))
    print(
        f"learned congestion-aware routes on {MAP_NAME} (RHCR protocol): starts='homes', tasks='endpoints', "
        f"{res['steps']} steps, seeds {res['seed_list'][0]}..{res['seed_list'][-1]}, median (min..max)"
    )
    print(
        f"plain: the shortest-route table (goal_table, {res['table_seconds']:.2f} s to learn), retable=None; "
        "congestion: the same runs with retable=CongestionLearner(plain, ...)"
    )
    print("paired ratio: congestion / plain on the same seed; collisions: plain / congestion; "
          "routes longer: share of (goal, cell) routes longer than shortest at the end\n")
    print_results(head, rows, targets(res), res["steps"], STEPS)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=STEPS, help=f"steps per run (default {STEPS})")
    ap.add_argument("--robots", type=int, nargs="+", default=list(ROBOTS),
                    help=f"robot counts (default {' '.join(map(str, ROBOTS))})")
    ap.add_argument("--seeds", type=int, default=SEEDS, help=f"seeds per count (default {SEEDS})")
    ap.add_argument("--first-seed", type=int, default=0,
                    help="first seed (default 0): seeds FIRST..FIRST+N-1, e.g. fresh ones to confirm a tuned setting")
    ap.add_argument("--alpha", type=float, nargs="+", default=[ALPHA],
                    help=f"extra cost of a cell with a robot waiting every step (default {ALPHA:g})")
    ap.add_argument("--period", type=int, nargs="+", default=[PERIOD],
                    help=f"steps between re-learnings (default {PERIOD})")
    ap.add_argument("--memory", type=float, nargs="+", default=[MEMORY],
                    help=f"share of the old waiting estimate kept at each re-learning (default {MEMORY:g})")
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.seeds < 1 or args.first_seed < 0 or min(args.robots) < 1 or min(args.period) < 1:
        ap.error("--steps, --seeds, --robots and --period must be positive, --first-seed at least 0")
    if min(args.alpha) < 0 or not all(0 <= m < 1 for m in args.memory):
        ap.error("--alpha must be >= 0 and --memory in [0, 1)")
    path = MAPS_DIR / MAP_NAME
    if not path.is_file():
        print(
            f"bench/congestion.py needs {path} (the ../shared/maps/ folder beside the repository); "
            "it is absent, skipping"
        )
        return 0
    settings = list(itertools.product(args.alpha, args.period, args.memory))
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    t0 = time.perf_counter()
    try:
        res: dict[str, Any] = run_all(sorted(set(args.robots)), seeds, args.steps, settings)
    except PlanError as exc:
        print(f"CORRECTNESS FAILURE: the trajectory breaks a rule: {exc}", file=sys.stderr)
        return 1
    res.update(map=MAP_NAME, steps=args.steps, seeds=args.seeds, seed_list=seeds, cpus=os.cpu_count(),
               seconds=time.perf_counter() - t0)
    res["summary"] = summarise(res)
    return finish(res, targets(res), print_table, args.json)


if __name__ == "__main__":
    sys.exit(main())
