"""Peer benchmark: WPPL, the League of Robot Runners 2023 winner (Team_Pikachu), on LoRR 2023 problem files.

What it measures: for each problem file (the competition's own format, as
``fleet simulate --problem`` and ``bench/lorr.py`` read it, and as
``bench/instances.py`` writes it) WPPL's ``lifelong`` binary runs ``--steps``
steps with its own settings (its ``configs/<map>.json``, chosen by map name
and fleet size: on random-32-32-20 LNS seeded by LaCAM2, 0.95 s of planning
per step, its map weights), as the competition ran it: ``lifelong -i P -o
OUT --simulationTime STEPS --planTimeLimit 1`` from its source folder (it
reads ``configs/`` and ``scripts/`` relative to the working directory). A
run is one child process, under ``--timeout`` and an address-space cap
(``ulimit -v``, ``--memory``). Figures per run, from WPPL's output file:
tasks finished (its ``numTaskFinished``; the output's ``finished`` events are
counted too and must agree), tasks per step, the planner's calls and their
time (mean and longest), the steps it timed out on (over the 1 s limit: no
actions, the simulator fills the step with waits), its errors (steps of
invalid moves, which the simulator also replaced by waits) and ``AllValid``
(``No`` after either), the wall seconds (preprocessing included) and the
peak memory.

Threads: WPPL's LNS is parallel (OpenMP, one worker per thread); the default
``--threads 1`` runs it on one core, as fleet's runs are, and leaves the
other core of this 2-core machine to whoever uses it.

Memory: its all-pairs distance table takes about 20 x (free cells)^2 bytes,
so only small maps fit (random-32-32-20, 819 free cells: 13 MB;
warehouse_small, 1,277: 33 MB; warehouse_large, 38,586: 30 GB, and
sortation_large, 54,320: 59 GB, are refused before the run). WPPL ships no config for
warehouse_small; the build script derives one from its warehouse_large
config (all-ones map weights). brc202d cannot run from the archive's
snapshot (its weight files are missing).

WPPL is built outside the project (none of its code is in this repository),
by ``bench/peers/build_wppl.sh``; point ``--wppl`` or ``FLEET_WPPL`` at the
source folder it makes (nothing is looked for elsewhere). Where neither is
given, or it is not built, the script says how to build it, naming the
variable, and exits 0.

Run from the repository root::

    bash bench/peers/build_wppl.sh CODE_ARCHIVE_GIT_DIR PEERS_DIR      # once, about 3 to 13 minutes
    FLEET_WPPL=PEERS_DIR/wppl python bench/wppl.py ../shared/lorr/2023-test/random.domain/TR23-random.json \\
        ../shared/lorr/2023/warehouse_small_800.json --steps 600
    python bench/wppl.py PROBLEM.json --steps 600 --wppl PEERS_DIR/wppl --json
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _report import missing_peer, peer, print_columns  # bench/ is on sys.path when a script in it runs

ROOT = Path(__file__).resolve().parents[1]
STEPS = 1000
PLAN_TIME_LIMIT = 1  # s per step: the competition's limit (WPPL's own cutoff is 0.95 s, in its configs)
BYTES_PER_CELL_PAIR = 20  # its distance tables: a float per pair, and 4 orientations x a float per pair
BUILD = """{missing}
Build it outside the project, into a scratch folder of your choosing (nothing of it is committed):
    bash bench/peers/build_wppl.sh CODE_ARCHIVE_GIT_DIR PEERS_DIR
        (CODE_ARCHIVE_GIT_DIR: a git dir of github.com/MAPF-Competition/Code-Archive, a bare one is fine;
         or set FLEET_CODE_ARCHIVE and FLEET_PEERS)
then point --wppl or FLEET_WPPL at PEERS_DIR/wppl."""


def free_cells(map_file: Path) -> int:
    """Free cells of a MovingAI map as WPPL's Grid reads it (``@`` and ``T`` are obstacles)."""
    lines = map_file.read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == "map") + 1
    return sum(len(row) - row.count("@") - row.count("T") for row in (r.rstrip("\r") for r in lines[start:]))


def conditional(values: object, robots: int) -> object:
    """WPPL's ``read_conditional_value``: the first entry whose ``n_agents`` is at least the fleet's."""
    if not isinstance(values, list):
        return values
    return next((v["value"] for v in values if v["n_agents"] >= robots), None)


def check(wppl: Path, problem: Path, spec: dict, memory_gb: float) -> str | None:
    """Why WPPL cannot run ``problem`` (``None`` when it can): its config, its weight files, the memory."""
    map_file = problem.parent / spec["mapFile"]
    config = wppl / "configs" / f"{map_file.stem}.json"
    if not config.exists():
        return f"WPPL has no config for {map_file.stem} ({config} is absent)"
    cfg = json.loads(config.read_text(encoding="utf-8"))
    robots = int(spec["teamSize"])
    weights = conditional(cfg.get("map_weights_path", ""), robots)
    if weights and not (wppl / str(weights)).exists():
        return f"its config names {weights}, absent from {wppl} (the archive's snapshot lacks it)"
    need = BYTES_PER_CELL_PAIR * free_cells(map_file) ** 2 / 1e9
    if need > 0.8 * memory_gb:
        return f"its distance table needs about {need:.1f} GB, over the {memory_gb:g} GB cap (--memory)"
    return None


def run(wppl: Path, problem: Path, steps: int, timeout: float, memory_gb: float, threads: int,
        out_dir: Path | None) -> dict:
    """One run of WPPL's ``lifelong`` on ``problem``; the figures of its output file."""
    spec = json.loads(problem.read_text(encoding="utf-8"))
    res: dict = {"name": problem.stem, "problem": str(problem), "robots": int(spec["teamSize"]), "steps": steps}
    why = check(wppl, problem, spec, memory_gb)
    if why:
        return res | {"error": why}
    scratch = Path(tempfile.mkdtemp(prefix="fleet-wppl-"))
    out = (out_dir or scratch) / f"{problem.stem}.wppl.json"
    cmd = [str(wppl / "build" / "lifelong"), "--inputFile", str(problem), "--output", str(out),
           "--simulationTime", str(steps), "--planTimeLimit", str(PLAN_TIME_LIMIT),
           "--fileStoragePath", str(scratch)]
    res["command"] = f"cd {wppl} && OMP_NUM_THREADS={threads} " + " ".join(cmd)
    cap = int(memory_gb * 2**30)

    def limit() -> None:  # ``ulimit -v``, in the child
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    env = os.environ | {"OMP_NUM_THREADS": str(threads)}
    t0 = time.perf_counter()
    try:
        with open(scratch / "stdout.txt", "wb") as so, open(scratch / "stderr.txt", "wb") as se:
            child = subprocess.Popen(cmd, cwd=wppl, stdout=so, stderr=se, env=env, preexec_fn=limit)
            while True:  # os.wait4, for this child's own peak memory
                pid, status, usage = os.wait4(child.pid, os.WNOHANG)
                if pid:
                    child.returncode = os.waitstatus_to_exitcode(status)
                    break
                if time.perf_counter() - t0 > timeout:
                    child.kill()
                    child.wait()
                    return res | {"error": f"stopped after {timeout:g} s"}
                time.sleep(0.1)
        res["wall_s"] = time.perf_counter() - t0
        res["peak_gb"] = usage.ru_maxrss * 1024 / 1e9
        if child.returncode != 0 or not out.exists():
            tail = (scratch / "stderr.txt").read_text(errors="replace").strip().splitlines()
            tail = tail or (scratch / "stdout.txt").read_text(errors="replace").strip().splitlines()
            return res | {"error": f"exit {child.returncode}: " + (tail[-1][:200] if tail else "no output")}
        o = json.loads(out.read_text(encoding="utf-8"))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    paths = o.get("actualPaths") or [""]
    simulated = len(paths[0].split(",")) if paths[0] else 0
    planned = (o.get("plannerPaths") or [""])[0].split(",")  # "T": no actions from the planner that step
    errors = o.get("errors", [])  # [agent, agent, step, message]; a step without actions: "incorrect vector size"
    times = [1000.0 * t for t in o.get("plannerTimes", [])]
    finished_events = sum(1 for agent in o.get("events", []) for e in agent if e[2] == "finished")
    res |= {
        "steps_simulated": simulated,
        "tasks": int(o["numTaskFinished"]),
        "finished_events": finished_events,
        "tasks_per_step": o["numTaskFinished"] / max(1, simulated),
        "calls": len(times),
        "call_ms_mean": sum(times) / len(times) if times else 0.0,
        "call_ms_max": max(times, default=0.0),
        "timed_out_steps": planned.count("T"),
        "errors": sum(1 for e in errors if e[3] != "incorrect vector size"),
        "all_valid": o.get("AllValid"),
    }
    if out_dir is not None:
        res["output"] = str(out)
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("problems", nargs="+", type=Path, help="LoRR 2023 problem files (JSON)")
    ap.add_argument("--steps", type=int, default=STEPS, help=f"steps per run (default {STEPS})")
    ap.add_argument("--wppl", type=Path, default=peer("FLEET_WPPL"),
                    help="WPPL's built source folder (default $FLEET_WPPL)")
    ap.add_argument("--threads", type=int, default=1, help="OpenMP threads for WPPL (default 1: one core)")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds before a run is stopped (default 3600)")
    ap.add_argument("--memory", type=float, default=16.0, help="address-space cap per run, GiB (default 16)")
    ap.add_argument("--out", type=Path, help="keep WPPL's output files in this folder")
    ap.add_argument("--json", action="store_true", help="print the runs as a JSON list")
    args = ap.parse_args()
    if args.wppl is None:
        print(BUILD.format(missing=missing_peer("FLEET_WPPL", "WPPL's built source folder (or give --wppl)")))
        return 0
    wppl = args.wppl.resolve()
    binary = wppl / "build" / "lifelong"
    if not binary.exists():
        print(BUILD.format(missing=f"WPPL is not built at {wppl} (no {binary}); skipped"))
        return 0
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
    runs = []
    for problem in args.problems:  # one at a time: each run has the core(s) it was given to itself
        r = run(wppl, problem.resolve(), args.steps, args.timeout, args.memory, args.threads,
                args.out.resolve() if args.out else None)
        if "error" not in r and r["finished_events"] != r["tasks"]:
            r["error"] = f"numTaskFinished {r['tasks']} but {r['finished_events']} finished events"
        runs.append(r)
        if not args.json:
            print(line(r), flush=True)
    if args.json:
        print(json.dumps(runs, indent=2))
    else:
        print()
        rows = [[r["name"], str(r["robots"]), str(r.get("steps_simulated", r["steps"])), "error", r["error"]]
                + [""] * 6 if "error" in r else
                [r["name"], str(r["robots"]), str(r["steps_simulated"]), str(r["tasks"]), f"{r['tasks_per_step']:.3f}",
                 f"{r['call_ms_mean']:.0f}", f"{r['call_ms_max']:.0f}", str(r["timed_out_steps"]), str(r["errors"]),
                 f"{r['wall_s']:.1f}", f"{r['peak_gb']:.2f}"] for r in runs]
        print_columns(["problem", "robots", "steps", "tasks", "tasks/step", "ms/call", "longest ms", "timeouts",
                       "errors", "wall s", "peak GB"], rows)
        print(f"\nWPPL ({binary}), its own configs, --planTimeLimit {PLAN_TIME_LIMIT}, "
              f"{args.threads} thread(s), one run at a time")
    return 1 if any("error" in r for r in runs) else 0


def line(r: dict) -> str:
    """One run on one line: name, robots, steps, tasks finished, tasks per step, wall seconds."""
    if "error" in r:
        return f"{r['name']}: robots {r['robots']}, steps {r['steps']}, error: {r['error']}"
    return (f"{r['name']}: robots {r['robots']}, steps {r['steps_simulated']}, tasks finished {r['tasks']}, "
            f"tasks/step {r['tasks_per_step']:.3f}, wall {r['wall_s']:.1f} s "
            f"(planner {r['call_ms_mean']:.0f} ms/call mean, {r['call_ms_max']:.0f} max; "
            f"{r['timed_out_steps']} timed-out steps, {r['errors']} errors, AllValid {r['all_valid']}, "
            f"peak {r['peak_gb']:.2f} GB)")


if __name__ == "__main__":
    sys.exit(main())
