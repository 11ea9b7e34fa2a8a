"""The assigners' cost at warehouse scale: 10,000 robots, 15,000 open tasks.

The instance is built from the 2024 Test Round's ``warehouse_large_5000``
files (``../shared/lorr/2024-test/warehouse.domain/``): its map, 10,000
robots on distinct free cells drawn with a seed, and the first 15,000 tasks
of its tasks file (``numTasksReveal`` 1.5 x 10,000), each task's first
errand and errand chain as ``fleet.envs.lorr.LoRRPool`` gives them. Each
assigner (``fleet.planners.assignment``) is timed on

- the first step: every robot free;
- a reassigning step of the 2024 rules: the robots that have not opened
  their task (half the fleet here) offered again, with the open tasks plus
  theirs;
- a plain step: the 5 % of robots that finished a task;

and its peak memory (``tracemalloc``) is taken over those calls. Targets:
at most 50 ms a step (the mean of the two later kinds) and at most 1 GB.
It needs ``../shared/lorr/2024-test/`` (without it it says so and exits 0).

    python bench/assign.py
    python bench/assign.py --robots 5000 --repeats 3 --json
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

# bench/ is on sys.path when a script in it runs
from _report import add_markdown, finish, print_columns, print_verdicts

from fleet.envs.lorr import read_problem
from fleet.planners.assignment import GreedyAssigner, MatchingAssigner

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT.parent / "shared" / "lorr" / "2024-test" / "warehouse.domain" / "warehouse_large_5000.json"
STEP_MS, PEAK_GB = 50.0, 1.0


def instance(robots: int, seed: int):
    p = read_problem(PROBLEM)
    w = p.warehouse
    rng = np.random.default_rng(seed)
    robot_rc = w.cells[rng.choice(w.n_cells, robots, replace=False)].astype(np.int64)
    tasks = int(1.5 * robots)
    lines = np.arange(tasks) % p.n_tasks
    rc = w.cells[p.tasks].astype(np.int64)
    first = rc[p.errands[lines]]
    steps = np.abs(np.diff(rc, axis=0)).sum(axis=1)
    csum = np.concatenate(([0], np.cumsum(steps)))
    chain = csum[p.errands[lines + 1] - 1] - csum[p.errands[lines]]
    return robot_rc, first, chain


def timed(assigner, robot_rc, task_rc, chain, repeats: int) -> tuple[float, int]:
    """Median ms of ``repeats`` calls, and the pairs the last one took."""
    took, pairs = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        pairs = assigner.pairs(robot_rc, task_rc, chain)
        took.append(1000 * (time.perf_counter() - t0))
    return statistics.median(took), len(pairs)


def run(robots: int, repeats: int, seed: int) -> dict:
    robot_rc, task_rc, chain = instance(robots, seed)
    rng = np.random.default_rng(seed + 1)
    half = rng.choice(robots, robots // 2, replace=False)  # not yet at their first errand: offered again
    few = rng.choice(robots, max(1, robots // 20), replace=False)  # finished a task this step
    out = {}
    for assigner in (GreedyAssigner(), MatchingAssigner()):
        tracemalloc.start()
        first_ms, first_pairs = timed(assigner, robot_rc, task_rc, chain, 1)
        re_ms, _ = timed(assigner, robot_rc[half], task_rc, chain, repeats)
        step_ms, _ = timed(assigner, robot_rc[few], task_rc, chain, repeats)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        out[assigner.name] = {"first_ms": first_ms, "first_pairs": first_pairs, "reassign_ms": re_ms,
                              "step_ms": step_ms, "mean_step_ms": (re_ms + step_ms) / 2, "peak_gb": peak / 2**30}
    return {"robots": robots, "tasks": len(task_rc), "assigners": out}


def targets(res: dict) -> list[tuple[str, bool, str]]:
    out = []
    for name, a in res["assigners"].items():
        out.append((f"{name}: <= {STEP_MS:g} ms a step", a["mean_step_ms"] <= STEP_MS,
                    f"{a['mean_step_ms']:.1f} ms (reassigning {a['reassign_ms']:.1f}, plain {a['step_ms']:.1f})"))
        out.append((f"{name}: <= {PEAK_GB:g} GB", a["peak_gb"] <= PEAK_GB, f"{a['peak_gb']:.3f} GB peak"))
    return out


def print_table(res: dict) -> None:
    print(f"{res['robots']} robots, {res['tasks']} open tasks on warehouse_large (2024 Test Round files)")
    rows = [[name, f"{a['first_ms']:.0f} ({a['first_pairs']} pairs)", f"{a['reassign_ms']:.1f}",
             f"{a['step_ms']:.1f}", f"{a['peak_gb']:.3f}"] for name, a in res["assigners"].items()]
    print_columns(["assigner", "first step ms (pairs)", "reassigning step ms", "plain step ms", "peak GB"], rows)
    print()
    print_verdicts([(t["target"], t["met"], t["figure"]) for t in res["targets"]])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    add_markdown(ap)
    args = ap.parse_args()
    if not PROBLEM.exists():
        print(f"bench/assign.py needs {PROBLEM} (the shared LoRR problems beside the repository); skipping")
        return 0
    res = run(args.robots, args.repeats, args.seed)
    return finish(res, targets(res), print_table, args.json, args.markdown)


if __name__ == "__main__":
    sys.exit(main())
