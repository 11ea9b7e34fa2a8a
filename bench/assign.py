"""The task assignment's cost at warehouse scale: 10,000 robots, 15,000 open tasks.

The instance is built from the 2024 Test Round's ``warehouse_large_5000``
files (``../shared/lorr/2024-test/warehouse.domain/``): its map, its tasks
file, 10,000 robots on distinct free cells drawn with a seed and
``numTasksReveal`` 1.5, so 15,000 tasks are open at every step. The pool
(``fleet.envs.lorr.LoRRPool``, with the 2024 rules: a task may change robots
until its first errand is reached) and each assigner
(``fleet.planners.assignment``) are timed on what a run asks of them:

- the first step: every robot free, 15,000 tasks open;
- then ``--steps`` steps in which half the fleet has opened its task, and
  ``--finish`` of the robots (2 % by default, about what the best 2024
  entries finish a step at this scale) finish theirs: their tasks are
  replaced by new ones and every robot is offered to ``dispatch`` again, as
  the 2024 rules allow; the pool offers the ones a new task might suit.

Costs are Manhattan (``--costs manhattan``) or the shared route table's
(``--costs table``: ``RouteCosts`` over a turn-model ``RouteTable``, whose
rows learned for the costs are timed apart: the scheduler would learn them
for the robots sent there anyway). Peak memory (``tracemalloc``) is over the
steps. Targets: at most 50 ms a step (the mean of the later steps) and at
most 1 GB. It needs ``../shared/lorr/2024-test/`` (without it it says so
and exits 0).

    python bench/assign.py
    python bench/assign.py --robots 5000 --steps 10 --costs manhattan table --json
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

# bench/ is on sys.path when a script in it runs
from _report import add_markdown, finish, print_columns, print_verdicts

from fleet.envs.lorr import LoRRPool, read_problem
from fleet.planners.assignment import RouteCosts, make_assigner
from fleet.planners.routes import RouteTable

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT.parent / "shared" / "lorr" / "2024-test" / "warehouse.domain" / "warehouse_large_5000.json"
STEP_MS, PEAK_GB = 50.0, 1.0


def instance(robots: int, seed: int):
    """The 2024 warehouse problem with ``robots`` robots on distinct cells drawn with ``seed``."""
    p = read_problem(PROBLEM)
    rng = np.random.default_rng(seed)
    starts = rng.choice(p.warehouse.n_cells, robots, replace=False).astype(np.int32)
    return dataclasses.replace(p, starts=starts, team_size=robots)


def run_one(problem, assign: str, costs_kind: str, steps: int, finish_share: float, seed: int) -> dict:
    w, n = problem.warehouse, problem.team_size
    costs = RouteCosts(RouteTable(w, memory="4G", motion="turn")) if costs_kind == "table" else None
    pool = LoRRPool(problem, make_assigner(assign, costs), reassign=True,
                    costs=costs)
    rng = np.random.default_rng(seed)
    pool.reset(w, n, rng)
    cells = problem.starts.astype(np.int64).copy()
    robots = list(range(n))
    t0 = time.perf_counter()
    pool.dispatch(robots, cells.tolist(), rng)
    first_ms = 1000 * (time.perf_counter() - t0)
    first_pairs = int((pool.task_of >= 0).sum())
    # half the fleet reaches its first errand: those tasks are opened, for good
    opened = rng.choice(np.flatnonzero(pool.task_of >= 0), n // 2, replace=False)
    for r in opened.tolist():
        cells[r] = pool._errand_cell(r)
        pool.assign(r, int(cells[r]), rng)
    learn0 = costs.stats["learn_seconds"] if costs else 0.0
    took, learned = [], []
    tracemalloc.start()
    for step in range(1, steps + 1):
        pool.tick(step, rng)
        busy = np.flatnonzero((pool.task_of >= 0) & (pool.errand > 0))
        done = rng.choice(busy, min(len(busy), max(1, int(finish_share * n))), replace=False)
        for r in done.tolist():  # the last errand reached: finished, a new task revealed
            cells[r] = pool._errand_cell(r)
            pool.assign(r, int(cells[r]), rng)
        before = costs.stats["learn_seconds"] if costs else 0.0
        t0 = time.perf_counter()
        pool.dispatch(robots, cells.tolist(), rng)
        took.append(1000 * (time.perf_counter() - t0))
        learned.append(1000 * ((costs.stats["learn_seconds"] if costs else 0.0) - before))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rest = [a - b for a, b in zip(took, learned, strict=True)]
    return {"first_ms": first_ms, "first_pairs": first_pairs, "step_ms": statistics.mean(took),
            "step_median_ms": statistics.median(took), "step_max_ms": max(took),
            "learn_ms": statistics.mean(learned), "assign_ms": statistics.mean(rest),
            "first_learn_ms": 1000 * learn0, "peak_gb": peak / 2**30}


def run(robots: int, steps: int, finish_share: float, seed: int, assigners: list[str], costs: list[str]) -> dict:
    problem = instance(robots, seed)
    out = {}
    for kind in costs:
        for name in assigners:
            print(f"{name}, {kind} costs ...", file=sys.stderr, flush=True)
            out[f"{name}/{kind}"] = run_one(problem, name, kind, steps, finish_share, seed)
    return {"robots": robots, "tasks": int(1.5 * robots), "steps": steps, "finish": finish_share, "runs": out}


def targets(res: dict) -> list[tuple[str, bool, str]]:
    out = []
    for name, a in res["runs"].items():
        out.append((f"{name}: <= {STEP_MS:g} ms a step", a["step_ms"] <= STEP_MS,
                    f"{a['step_ms']:.1f} ms mean (median {a['step_median_ms']:.1f}, longest {a['step_max_ms']:.0f}; "
                    f"learning rows {a['learn_ms']:.1f} of it)"))
        out.append((f"{name}: <= {PEAK_GB:g} GB", a["peak_gb"] <= PEAK_GB, f"{a['peak_gb']:.3f} GB peak"))
    return out


def print_table(res: dict) -> None:
    print(f"{res['robots']} robots, {res['tasks']} open tasks on warehouse_large (2024 Test Round files), "
          f"{res['steps']} steps with {res['finish']:.0%} of the robots finishing a task each")
    rows = [[name, f"{a['first_ms']:.0f} ({a['first_pairs']} pairs)", f"{a['step_ms']:.1f}",
             f"{a['step_median_ms']:.1f}", f"{a['step_max_ms']:.0f}", f"{a['learn_ms']:.1f}", f"{a['assign_ms']:.1f}",
             f"{a['peak_gb']:.3f}"] for name, a in res["runs"].items()]
    print_columns(["assigner/costs", "first step ms (pairs)", "step ms mean", "median", "longest",
                   "of which learning rows", "the rest", "peak GB"], rows)
    print()
    print_verdicts([(t["target"], t["met"], t["figure"]) for t in res["targets"]])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=10_000)
    ap.add_argument("--steps", type=int, default=20, help="steps timed after the first (default 20)")
    ap.add_argument("--finish", type=float, default=0.02, help="share of robots finishing a task a step")
    ap.add_argument("--assign", nargs="+", default=["greedy", "matching"], choices=("greedy", "matching"))
    ap.add_argument("--costs", nargs="+", default=["manhattan", "table"], choices=("manhattan", "table"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    add_markdown(ap)
    args = ap.parse_args()
    if not PROBLEM.exists():
        print(f"bench/assign.py needs {PROBLEM} (the shared LoRR problems beside the repository); skipping")
        return 0
    res = run(args.robots, args.steps, args.finish, args.seed, args.assign, args.costs)
    return finish(res, targets(res), print_table, args.json, args.markdown)


if __name__ == "__main__":
    sys.exit(main())
