"""Benchmark: the lifelong scheduler at warehouse scale, 1,000 to 8,000 robots.

What it measures: the scheduler's time per step, throughput against the
free-flow bound, collisions and stalls, on real warehouse maps, through the
product's own loop, each run in a child process of its own:

    fleet.sim.simulate(w, robots, 1000, seed=0, tasks="endpoints", starts="random",
                       table=RouteTable(w), record=None)

Runs:

- ``warehouse-20-40-10-2-1.map`` (123 x 321, 22,599 passable cells, 10,356
  endpoints), 1,000 and 3,000 robots;
- the League of Robot Runners 2023 ``warehouse_large.map`` (140 x 500, 38,586
  passable cells, 25,602 task locations), 8,000 robots.

Figures per run:

- ms/step: the loop's planner time per step (``SimResult.ms_per_step``: the
  observation adapter and ``LifelongScheduler.step``), mean and max over the
  steps; the route table learns each goal's routes the first time a robot is
  sent there, inside that time (at step 0 every robot's goal is new, so step
  0 is the max); "without learning" subtracts the table's learning seconds
  (``RouteTable.stats["seconds"]``) from the mean;
- throughput (tasks finished per step) and its share of the free-flow bound
  (``fleet.sim.free_flow``: robots / the mean BFS distance between
  endpoints, from 512 sampled endpoints);
- collisions (the env's) and stalls (a deadlock break: more than half the
  fleet without progress for 20 steps); ``simulate`` checks every step with
  its streaming validator (no code shared with the scheduler): a broken
  trajectory is a correctness failure, printed, exit 1;
- numba: the kernels' compile time on a cold cache (``NUMBA_CACHE_DIR`` set to
  an empty folder, in a child process: import and the first steps of a small
  run) and the same with the cache filled.

Targets (on this 2-core machine, shared: compare the min..max of repeated
runs): at 1,000 robots at most 100 ms per step and at least 70 % of the
free-flow bound; at 3,000 robots at most 400 ms per step; at 8,000 robots on
``warehouse_large`` at most 1 s per step (the mean; the max is printed
beside it); zero collisions and no stall in every run. A missed target
prints MISSED with its figure; the script still exits 0. A run that does not
finish within ``--timeout`` seconds is stopped and counts as missed.

``--profile N`` adds, per run, N steps of the scheduler alone
(``LifelongScheduler.step`` fed by ``fleet.envs.tasks.EndpointTasks``, no env):
its time per step without the route table's learning, mean and max, and
where it goes (``LifelongScheduler.seconds``: routes, planning, pibt,
bookkeeping), with the searches per step.

Needs ``../shared/maps/`` and ``../shared/lorr/`` beside the repository; a
run whose map is absent is skipped with a message.

Run from the repository root::

    python bench/scale.py                          # 3 runs x 1000 steps (about 20 minutes)
    python bench/scale.py --runs w20-1000 --steps 200   # a quick run
    python bench/scale.py --profile 200 --json     # with the scheduler-only profile, as one JSON object
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from _report import finish, print_results  # bench/ is on sys.path when a script in it runs

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
W20 = SHARED / "maps" / "warehouse-20-40-10-2-1.map"
LORR = SHARED / "lorr" / "2023" / "maps" / "warehouse_large.map"
STEPS = 1000
TIMEOUT = 3600.0  # seconds per run
FIRST_ROBOTS, FIRST_S, PEAK_GB = 1000, 30.0, 4.0  # at 1,000 robots: first step within 30 s, at most 4 GB
#: name -> (map, robots, ms/step target, free-flow share target or None)
RUNS = {
    "w20-1000": (W20, 1000, 100.0, 0.70),
    "w20-3000": (W20, 3000, 400.0, None),
    "lorr-8000": (LORR, 8000, 1000.0, None),
}

_COMPILE = """
import sys, time
t0 = time.perf_counter()
import numpy as np
from fleet.envs.maps import load_map
from fleet.planners.lifelong import LifelongScheduler
from fleet.planners.routes import RouteTable
t1 = time.perf_counter()
w = load_map("seed")
s = LifelongScheduler(w, RouteTable(w), seed=0)
cells = np.array([w.cell_id((5, 0)), w.cell_id((5, 10)), w.cell_id((1, 1))])
goals = np.array([w.cell_id((5, 9)), w.cell_id((5, 1)), w.cell_id((7, 9))])
for _ in range(3):
    cells = s.step(cells, goals, busy=[0, 0, 1])
print(t1 - t0, time.perf_counter() - t1)
"""


def log(msg: str) -> None:
    """Progress on stderr, so that ``--json`` output stays one object."""
    print(msg, file=sys.stderr, flush=True)


# ------------------------------------------------------------------ runs
def _run(name: str, steps: int, seed: int, profile: int, out) -> None:
    """One run in a child process: its figures (or its error) into ``out``."""
    try:
        import resource

        import numpy as np

        from fleet.config import RunConfig
        from fleet.envs.maps import read_map
        from fleet.planners.routes import RouteTable
        from fleet.sim import free_flow, simulate

        path, robots, _, _ = RUNS[name]
        t0 = time.perf_counter()
        w = read_map(path)
        table = RouteTable(w)
        first: list[float] = []

        def progress(step: int, total: int) -> None:
            if step == 1:
                first.append(time.perf_counter() - t0)

        r = simulate(RunConfig(map=w, robots=robots, steps=steps, seed=seed, tasks="endpoints", starts="random",
                               record=None), table=table, progress=progress)
        wall = time.perf_counter() - t0
        peak_gb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9
        learned = table.stats["seconds"]
        free = free_flow(w, robots)
        res = {
            "name": name, "map": path.name, "robots": robots, "steps": r.steps, "seed": seed,
            "ms_per_step": r.ms_per_step, "ms_per_step_max": r.metrics["ms_per_step_max"],
            "ms_per_step_without_learning": r.ms_per_step - 1000.0 * learned / max(r.steps, 1),
            "learning_seconds": learned, "goals_learned": table.stats["learned"],
            "throughput": r.throughput, "free_flow": free, "share_of_free_flow": r.throughput / free,
            "collisions": r.collisions, "stalled": r.stalled, "deadlocks_broken": r.deadlocks_broken,
            "wall_seconds": wall, "stats": r.stats, "first_step_seconds": first[0], "peak_gb": peak_gb,
        }
        if profile:
            res["profile"] = _profile(w, robots, profile, seed, np)
        out.put(res)
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which decides
        out.put({"name": name, "error": f"{type(exc).__name__}: {exc}"})


def _profile(w, robots: int, steps: int, seed: int, np) -> dict[str, Any]:
    """The scheduler alone for ``steps`` steps: per-step time without the route
    table's learning, and its split."""
    from fleet.envs.tasks import EndpointTasks
    from fleet.planners.lifelong import LifelongScheduler
    from fleet.planners.routes import RouteTable

    rng = np.random.default_rng(seed)
    table = RouteTable(w)
    tasks = EndpointTasks()
    tasks.reset(w, robots, rng)
    cells = rng.permutation(w.largest_component())[:robots]
    goals = np.array([tasks.assign(i, int(c), rng)[0] for i, c in enumerate(cells)])
    s = LifelongScheduler(w, table, seed=seed)
    per = []
    for _ in range(steps):
        learned = table.stats["seconds"]
        t0 = time.perf_counter()
        cells = s.step(cells, goals)
        per.append(time.perf_counter() - t0 - (table.stats["seconds"] - learned))
        if np.unique(cells).size != robots:
            raise RuntimeError("two robots in one cell")  # PIBT's guarantee, checked
        for i in np.flatnonzero(cells == goals).tolist():
            goals[i] = tasks.assign(i, int(cells[i]), rng)[0]
    per = 1000.0 * np.array(per)
    learned = table.stats["seconds"]
    split = dict(s.seconds)
    split["routes"] -= learned
    return {
        "steps": steps, "ms_per_step": float(per.mean()), "ms_per_step_max": float(per.max()),
        "ms_step_0": float(per[0]), "ms_per_step_max_after_0": float(per[1:].max()) if steps > 1 else 0.0,
        "split_ms_per_step": {k: 1000.0 * v / steps for k, v in split.items()},
        "searches_per_step": s.stats["robot_replans"] / steps, "bumped_per_step": s.stats["bumped"] / steps,
        "expansions_per_search": s.stats["expansions"] / max(1, s.stats["robot_replans"]),
    }


def run_one(name: str, steps: int, seed: int, profile: int, timeout: float) -> dict[str, Any]:
    """``_run`` in a fresh process, stopped after ``timeout`` seconds."""
    ctx = multiprocessing.get_context("spawn")
    out = ctx.Queue()
    p = ctx.Process(target=_run, args=(name, steps, seed, profile, out))
    t0 = time.perf_counter()
    p.start()
    res = None
    while res is None and time.perf_counter() - t0 < timeout:
        try:
            res = out.get(timeout=5.0)
        except Exception:  # noqa: BLE001 - queue.Empty: still running
            if not p.is_alive():
                break
    if res is None:
        p.kill()
        res = {"name": name, "error": f"timed out after {timeout:.0f} s" if p.exitcode is None or p.exitcode < 0
               else f"the run's process died (exit {p.exitcode})"}
    p.join()
    return res


def compile_times() -> dict[str, float]:
    """Import and first-steps seconds of the kernels, cold (empty numba cache) and warm."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(ROOT)}
        for kind in ("cold", "warm"):
            run = subprocess.run([sys.executable, "-c", _COMPILE], cwd=ROOT, env=env, capture_output=True, text=True,
                                 timeout=900, check=True)
            imported, first = (float(x) for x in run.stdout.split())
            out[f"{kind}_import_s"], out[f"{kind}_first_steps_s"] = imported, first
    return out


# ------------------------------------------------------------------ report
def targets(res: dict[str, Any]) -> list[tuple[str, bool, str]]:
    out = []
    for r in res["runs"]:
        name = r["name"]
        _, robots, ms_goal, share_goal = RUNS[name]
        if "error" in r:
            out.append((f"{name}: the run finishes", False, r["error"]))
            continue
        out.append((f"{name}: <= {ms_goal:g} ms/step (mean)", r["ms_per_step"] <= ms_goal,
                    f"{r['ms_per_step']:.1f} ms (max {r['ms_per_step_max']:.0f} ms, "
                    f"{r['ms_per_step_without_learning']:.1f} ms without learning)"))
        if robots == FIRST_ROBOTS:
            out.append((f"{name}: first step within {FIRST_S:g} s of the start", r["first_step_seconds"] <= FIRST_S,
                        f"{r['first_step_seconds']:.1f} s (map, route table, env, first plans)"))
            out.append((f"{name}: peak memory <= {PEAK_GB:g} GB", r["peak_gb"] <= PEAK_GB, f"{r['peak_gb']:.2f} GB"))
        if share_goal is not None:
            out.append((f"{name}: >= {share_goal:.0%} of free flow", r["share_of_free_flow"] >= share_goal,
                        f"{r['share_of_free_flow']:.1%} ({r['throughput']:.2f} of {r['free_flow']:.2f} tasks/step)"))
        out.append((f"{name}: zero collisions, no stall", r["collisions"] == 0 and not r["stalled"],
                    f"{r['collisions']} collisions, {r['deadlocks_broken']} deadlock breaks"))
    return out


def print_table(res: dict[str, Any]) -> None:
    head = ("run", "map", "robots", "steps", "ms/step", "max ms", "w/o learning", "learning s", "tasks/step",
            "free flow", "share", "collisions", "deadlocks", "searches", "wall s")
    rows = []
    for r in res["runs"]:
        if "error" in r:
            rows.append((r["name"], "", "", "", r["error"], *[""] * 10))
            continue
        rows.append((r["name"], r["map"], str(r["robots"]), str(r["steps"]), f"{r['ms_per_step']:.1f}",
                     f"{r['ms_per_step_max']:.0f}", f"{r['ms_per_step_without_learning']:.1f}",
                     f"{r['learning_seconds']:.1f}", f"{r['throughput']:.2f}", f"{r['free_flow']:.2f}",
                     f"{r['share_of_free_flow']:.0%}", str(r["collisions"]), str(r["deadlocks_broken"]),
                     str(r["stats"]["robot_replans"]), f"{r['wall_seconds']:.0f}"))
    print(f"lifelong scheduler at scale: tasks='endpoints', starts='random', seed {res['seed']}, "
          f"one child process per run on {res['cpus']} CPUs")
    print("ms/step: the loop's planner time (adapter + LifelongScheduler.step), route learning included; "
          "w/o learning: minus RouteTable.stats['seconds']")
    c = res.get("compile")
    if c:
        print(f"numba: cold cache {c['cold_import_s']:.1f} s import + {c['cold_first_steps_s']:.1f} s first steps "
              f"(compiling); warm {c['warm_import_s']:.1f} s + {c['warm_first_steps_s']:.2f} s")
    for r in res["runs"]:
        p = r.get("profile")
        if p:
            split = ", ".join(f"{k} {v:.1f}" for k, v in p["split_ms_per_step"].items())
            print(f"profile {r['name']} ({p['steps']} steps, scheduler alone, no learning): "
                  f"{p['ms_per_step']:.1f} ms/step, max {p['ms_per_step_max']:.0f} (step 0 {p['ms_step_0']:.0f}, "
                  f"after it {p['ms_per_step_max_after_0']:.0f}); ms/step: {split}; "
                  f"{p['searches_per_step']:.0f} searches/step ({p['bumped_per_step']:.0f} bumped), "
                  f"{p['expansions_per_search']:.0f} expansions/search")
    print()
    print_results(head, rows, targets(res), res["steps"], STEPS)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", nargs="+", choices=list(RUNS), default=list(RUNS), help="runs (default all)")
    ap.add_argument("--steps", type=int, default=STEPS, help=f"steps per run (default {STEPS})")
    ap.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    ap.add_argument("--timeout", type=float, default=TIMEOUT, help=f"seconds per run (default {TIMEOUT:g})")
    ap.add_argument("--profile", type=int, default=0, metavar="N", help="also N steps of the scheduler alone")
    ap.add_argument("--no-compile", action="store_true", help="skip the compile-time measurement")
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.profile < 0 or args.timeout <= 0:
        ap.error("--steps and --timeout must be positive, --profile >= 0")
    todo = []
    for name in args.runs:
        path = RUNS[name][0]
        if path.is_file():
            todo.append(name)
        else:
            print(f"bench/scale.py: {path} is absent (the shared maps live in ../shared/ beside the repository); "
                  f"skipping {name}")
    if not todo:
        return 0
    sys.path.insert(0, str(ROOT))
    res: dict[str, Any] = {"steps": args.steps, "seed": args.seed, "cpus": os.cpu_count(), "runs": []}
    if not args.no_compile:
        res["compile"] = compile_times()
        log(f"compile: {res['compile']}")
    for name in todo:
        log(f"{name}: running ({args.steps} steps, timeout {args.timeout:.0f} s)")
        r = run_one(name, args.steps, args.seed, args.profile, args.timeout)
        if "error" in r and r["error"].startswith("PlanError"):
            print(f"CORRECTNESS FAILURE: {name}: the trajectory breaks a rule: {r['error']}", file=sys.stderr)
            return 1
        log(f"{name}: {r}")
        res["runs"].append(r)
    return finish(res, targets(res), print_table, args.json)


if __name__ == "__main__":
    sys.exit(main())
