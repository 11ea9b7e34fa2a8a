"""Benchmark: the League of Robot Runners problems, lifelong, at scale, and beside the Start-Kit.

(The 2024 edition, whose planner assigns the tasks, has a benchmark of its own beside the 2024
Start-Kit, which also checks every output: ``bench/lorr2024.py``.)

What it measures, by default: each problem of ``../shared/lorr/2023/`` named
below is run as ``fleet simulate --problem FILE.json --steps 1000 --record
none --json`` does it (``fleet.sim.simulate`` with the problem's map, starts
and round-robin tasks, ``fleet.envs.lorr.LoRRTasks``; ``--motion grid`` (the
default here) or ``turn``, the competition's turning robots), each run in a
child process of its own so that its peak memory (``ru_maxrss``) is its own.
Figures per run: tasks finished per step, the scheduler's time per step
(mean, and the longest step: the competition's limit is 1 s per step),
collisions (from the env), deadlock breaks (the scheduler's "more than half
the fleet without progress for 20 steps"), the time to the first step and
the peak memory. Every trajectory is checked step by step by
``fleet.planners.validate`` (no code shared with the scheduler) inside the run; a
broken one fails the run, and the script exits 1.

Targets (the issues'): ``warehouse_large`` with 2,000, 4,000 and 8,000 robots
and ``sortation_large`` with 2,000 and 8,000 (and, turning, ``warehouse_small``
100, 400 and 800), 1000 steps each: at most 1 s per step at 8,000 robots (the
competition's own limit per step, here on 2 cores; checked on the mean and
reported beside the longest step), zero collisions, no stall; tasks finished
per step reported for each.

``--start-kit [PROBLEM]`` instead runs a 2026 problem (default
``fulfill-example_2500``) for ``--ticks`` execution ticks (default 1500) with
the Start-Kit's default planner (its ``lifelong -i P -o OUT -s TICKS -c 2``;
C++, built outside the project, see ``BUILD`` below; the script says how and
runs fleet alone where it is not built) and then with fleet, the Start-Kit
run's own delays replayed (its ``delayIntervals``, as scripted delays), and
prints tasks finished by each, fleet's planning calls (the Start-Kit's limit
per call is its ``planCommTimeLimit``, 1 s), errors and collisions. fleet's
output file (``--lorr-output``) is checked by ``fleet.logs.lorr_output.check_output``,
which replays it by the Start-Kit's rules (free cells, no two robots on one
cell, events on their errand cells, delayed ticks waits). Target: at least
1.25 times the Start-Kit's tasks, zero errors, every call inside 1 s.

The peers are found only through environment variables, each built by a
script of ``bench/peers/`` from a source folder you fetch yourself (see
``bench/README.md``): ``FLEET_STARTKIT`` the 2026 Start-Kit's ``lifelong``
(``bench/peers/build_startkit.sh``), ``FLEET_STARTKIT2023`` the 2023 one,
patched to replay outputs (``bench/peers/build_startkit2023.sh``). Where one
is unset the script says so, names the variable and runs fleet alone.
``--markdown FILE.md`` writes the result table as Markdown too.

``--jobs 2`` runs two problems at a time (each run is single-threaded, so two
share this 2-core machine about fairly, but memory bandwidth is shared: the
default is 1). A run is stopped after ``--timeout`` seconds (default 3600).

Needs ``../shared/lorr/`` beside the repository (without it the script says
so and exits 0).

Run from the repository root::

    python bench/lorr.py                                   # the five grid runs of issue 10 (about 30-60 minutes)
    python bench/lorr.py --motion turn --problems warehouse_small_100 warehouse_small_400 warehouse_small_800 \\
        warehouse_large_2000 warehouse_large_8000 sortation_large_2000 sortation_large_8000 --jobs 2
    python bench/lorr.py --start-kit                       # fulfill-example_2500, 1500 ticks (about 5 minutes)
    python bench/lorr.py --problems warehouse_small_200 --steps 200   # a quick one
    FLEET_STARTKIT2023=SK23/build/lifelong python bench/lorr.py --motion turn --replay \\
        --problems warehouse_small_50 --steps 100                  # the 2023 Start-Kit replays fleet's output
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

# bench/ is on sys.path when a script in it runs
from _report import add_markdown, finish, missing_peer, peer, print_columns, print_verdicts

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
import numpy as np
from fleet.config import RunConfig
from fleet.envs.lorr import read_problem
from fleet.sim import simulate
from fleet.planners.bfs import lone_tasks
problem = read_problem(sys.argv[1])
steps, motion, budget = int(sys.argv[2]), sys.argv[3], float(sys.argv[6]) if sys.argv[6] else None
first = []
def progress(step, total):
    if step == 1:
        first.append(time.perf_counter() - t0)
r = simulate(RunConfig(problem=sys.argv[1], steps=steps, motion=motion, route_memory=sys.argv[4] or None,
                       lorr_output=sys.argv[5] or None, step_budget=budget), progress=progress)
bound = None
if motion == "turn" and problem.strategy in ("roundrobin", "roundrobin-fixed"):  # everybody starts facing east
    bound = int(lone_tasks(problem.warehouse, problem.starts, np.ones(problem.team_size, dtype=np.int64),
                           problem.tasks, steps, wrap=problem.strategy == "roundrobin").sum())
print(json.dumps({"robots": r.robots, "steps": r.steps, "tasks": r.tasks_completed, "throughput": r.throughput,
                  "ms_per_step": r.ms_per_step, "ms_per_step_max": r.metrics["ms_per_step_max"],
                  "ms_per_step_p99": r.metrics["ms_per_step_p99"], "budget": r.metrics.get("step_budget"),
                  "collisions": r.collisions, "deadlocks": r.deadlocks_broken, "first_step_s": first[0],
                  "wall_s": time.perf_counter() - t0, "stats": r.stats, "lone_bound": bound,
                  "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9}))
"""


def problem_path(name: str) -> Path:
    """A problem's JSON file: a path as given, else the stem of one in ``../shared/lorr/2023/``."""
    p = Path(name)
    return p if p.suffix == ".json" else LORR / f"{name}.json"


def read_best_known(tsv: Path) -> dict[str, dict]:
    """``best-known.tsv`` (comment lines ``#``, a header, tab-separated
    rows): each instance's row, its problem file found as
    ``<domain>.domain/<instance>.json`` beside the file."""
    lines = [ln for ln in tsv.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    header = lines[0].split("\t")
    out = {}
    for n, ln in enumerate(lines[1:], start=2):
        row = dict(zip(header, ln.split("\t"), strict=False))
        try:
            row["best"] = int(row["best_tasks_finished"])
        except (KeyError, ValueError):
            raise SystemExit(f"{tsv}: row {n} ({ln!r}): best_tasks_finished must be a whole number") from None
        row["path"] = tsv.parent / f"{row.get('domain', '')}.domain" / f"{row['instance']}.json"
        out[row["instance"]] = row
    return out


def run(name: str, steps: int, timeout: float, motion: str = "grid", memory: str = "", replay: bool = False,
        budget: float | None = None) -> dict:
    """One problem in a child process; its figures, or its error; with
    ``replay``, fleet's output replayed by the 2023 Start-Kit too."""
    path = problem_path(name)
    name = path.stem
    out = Path(tempfile.mkdtemp(prefix="fleet-lorr-")) / f"{name}.json" if replay else None
    try:
        done = subprocess.run([sys.executable, "-c", _RUN, str(path), str(steps), motion, memory, str(out or ""),
                               "" if budget is None else str(budget)],
                              cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"name": name, "error": f"stopped after {timeout:g} s"}
    if done.returncode != 0:
        return {"name": name, "error": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "failed"}
    res = {"name": name, **json.loads(done.stdout.strip().splitlines()[-1])}
    if out is not None:
        res["output_check"] = output_check(path, out)
        res["replay"] = replay_2023(path, out, steps, timeout)
    return res


REPLAY_2023 = "FLEET_STARTKIT2023"  # the variable naming the 2023 Start-Kit's lifelong binary, built for replays


def replay_2023(problem: Path, out: Path, steps: int, timeout: float) -> dict:
    """fleet's output of a 2023 problem re-simulated by the 2023 Start-Kit
    (``lifelong -i P -o OUT --evaluationMode true``): the fields that differ.

    The Start-Kit v1.1.5's evaluation mode checks nothing as shipped: its
    ``DummyPlanner`` reads the key "Planner Paths" (the output has
    "plannerPaths") and its ``plan(int)`` does not override the simulator's
    ``plan(int, std::vector<Action>&)``, so the kit's own A* runs instead
    and nothing is written. Built with those two fixed (the override, the
    key) and an ``--evaluationOutput`` option that saves the replay with the
    kit's own ``saveResults`` (``bench/peers/startkit2023.patch``, applied by
    ``bench/peers/build_startkit2023.sh``), it replays the file's plannerPaths
    through the kit's unchanged simulator (point ``FLEET_STARTKIT2023`` at
    that binary)."""
    binary = peer(REPLAY_2023)
    if binary is None:
        return {"skipped": missing_peer(REPLAY_2023, "the 2023 Start-Kit built for replays "
                                        "(bench/peers/build_startkit2023.sh)")}
    again = out.with_name(out.stem + ".replayed.json")
    try:
        subprocess.run([str(binary), "-i", str(problem), "-o", str(out), "--evaluationMode", "true",
                        "--simulationTime", str(steps), "--evaluationOutput", str(again)], capture_output=True,
                       timeout=timeout, cwd=binary.parent)
    except subprocess.TimeoutExpired:
        return {"error": f"stopped after {timeout:g} s"}
    if not again.exists():
        return {"error": "the replay wrote nothing"}
    a, b = json.loads(again.read_text()), json.loads(out.read_text())
    differ = [k for k in a if k != "plannerTimes" and a.get(k) != b.get(k)]
    return {"differ": differ, "AllValid": a.get("AllValid"), "numTaskFinished": a.get("numTaskFinished"),
            "fleet_numTaskFinished": b.get("numTaskFinished")}


# ------------------------------------------------- 2026, beside the Start-Kit
LORR26 = ROOT.parent / "shared" / "lorr" / "2026"
START_KIT = "FLEET_STARTKIT"  # the variable naming the 2026 Start-Kit's lifelong binary
RATIO = 1.25  # the target: fleet finishes at least 1.25 times the Start-Kit's tasks
CALL_LIMIT_MS = 1000.0  # the Start-Kit's planCommTimeLimit (its default)
BUILD = """{missing}
The Start-Kit (github.com/MAPF-Competition/Start-Kit, tag v3.1.0, MIT) builds outside the project, from a
source folder of your choosing (SK below; a clone, or `git archive v3.1.0` of one):
    bash bench/peers/build_startkit.sh SK
    export FLEET_STARTKIT=SK/build/lifelong"""

_RUN26 = """
import json, resource, sys, time
t0 = time.perf_counter()
from fleet.envs.faults import FaultModel
from fleet.config import RunConfig
from fleet.envs.lorr import read_problem
from fleet.setup import prepare
from fleet.sim import simulate
problem = read_problem(sys.argv[1])
ticks, out, sk = int(sys.argv[2]), sys.argv[3], sys.argv[4]
if sk:  # the Start-Kit's very delays: [start, end) ticks from 0, fleet's ticks count from 1
    intervals = json.load(open(sk))["delayIntervals"]
    faults = FaultModel(delays=tuple((i, s + 1, e - s) for i, iv in enumerate(intervals) for s, e in iv))
else:
    faults = problem.fault_model()
config = RunConfig(problem=sys.argv[1], ticks=ticks, lorr_output=out, route_memory=sys.argv[5] or None)
r = simulate(setup=prepare(config).replace(faults=faults))
o = json.load(open(out))
times = [1000 * x for x in o["plannerTimes"]]
print(json.dumps({"tasks": o["numTaskFinished"], "errors": o["numPlannerErrors"], "calls": len(times),
                  "call_ms_mean": sum(times) / len(times), "call_ms_max": max(times),
                  "calls_over_limit": sum(t > 1000 for t in times), "collisions": r.collisions,
                  "deadlocks": r.deadlocks_broken, "delays": r.metrics["faults"]["delays"],
                  "wall_s": time.perf_counter() - t0,
                  "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9}))
"""


def start_kit(binary: Path, problem: Path, ticks: int, out: Path, timeout: float) -> dict:
    """The Start-Kit's default planner (its ``lifelong`` ``binary``) on the
    problem: ``lifelong -i P -o OUT -s TICKS -c 2``, from the kit's folder."""
    t0 = time.perf_counter()
    try:
        done = subprocess.run([str(binary), "-i", str(problem), "-o", str(out), "-s", str(ticks), "-c", "2"],
                              cwd=binary.parent.parent, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"stopped after {timeout:g} s"}
    wall = time.perf_counter() - t0
    if done.returncode != 0 or not out.exists():
        return {"error": (done.stderr.strip().splitlines() or ["failed"])[-1]}
    o = json.loads(out.read_text())
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024 / 1e9
    return {"tasks": o["numTaskFinished"], "errors": o.get("numPlannerErrors", 0), "wall_s": wall,
            "delays": sum(len(v) for v in o.get("delayIntervals", [])), "peak_gb": peak,
            "calls": done.stdout.count("planner returns")}


def output_check(problem: Path, output: Path) -> list[str]:
    """fleet's output file checked by the Start-Kit's rules
    (``fleet.logs.lorr_output.check_output``): one line a problem, or one
    line saying there is none."""
    from fleet.envs.lorr import read_problem
    from fleet.logs.lorr_output import check_output

    problems = check_output(json.loads(output.read_text()), read_problem(problem).warehouse)
    return problems or ["no problem: free cells, no two robots on one cell, events on their errands, delays waited"]


def versus(name: str, ticks: int, timeout: float, memory: str, as_json: bool, markdown: Path | None = None) -> int:
    """fleet beside the Start-Kit's default planner on a 2026 problem: same ticks, same delays."""
    problem = LORR26 / f"{name}.json"
    if not problem.exists():
        print(f"skipped: {problem} is absent (the LoRR problems live in ../shared/lorr)")
        return 0
    scratch = Path(tempfile.mkdtemp(prefix="fleet-lorr-"))
    sk_out, fleet_out = scratch / "start-kit.json", scratch / "fleet.json"
    kit = peer(START_KIT)
    if kit is not None:
        sk = start_kit(kit, problem, ticks, sk_out, timeout)
    else:
        print(BUILD.format(missing=missing_peer(START_KIT, "the 2026 Start-Kit")))
        sk = {"error": "not built"}
    same = "error" not in sk
    done = subprocess.run([sys.executable, "-c", _RUN26, str(problem), str(ticks), str(fleet_out),
                           str(sk_out) if same else "", memory], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)
    if done.returncode != 0:
        fl = {"error": (done.stderr.strip().splitlines() or ["failed"])[-1]}
    else:
        fl = json.loads(done.stdout.strip().splitlines()[-1])
    check = output_check(problem, fleet_out) if "error" not in fl else None
    res = {"problem": name, "ticks": ticks, "start_kit": sk, "fleet": fl, "same_delays": same,
           "output": str(fleet_out), "output_check": check}
    targets = []
    if "error" in fl:
        targets.append(("fleet runs", False, fl["error"]))
    else:
        targets.append(("zero errors, zero collisions, no stall", fl["errors"] == 0 and fl["collisions"] == 0
                        and fl["deadlocks"] == 0, f"{fl['errors']} errors, {fl['collisions']} collisions, "
                        f"{fl['deadlocks']} deadlock breaks"))
        targets.append(("the output obeys the Start-Kit's rules", check is not None and check[0].startswith("no "),
                        f"{len(check)} problem(s)" if check and not check[0].startswith("no ") else "none"))
        targets.append((f"every planning call <= {CALL_LIMIT_MS:g} ms", fl["calls_over_limit"] == 0,
                        f"{fl['calls']} calls, mean {fl['call_ms_mean']:.0f} ms, longest {fl['call_ms_max']:.0f} ms"))
        if same:
            ratio = fl["tasks"] / max(1, sk["tasks"])
            res["ratio"] = ratio
            targets.append((f"tasks >= {RATIO:g} x the Start-Kit's", ratio >= RATIO,
                            f"{fl['tasks']} vs {sk['tasks']}: {ratio:.2f} x"))

    def table(res: dict) -> None:
        rows = []
        for who, r in (("Start-Kit default", res["start_kit"]), ("fleet", res["fleet"])):
            if "error" in r:
                rows.append([who, "error: " + r["error"], "", "", "", "", ""])
            else:
                calls = (f"{r['calls']} (mean {r['call_ms_mean']:.0f} ms, longest {r['call_ms_max']:.0f})"
                         if "call_ms_mean" in r else str(r.get("calls", "")))
                rows.append([who, str(r["tasks"]), str(r["errors"]), str(r["delays"]), calls,
                             f"{r['wall_s']:.0f}", f"{r['peak_gb']:.1f}"])
        print_columns(["planner", "tasks finished", "errors", "delays", "planning calls", "wall s", "peak GB"], rows)
        delays = "the Start-Kit run's own, replayed" if res["same_delays"] else "fleet's draw of the delayConfig"
        print(f"\n{res['problem']}, {res['ticks']} ticks; delays: {delays}; fleet's output: {res['output']}")
        if res["output_check"]:
            print("fleet's output, checked by the Start-Kit's rules (fleet.logs.lorr_output.check_output):")
            for line in res["output_check"]:
                print("    " + line)
        print("the Start-Kit v3.1.0 cannot read an output back: its --evaluationMode was removed (not listed by "
              "--help, refused as an unknown option)")
        print_verdicts(targets)

    finish(res, targets, table, as_json, markdown)
    return 0 if "error" not in fl else 1


def run_targets(runs: list[dict], step_budget: float | None) -> list:
    """The verdicts of the 2023 runs: each run's collisions and stalls, its share of the best known,
    its steps against the step budget, its output's check and replay, its ms per step at scale."""
    targets = []
    for r in runs:
        if "error" in r:
            targets.append((f"{r['name']}: runs", False, r["error"]))
            continue
        targets.append((f"{r['name']}: zero collisions, no stall", r["collisions"] == 0 and r["deadlocks"] == 0,
                        f"{r['collisions']} collisions, {r['deadlocks']} deadlock breaks"))
        if "best_known" in r and r["best_known_steps"] == r["steps"]:
            targets.append((f"{r['name']}: above the best known ({r['best_known']:,})", r["tasks"] > r["best_known"],
                            f"{r['tasks']:,} tasks, {r['tasks'] / r['best_known']:.1%}"))
        if step_budget:
            limit = 1.1 * step_budget * 1000
            targets.append((f"{r['name']}: 99th percentile step <= {limit:.0f} ms", r["ms_per_step_p99"] <= limit,
                            f"{r['ms_per_step_p99']:.0f} ms (longest {r['ms_per_step_max']:.0f} ms)"))
        if "output_check" in r:
            ok = r["output_check"][0].startswith("no ")
            targets.append((f"{r['name']}: the output obeys the Start-Kit's rules", ok,
                            "none" if ok else "; ".join(r["output_check"][:3])))
        rp = r.get("replay")
        if rp is not None and "skipped" in rp:
            print(f"{r['name']}: {rp['skipped']}")
        elif rp is not None:
            ok = "error" not in rp and not rp["differ"] and rp["AllValid"] == "Yes"
            targets.append((f"{r['name']}: the 2023 Start-Kit replays fleet's output", ok, rp.get("error") or
                            f"AllValid {rp['AllValid']}, numTaskFinished {rp['numTaskFinished']} (fleet's "
                            f"{rp['fleet_numTaskFinished']}), fields that differ: {', '.join(rp['differ']) or 'none'}"))
        if r["robots"] >= LIMIT_ROBOTS:
            targets.append((f"{r['name']}: <= {MS_LIMIT:g} ms per step", r["ms_per_step"] <= MS_LIMIT,
                            f"{r['ms_per_step']:.0f} ms mean, longest {r['ms_per_step_max']:.0f} ms"))
    return targets


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", nargs="+", default=list(PROBLEMS), help="problem names (the JSON files' stems)")
    ap.add_argument("--steps", type=int, default=STEPS, help=f"steps per run (default {STEPS})")
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time (default 1)")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds before a run is stopped")
    ap.add_argument("--motion", choices=("grid", "turn"), default="grid",
                    help="grid moves (default) or the competition's turning robots")
    ap.add_argument("--route-memory", default="",
                    help="the route table's memory cap (default: fleet's, 1G for grid moves, 2G for turning robots)")
    ap.add_argument("--replay", action="store_true",
                    help="turning robots: write each run's LoRR output and have the 2023 Start-Kit replay it")
    ap.add_argument("--start-kit", nargs="?", const="fulfill-example_2500", metavar="PROBLEM",
                    help="instead: a 2026 problem (default fulfill-example_2500) beside the Start-Kit's default "
                         "planner, same ticks and delays")
    ap.add_argument("--ticks", type=int, default=1500, help="with --start-kit: execution ticks (default 1500)")
    ap.add_argument("--step-budget", type=float, default=None, metavar="SECONDS",
                    help="the anytime planner with this much planning a step (fleet simulate --step-budget)")
    ap.add_argument("--best-known", type=Path, default=None, metavar="FILE.tsv",
                    help="a best-known.tsv (../shared/lorr/2023-test/): runs its instances (unless --problems is "
                         "given) and prints each run's share of the best known")
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    add_markdown(ap)
    args = ap.parse_args()
    if args.start_kit:
        return versus(args.start_kit, args.ticks, args.timeout, args.route_memory, args.json, args.markdown)
    best = {}
    if args.best_known is not None:
        if not args.best_known.exists():
            print(f"skipped: {args.best_known} is absent (the LoRR problems live in ../shared/lorr)")
            return 0
        best = read_best_known(args.best_known)
        if "--problems" not in sys.argv:
            args.problems = [str(b["path"]) for b in best.values()]
    elif not LORR.exists():
        print(f"skipped: {LORR} is absent (the LoRR problems live in ../shared/lorr)")
        return 0
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        runs = list(pool.map(lambda n: run(n, args.steps, args.timeout, args.motion, args.route_memory,
                                           args.replay, args.step_budget), args.problems))
    for r in runs:
        b = best.get(r["name"])
        if b is not None:
            r["best_known"] = b["best"]
            r["best_known_steps"] = int(b.get("steps") or 0)
    res = {"steps": args.steps, "jobs": args.jobs, "motion": args.motion, "step_budget": args.step_budget,
           "runs": runs}
    targets = run_targets(runs, args.step_budget)

    def share(r: dict, of: str) -> str:
        if r.get(of) is None:
            return "-"
        return f"{r[of]:,} ({r['tasks'] / max(1, r[of]):.1%})"

    def table(res: dict) -> None:
        rows = [[r["name"], "error", r["error"]] + [""] * 9 if "error" in r else
                [r["name"], str(r["robots"]), f"{r['tasks']:,}", share(r, "best_known"), share(r, "lone_bound"),
                 f"{r['throughput']:.2f}", f"{r['ms_per_step']:.0f}", f"{r['ms_per_step_p99']:.0f}",
                 f"{r['ms_per_step_max']:.0f}", str(r["collisions"]), str(r["deadlocks"]), f"{r['peak_gb']:.2f}"]
                for r in res["runs"]]
        print_columns(["problem", "robots", "tasks", "best known (share)", "lone-robot bound (share)", "tasks/step",
                       "ms/step", "p99 ms", "longest ms", "collisions", "deadlocks", "peak GB"], rows)
        budget = f"--step-budget {res['step_budget']:g} s" if res["step_budget"] else "no step budget"
        print(f"\n{res['steps']} steps each, {res['motion']} moves, {budget}, {res['jobs']} run(s) at a time; "
              f"peer: the competition's limit of {MS_LIMIT:g} ms per step; best known: the published best over the "
              f"problem's own steps (a share against a shorter run is not comparable); lone-robot bound: the tasks "
              f"each robot would finish alone on the map at full speed, turns counted (fleet.planners.bfs.lone_tasks)")
        print_verdicts(targets)

    finish(res, targets, table, args.json, args.markdown)
    return 1 if any("error" in r for r in runs) else 0


if __name__ == "__main__":
    sys.exit(main())
