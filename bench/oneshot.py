"""Benchmark: one-shot planning at scale, ``fleet.planners.oneshot.Scheduler`` against lacam3.

What it measures: for each instance, the sum of costs of the plan against
the BFS lower bound (the sum of the robots' route lengths), and the wall time
*including* learning the routes.

Protocol, per instance:

- ``warehouse-20-40-10-2-2.map`` with the first N agents of
  ``warehouse-20-40-10-2-2-10000agents-1.scen`` (``../shared/maps/``), N =
  1,000 / 2,000 / 4,000 / 10,000; targets: solved with at most 1.003 / 1.01 /
  1.15 / 1.30 times the bound in at most 30 / 60 / 90 / 120 s and 4 GB;
- 100 random agents on ``den520d`` (at most 5 s), ``maze-128-128-1`` (at most
  10 s), ``orz900d``, ``Berlin_1_256`` and ``Paris_1_256`` (solved): starts
  and goals drawn without repeats from the largest connected part of the map
  (``np.random.default_rng(seed)``), written as ``.scen`` files to a temporary
  folder; maps from ``$FLEET_PEER_MAPS`` (a folder of MovingAI maps, the
  MIT-licensed Kei18/lacam3 repository's ``scripts/map``);
- each run in its own process under a timeout and 4 GB (address space,
  ``resource.RLIMIT_AS``, and resident memory, watched; the peak reported):
  ``RouteTable(w).learn(goal ids)``, then ``Scheduler(w, table).solve(starts,
  goals, time_limit=..., improve=...)``, with the time limit the target's
  wall time less the learning, and improvement until 60 % of that
  where the target is a ratio, the first plan (``improve=0``) where it is
  "solved"; every plan is checked by ``fleet.planners.validate.validate_paths``
  and its sum of costs recomputed from the paths;
- lacam3 (C++, ``$FLEET_LACAM3`` names its binary, built by
  ``bench/peers/build_lacam3.sh``, where set; its first solution, as the issue quotes it) runs on the same
  ``.scen`` files in the same run, under the same timeout, killed above 4
  GB of resident memory (an address-space cap refuses its threads' stacks);
  the issue's figures are printed beside it.

Needs: numpy and the project; ``../shared/maps/`` beside the repository and
the peer maps (each part skips cleanly, with a message, when its maps are
absent).

Run from the repository root::

    python bench/oneshot.py              # everything (about 10 minutes)
    python bench/oneshot.py --quick      # N = 1,000 and 2,000, den520d and maze
    python bench/oneshot.py --json       # every figure as one JSON object
"""

from __future__ import annotations

import argparse
import json
import re
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# bench/ is on sys.path when a script in it runs
from _report import add_markdown, finish, peer, print_columns, print_verdicts, ran

ROOT = Path(__file__).resolve().parents[1]
MAPS_DIR = ROOT.parent / "shared" / "maps"
PEER_MAPS = peer("FLEET_PEER_MAPS") or Path("FLEET_PEER_MAPS-is-not-set")  # MovingAI maps beyond ../shared/maps
LACAM3 = peer("FLEET_LACAM3")  # lacam3 binary (bench/peers/build_lacam3.sh), None where unset
MEMORY = 4 << 30  # bytes: a run is killed above this resident memory; fleet's address space is capped there too
IMPROVE_SHARE = 0.6  # LNS until this share of the time left after learning
SLACK = 30.0  # seconds over the target before a run is killed


@dataclass(frozen=True)
class Instance:
    """One benchmark instance and its targets."""

    map_path: Path
    scen: str  # a .scen path, or "random:SEED" for 100 agents drawn here
    n: int
    ratio: float | None  # target: at most this many times the bound (None: solved is enough)
    seconds: float  # target wall time, learning included (also the time limit)
    issue_peer: str  # lacam3's figure as the issue gives it

    @property
    def name(self) -> str:
        return f"{self.map_path.stem} N={self.n}"


WAREHOUSE = MAPS_DIR / "warehouse-20-40-10-2-2.map"
WAREHOUSE_SCEN = str(MAPS_DIR / "warehouse-20-40-10-2-2-10000agents-1.scen")
INSTANCES = (
    Instance(WAREHOUSE, WAREHOUSE_SCEN, 1000, 1.003, 30.0, "1.003 in 9 s"),
    Instance(WAREHOUSE, WAREHOUSE_SCEN, 2000, 1.01, 60.0, "1.012 in 27 s"),
    Instance(WAREHOUSE, WAREHOUSE_SCEN, 4000, 1.15, 90.0, "1.229 in 45 s"),
    Instance(WAREHOUSE, WAREHOUSE_SCEN, 10000, 1.30, 120.0, "1.52 in 53 s"),
    Instance(PEER_MAPS / "den520d.map", "random:0", 100, None, 5.0, "-"),
    Instance(PEER_MAPS / "maze-128-128-1.map", "random:0", 100, None, 10.0, "-"),
    Instance(PEER_MAPS / "orz900d.map", "random:0", 100, None, 120.0, "-"),
    Instance(PEER_MAPS / "Berlin_1_256.map", "random:0", 100, None, 60.0, "-"),
    Instance(PEER_MAPS / "Paris_1_256.map", "random:0", 100, None, 60.0, "-"),
)
QUICK = ("warehouse-20-40-10-2-2 N=1000", "warehouse-20-40-10-2-2 N=2000", "den520d N=100", "maze-128-128-1 N=100")


def log(msg: str) -> None:
    """Progress on stderr, so that ``--json`` output stays one object."""
    print(msg, file=sys.stderr, flush=True)


def random_scen(map_path: Path, n: int, seed: int, folder: Path) -> Path:
    """A MovingAI ``.scen`` of ``n`` agents with distinct starts and distinct
    goals drawn from the map's largest connected part (x = column, y = row)."""
    from fleet.envs.maps import read_map

    w = read_map(map_path)
    part = w.largest_component()
    rng = np.random.default_rng(seed)
    starts = rng.choice(part, size=n, replace=False)
    goals = rng.choice(part, size=n, replace=False)
    lines = ["version 1"]
    for s, g in zip(starts.tolist(), goals.tolist(), strict=True):
        (sr, sc), (gr, gc) = w.cell(s), w.cell(g)
        lines.append(f"0\t{map_path.name}\t{w.width}\t{w.height}\t{sc}\t{sr}\t{gc}\t{gr}\t0")
    path = folder / f"{map_path.stem}-random-{seed}-{n}.scen"
    path.write_text("\n".join(lines) + "\n")
    return path


def run_child(cmd: list[str], timeout: float, memory: int | None) -> tuple[int | None, str, str, float, float]:
    """``(exit status or None when killed, stdout, stderr, wall seconds, peak
    resident GB)`` of one run under a timeout, killed when its resident memory
    passes ``MEMORY``; with ``memory``, also at most that many bytes of
    address space (``resource.RLIMIT_AS``)."""

    def limits() -> None:
        if memory is not None:
            resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    t0 = time.perf_counter()
    peak = 0
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, text=True, preexec_fn=limits, cwd=ROOT)
        killed = False
        while proc.poll() is None:
            try:
                status = Path(f"/proc/{proc.pid}/status").read_text()
                rss = int(re.search(r"VmRSS:\s+(\d+)", status).group(1)) << 10
                peak = max(peak, int(re.search(r"VmHWM:\s+(\d+)", status).group(1)) << 10)
            except (OSError, AttributeError):
                rss = 0
            if rss > MEMORY or time.perf_counter() - t0 > timeout:
                proc.kill()
                killed = True
            time.sleep(0.05)
        out.seek(0)
        err.seek(0)
        code = None if killed else proc.returncode
        return code, out.read(), err.read(), time.perf_counter() - t0, peak / 2**30


# ------------------------------------------------------------------ worker
def worker(map_path: str, scen: str, n: int, seconds: float, share: float) -> None:
    """One guarded run in this process: learn, plan, check; prints one JSON line."""
    sys.path.insert(0, str(ROOT))
    from fleet.envs.maps import read_map
    from fleet.envs.scenarios import read_scen
    from fleet.planners.oneshot import Scheduler
    from fleet.planners.routes import RouteTable
    from fleet.planners.validate import PlanError, validate_paths

    w = read_map(map_path)
    agents = read_scen(scen)[:n]
    starts, goals = [a.start for a in agents], [a.goal for a in agents]
    t0 = time.perf_counter()
    table = RouteTable(w, memory=max(1 << 30, 2 * n * w.n_cells * 4))
    table.learn([w.cell_id(g) for g in dict.fromkeys(goals)])
    learned = time.perf_counter() - t0
    left = max(1.0, seconds - learned)
    plan = Scheduler(w, table).solve(starts, goals, time_limit=left, improve=share * left)
    wall = time.perf_counter() - t0
    ok = ""
    if plan.solved:
        try:
            validate_paths(w, plan.paths)
        except PlanError as exc:
            ok = f"validate_paths: {exc}"
        for p, s, g in zip(plan.paths, starts, goals, strict=True):
            if p[0] != s or p[-1] != g:
                ok = f"a path runs {p[0]} -> {p[-1]}, not {s} -> {g}"
        soc = 0
        for p, g in zip(plan.paths, goals, strict=True):
            t = len(p) - 1
            while t > 0 and p[t - 1] == g:
                t -= 1
            soc += t
        if soc != plan.sum_of_costs:
            ok = f"the plan says sum of costs {plan.sum_of_costs}, its paths {soc}"
    print(json.dumps({"solved": plan.solved, "sum_of_costs": plan.sum_of_costs, "lower_bound": plan.lower_bound,
                      "learning_seconds": learned, "planning_seconds": plan.seconds, "wall_seconds": wall,
                      "reason": plan.reason, "stats": plan.stats, "error": ok,
                      "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}))  # KiB on Linux


# -------------------------------------------------------------------- runs
def run_fleet(inst: Instance, scen: Path) -> dict[str, Any]:
    share = IMPROVE_SHARE if inst.ratio is not None else 0.0  # "solved" targets: the first plan
    cmd = [sys.executable, __file__, "--worker", str(inst.map_path), str(scen), str(inst.n), str(inst.seconds),
           str(share)]
    code, text, err, _, peak = run_child(cmd, inst.seconds + SLACK, MEMORY)
    if code is None:
        return {"solved": False, "reason": f"killed after {inst.seconds + SLACK:g} s"}
    lines = [ln for ln in text.splitlines() if ln.startswith("{")]
    if code != 0 or not lines:
        return {"solved": False, "reason": f"exit status {code}: {err.strip()[-300:]}"}
    res = json.loads(lines[-1])
    res["improve_share"] = share
    res["peak_gb"] = max(res["peak_gb"], peak)
    return res


def run_lacam3(inst: Instance, scen: Path) -> dict[str, Any] | None:
    """lacam3's first solution on the same instance, or None without the binary."""
    if LACAM3 is None or not LACAM3.is_file():
        return None
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.txt"
        cmd = [str(LACAM3), "-m", str(inst.map_path), "-i", str(scen), "-N", str(inst.n),
               "-t", f"{inst.seconds:g}", "-o", str(out), "-v", "0", "--no-star"]
        code, _, err, wall, peak = run_child(cmd, inst.seconds + SLACK, None)
        if code is None or not out.is_file():
            why = "timeout" if code is None else f"exit status {code}: {err.strip()[-200:]}"
            return {"solved": False, "reason": why}
        fields = dict(re.findall(r"^(\w+)=(.*)$", out.read_text(), re.M))
    solved = fields.get("solved") == "1"
    soc, lb = int(fields.get("soc", 0)), int(fields.get("soc_lb", 0))
    return {"solved": solved, "ratio": soc / lb if solved and lb else None,
            "seconds": int(fields.get("comp_time", 0)) / 1000, "wall_seconds": wall,
            "peak_gb": peak}


def targets(res: dict[str, Any]) -> list[tuple[str, bool, str]]:
    out = []
    for inst, r in ran(res, INSTANCES):
        f = r["fleet"]
        ratio = f["sum_of_costs"] / f["lower_bound"] if f.get("solved") and f.get("lower_bound") else None
        figure = (f"{ratio:.4f} x bound" if ratio is not None else f"not solved ({f.get('reason', '')})")
        if inst.ratio is not None:
            out.append((f"{inst.name}: solved, <= {inst.ratio:g} x bound", ratio is not None and ratio <= inst.ratio,
                        figure))
        else:
            out.append((f"{inst.name}: solved", bool(f.get("solved")), figure))
        wall = f.get("wall_seconds")
        out.append((f"{inst.name}: <= {inst.seconds:g} s wall, learning included",
                    bool(f.get("solved")) and wall is not None and wall <= inst.seconds,
                    f"{wall:.1f} s" if wall is not None else "-"))
        out.append((f"{inst.name}: <= 4 GB", f.get("peak_gb", 99) <= 4.0, f"{f.get('peak_gb', 0):.2f} GB peak"))
    return out


def print_table(res: dict[str, Any]) -> None:
    head = ("instance", "solved", "first plan", "SoC / bound", "learning s", "wall s", "peak GB", "method",
            "lacam3 first (C++), this run", "lacam3, the issue", "target")
    rows = []
    for inst in INSTANCES:
        r = res["instances"].get(inst.name)
        if r is None:
            continue
        f, lacam3 = r["fleet"], r["lacam3"]
        st = f.get("stats", {})
        ratio = f"{f['sum_of_costs'] / f['lower_bound']:.4f}" if f.get("solved") and f.get("lower_bound") else "-"
        first = (f"{st['first_sum_of_costs'] / f['lower_bound']:.4f} at "
                 f"{f['learning_seconds'] + st['first_seconds']:.1f} s" if "first_sum_of_costs" in st else "-")
        if lacam3 is None:
            peer_text = "not run ($FLEET_LACAM3 unset)"
        elif lacam3["solved"]:
            mem = f", {lacam3['peak_gb']:.2f} GB" if lacam3.get("peak_gb") is not None else ""
            peer_text = f"{lacam3['ratio']:.4f} in {lacam3['seconds']:.1f} s{mem}"
        else:
            peer_text = f"not solved ({lacam3.get('reason', '')[:60]})"
        rows.append((inst.name, "yes" if f.get("solved") else "NO", first, ratio,
                     f"{f.get('learning_seconds', 0):.1f}", f"{f.get('wall_seconds', 0):.1f}",
                     f"{f.get('peak_gb', 0):.2f}", str(st.get("method", "-")), peer_text, inst.issue_peer,
                     (f"<= {inst.ratio:g} x, " if inst.ratio else "solved, ") + f"<= {inst.seconds:g} s"))
    print("one-shot MAPF at scale: RouteTable(w).learn(goals), then Scheduler(w, table).solve(starts, goals, "
          "time_limit=target - learning, improve=...)")
    print(f"improve: {IMPROVE_SHARE:g} x the time left after learning where the target is a ratio, 0 (the first "
          "plan) where it is 'solved'")
    print("first plan: its SoC / bound at its wall time (learning included); wall s: learning + planning in a "
          "child process limited to 4 GB of address space; peak GB: its peak resident memory")
    print("lacam3: its first solution (--no-star) on the same .scen files, in this run (killed above 4 GB resident; "
          "no address-space cap: its threads' stacks do not fit in one); the issue's figures beside it\n")
    print_columns(head, rows)
    print()
    print_verdicts(targets(res), "; --quick: part of the instances" if res["quick"] else "")
    for note in res["skipped"]:
        print(f"skipped: {note}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 1,000 and 2,000, den520d and maze only")
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    add_markdown(ap)
    ap.add_argument("--worker", nargs=5, metavar=("MAP", "SCEN", "N", "SECONDS", "SHARE"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        m, s, n, secs, share = args.worker
        worker(m, s, int(n), float(secs), float(share))
        return 0
    res: dict[str, Any] = {"quick": args.quick, "instances": {}, "skipped": []}
    with tempfile.TemporaryDirectory() as tmp:
        for inst in INSTANCES:
            if args.quick and inst.name not in QUICK:
                continue
            if not inst.map_path.is_file():
                where = "../shared/maps" if inst.map_path.parent == MAPS_DIR else "$FLEET_PEER_MAPS"
                res["skipped"].append(f"{inst.name}: {inst.map_path} is absent (needs {where})")
                log(f"skipping {inst.name}: {inst.map_path} is absent")
                continue
            scen = (random_scen(inst.map_path, inst.n, int(inst.scen.split(":")[1]), Path(tmp))
                    if inst.scen.startswith("random:") else Path(inst.scen))
            log(f"{inst.name}: fleet ...")
            fleet = run_fleet(inst, scen)
            if fleet.get("error"):
                print(f"CORRECTNESS FAILURE: {inst.name}: {fleet['error']}", file=sys.stderr)
                return 1
            log(f"{inst.name}: lacam3 ...")
            res["instances"][inst.name] = {"fleet": fleet, "lacam3": run_lacam3(inst, scen)}
    if not res["instances"]:
        print("bench/oneshot.py: no maps found (../shared/maps/ and $FLEET_PEER_MAPS); skipping")
        return 0
    return finish(res, targets(res), print_table, args.json, args.markdown)


if __name__ == "__main__":
    sys.exit(main())
