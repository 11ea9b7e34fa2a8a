"""The League of Robot Runners 2024 Test Round: fleet beside the best known and the 2024 Start-Kit.

Runs the five problems of ``../shared/lorr/2024-test/`` at their steps
(``simulation_time.json``) with ``fleet simulate --problem FILE --steps S``
and each ``--assign`` asked for, and prints tasks finished, the share of the
best known (``best-known.tsv``), collisions, the steps over the
competition's 1 s limit (the longest step) and the planning time. The 2024 Start-Kit's
default planner and scheduler are the baseline: with ``FLEET_STARTKIT2024``
naming its ``lifelong`` binary (``bench/peers/build_startkit2024.sh``) each
problem is run with it too (``--simulationTime S``), or ``--startkit-outputs
DIR`` reads outputs it already wrote (``DIR/NAME.json``). Without either the
baseline column says how to get it.

The same binary is the validator: built with ``startkit2024.patch`` it
replays fleet's ``--lorr-output`` (its ``actualPaths`` and
``actualSchedule``) through the kit's own simulator and task manager, and
every field the kit writes must be the file's own but the timing,
``plannerTimes`` and ``numEntryTimeouts`` (column "kit's replay"; the
steps over the limit are a target of their own). The steps over 1 s count the task assignment
with the planning, as the kit's time limit does.

    python bench/lorr2024.py                                  # all five, --assign matching
    python bench/lorr2024.py --problems random_32_32_20_100 paris_1_256_250 --assign greedy matching
    python bench/lorr2024.py --startkit-outputs OUT_DIR --json

It needs ``../shared/lorr/2024-test/`` (without it it says so and exits 0).
``warehouse_large_5000`` (5,000 robots, 5,000 steps) takes the better part
of an hour with fleet, and the Start-Kit's default planner longer.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

# bench/ is on sys.path when a script in it runs
from _report import add_markdown, finish, missing_peer, peer, print_columns, print_verdicts

ROOT = Path(__file__).resolve().parents[1]
ROUND = ROOT.parent / "shared" / "lorr" / "2024-test"
LIMIT_S = 1.0  # the competition's planning time per step
TARGET_VS_KIT = 1.5


def problems() -> dict[str, dict[str, Any]]:
    """name -> problem file, steps, best known tasks finished."""
    steps = json.loads((ROUND / "simulation_time.json").read_text())
    out = {}
    for line in (ROUND / "best-known.tsv").read_text().splitlines():
        if line.startswith("#") or line.startswith("instance") or not line.strip():
            continue
        name, domain, *_ = line.split("\t")
        out[name] = {"file": ROUND / f"{domain}.domain" / f"{name}.json", "steps": int(steps[name]),
                     "best": int(line.split("\t")[5])}
    return out


def run_fleet(p: dict, assign: str, timeout: float, binary: Path | None) -> dict:
    """fleet on ``p`` with ``--assign assign`` (``default``: none), its output checked by the kit if it can."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "fleet.json"
        cmd = [sys.executable, "-m", "fleet", "simulate", "--problem", str(p["file"]), "--steps", str(p["steps"]),
               "--record", "none", "--json", "--quiet", "--lorr-output", str(out)]
        if assign != "default":
            cmd += ["--assign", assign]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {"error": f"over the {timeout:.0f} s timeout"}
        if proc.returncode != 0:
            return {"error": (proc.stderr.strip().splitlines() or ["failed"])[-1]}
        r = json.loads(proc.stdout)
        m = r["metrics"]
        return {"tasks": m["pool"]["tasks_finished"], "collisions": r["collisions"], "ms": r["ms_per_step"],
                "max_ms": m["ms_per_step_max"], "over": m["steps_over_1s"], "wall": time.perf_counter() - t0,
                "check": kit_check(binary, p, out, timeout)}


def replays(binary: Path | None) -> bool:
    """True if ``binary`` is the kit built with bench/peers/startkit2024.patch (it replays outputs)."""
    if binary is None:
        return False
    proc = subprocess.run([str(binary), "--help"], capture_output=True, text=True, timeout=60)
    return "evaluationFile" in proc.stdout


def kit_check(binary: Path | None, p: dict, out: Path, timeout: float) -> dict:
    """The 2024 Start-Kit's own simulator and task manager run on fleet's output
    ``out`` (its paths and schedules): every field they write must be the
    file's own, but ``plannerTimes`` and ``numEntryTimeouts`` (the replay's timing)."""
    if not replays(binary):
        return {"error": "no replay: build the kit with bench/peers/build_startkit2024.sh (it applies "
                         "startkit2024.patch) and set FLEET_STARTKIT2024"}
    again = out.with_name("kit.json")
    cmd = [str(binary), "-i", str(p["file"]), "-o", str(again), "-s", str(p["steps"]), "-m", "true", "-e", str(out),
           "-l", str(out.with_name("kit.log"))]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=binary.parent)
    if proc.returncode != 0 or not again.exists():
        return {"error": f"the kit's replay failed: {(proc.stderr.strip().splitlines() or ['no output'])[-1]}"}
    mine, kit = json.loads(out.read_text()), json.loads(again.read_text())
    fields = sorted(set(mine) | set(kit))
    # the planner's own timing: its times, and the steps over the limit (fleet counts them, the instant replay has none)
    timing = ("plannerTimes", "numEntryTimeouts")
    differ = [k for k in fields if k not in timing and mine.get(k) != kit.get(k)]
    return {"fields": len(fields) - len(timing), "differ": differ, "kit_tasks": int(kit.get("numTaskFinished", -1)),
            "schedule_errors": int(kit.get("numScheduleErrors", -1)), "errors": len(kit.get("errors", []))}


def run_kit(binary: Path | None, outputs: Path | None, name: str, p: dict, timeout: float) -> dict:
    """The Start-Kit's tasks finished and timeouts on ``p``: from its output file, run now if need be."""
    out = outputs / f"{name}.json" if outputs is not None else None
    if out is None or not out.exists():
        if binary is None:
            return {"error": missing_peer("FLEET_STARTKIT2024", "the 2024 Start-Kit's lifelong binary")}
        out = Path(tempfile.mkdtemp()) / f"{name}.json"
        cmd = [str(binary), "-i", str(p["file"]), "-o", str(out), "-s", str(p["steps"]), "--outputScreen", "3"]
        try:
            subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=binary.parent)
        except subprocess.TimeoutExpired:
            return {"error": f"over the {timeout:.0f} s timeout"}
        if not out.exists():
            return {"error": "wrote no output"}
    data = json.loads(out.read_text())
    return {"tasks": int(data["numTaskFinished"]), "timeouts": int(data.get("numEntryTimeouts", 0))}


def targets(res: dict) -> list[tuple[str, bool, str]]:
    out = []
    for name, r in res["problems"].items():
        best, kit = r["best"], r["startkit"].get("tasks")
        for assign, f in r["fleet"].items():
            if "error" in f:
                out.append((f"{name} ({assign}): runs", False, f["error"]))
                continue
            out.append((f"{name} ({assign}): >= best known {best}", f["tasks"] >= best,
                        f"{f['tasks']} ({f['tasks'] / best:.0%})"))
            out.append((f"{name} ({assign}): no collision, no step over {LIMIT_S:g} s",
                        f["collisions"] == 0 and f["over"] == 0,
                        f"{f['collisions']} collisions, {f['over']} steps over (longest {f['max_ms']:.0f} ms)"))
            c = f["check"]
            out.append((f"{name} ({assign}): the Start-Kit's replay writes every field the same",
                        "error" not in c and not c["differ"],
                        c.get("error") or (f"{c['fields']} fields the same" if not c["differ"]
                                           else f"differ: {', '.join(c['differ'])} (kit: {c['kit_tasks']} "
                                                f"tasks, {c['schedule_errors']} schedule errors)")))
            if kit:
                out.append((f"{name} ({assign}): >= {TARGET_VS_KIT:g} x the Start-Kit's", f["tasks"] >= 1.5 * kit,
                            f"{f['tasks'] / kit:.2f} x ({kit})"))
    return out


def print_table(res: dict) -> None:
    head = ["problem", "steps", "assign", "tasks", "best known (share)", "Start-Kit 2024 default (ratio)",
            "collisions", "ms/step", "steps over 1 s", "kit's replay"]
    rows = []
    for name, r in res["problems"].items():
        kit = r["startkit"]
        for assign, f in r["fleet"].items():
            if "error" in f:
                rows.append([name, str(r["steps"]), assign, f["error"], str(r["best"]), "", "", "", "", ""])
                continue
            kit_text = (f"{kit['tasks']} ({f['tasks'] / kit['tasks']:.2f} x)" if kit.get("tasks")
                        else kit.get("error", ""))
            c = f["check"]
            check = "n/a" if "error" in c else "same" if not c["differ"] else "DIFFERS"
            rows.append([name, str(r["steps"]), assign, str(f["tasks"]), f"{r['best']} ({f['tasks'] / r['best']:.0%})",
                         kit_text, str(f["collisions"]), f"{f['ms']:.1f}",
                         f"{f['over']} (longest {f['max_ms']:.0f} ms)", check])
    print_columns(head, rows)
    print()
    print_verdicts([(t["target"], t["met"], t["figure"]) for t in res["targets"]])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", nargs="+", help="problem names (default: all five)")
    ap.add_argument("--assign", nargs="+", default=["matching"],
                    choices=("default", "greedy", "matching", "roundrobin"),
                    help="assigners to run (default: matching; 'default': the pool's own dispatcher)")
    ap.add_argument("--startkit-outputs", type=Path, help="a folder of the Start-Kit's outputs, NAME.json")
    ap.add_argument("--timeout", type=float, default=7200.0, help="seconds per run (default 7200)")
    ap.add_argument("--json", action="store_true")
    add_markdown(ap)
    args = ap.parse_args()
    if not ROUND.exists():
        print(f"bench/lorr2024.py needs {ROUND} (the shared LoRR problems beside the repository); skipping")
        return 0
    found = problems()
    names = args.problems or list(found)
    unknown = [n for n in names if n not in found]
    if unknown:
        print(f"unknown problem {unknown[0]!r} (expected one of {', '.join(found)})", file=sys.stderr)
        return 2
    binary = peer("FLEET_STARTKIT2024")
    res: dict[str, Any] = {"problems": {}}
    for name in names:
        p = found[name]
        print(f"{name}: {p['steps']} steps ...", file=sys.stderr, flush=True)
        fleet = {a: run_fleet(p, a, args.timeout, binary) for a in args.assign}
        kit = run_kit(binary, args.startkit_outputs, name, p, args.timeout)
        res["problems"][name] = {"steps": p["steps"], "best": p["best"], "fleet": fleet, "startkit": kit}
    return finish(res, targets(res), print_table, args.json, args.markdown)


if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "2")
    sys.exit(main())
