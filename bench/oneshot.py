"""Benchmark: one-shot planning at scale, ``fleet.planners.oneshot.Scheduler`` against lacam3.

What it measures: for each instance, the sum of costs of the plan against
the BFS lower bound (the sum of the robots' route lengths), and the wall time
*including* learning the routes.

Protocol, per instance:

- ``warehouse-20-40-10-2-2.map`` with the first N agents of
  ``warehouse-20-40-10-2-2-10000agents-1.scen`` (``../shared/maps/``), N =
  1,000 / 2,000 / 4,000 / 10,000; targets: solved with at most 1.003 / 1.01 /
  1.15 / 1.30 times the bound in at most 30 / 60 / 90 / 120 s and 4 GB;
- 100 random agents on every MovingAI map of ``$FLEET_PEER_MAPS`` (a folder
  of MovingAI maps, the MIT-licensed Kei18/lacam3 repository's
  ``scripts/map``: mazes, rooms, ``ht_*``, ``lak*``, ``w_woundedcoast``,
  cities, games, random and warehouse maps) whose largest connected part
  has room for them twice over (lacam3's toy maps, with a few cells, are
  named as skipped): starts and goals drawn without repeats from the largest
  connected part (``np.random.default_rng(seed)``), written as ``.scen``
  files to a temporary folder. The time limit is max(10 s, 10 x the time
  lacam3 takes to its first solution), capped at 120 s; targets: solved,
  the first plan within that limit, and over the maps, a geometric-mean sum
  of costs at most lacam3's (anytime, with the same limit);
- each run in its own process under a timeout and 4 GB (address space,
  ``resource.RLIMIT_AS``, and resident memory, watched; the peak reported):
  ``RouteTable(w).learn(goal ids)``, then ``Scheduler(w, table).solve(starts,
  goals, time_limit=..., improve=...)``, with the time limit the instance's
  less the learning, and improvement until 90 % of that (the first plan's
  figures are reported beside the final ones); every plan is checked by ``fleet.planners.validate.validate_paths``
  and its sum of costs recomputed from the paths;
- lacam3 (C++, ``$FLEET_LACAM3`` names its binary, built by
  ``bench/peers/build_lacam3.sh``, where set) runs on the same ``.scen``
  files in the same run, twice: its first solution (``--no-star``) and its
  anytime mode (LaCAM* with refinement) to the same time limit as fleet's,
  each killed at twice the limit (it writes its plan after the limit: 35 s
  at 10,000 agents) or above 4 GB of resident memory (an
  address-space cap refuses its threads' stacks); the issue's figures are
  printed beside it;
- each plan is also checked by ``independent_check`` below, which shares no
  code with the planner or ``fleet.planners.validate``: numpy over the
  padded paths (moves to a 4-neighbour on a free cell of the map text, no
  two robots in one cell, no swap);

Needs: numpy and the project; ``../shared/maps/`` beside the repository and
the peer maps (each part skips cleanly, with a message, when its maps are
absent).

Run from the repository root::

    python bench/oneshot.py              # everything (about 30 minutes)
    python bench/oneshot.py --quick      # N = 1,000 and 2,000, den520d and maze-128-128-1
    python bench/oneshot.py --json       # every figure as one JSON object
    python bench/oneshot.py --paths-memory   # what 10,000 paths take, as tuples and as PlanPaths
    python bench/oneshot.py --cores          # the first plan on one core against two
    python bench/oneshot.py --json --only N=10000 > b.json   # some instances again, then one table:
    python bench/oneshot.py --from-json a.json b.json --markdown docs/benchmarks/oneshot.md
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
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
from _report import add_markdown, finish, peer, print_columns, print_verdicts

ROOT = Path(__file__).resolve().parents[1]
MAPS_DIR = ROOT.parent / "shared" / "maps"
PEER_MAPS = peer("FLEET_PEER_MAPS") or Path("FLEET_PEER_MAPS-is-not-set")  # MovingAI maps beyond ../shared/maps
LACAM3 = peer("FLEET_LACAM3")  # lacam3 binary (bench/peers/build_lacam3.sh), None where unset
MEMORY = 4 << 30  # bytes: a run is killed above this resident memory; fleet's address space is capped there too
IMPROVE_SHARE = 0.9  # LNS until this share of the time left after learning (the rest: building, checking, writing)
SLACK = 30.0  # seconds over the target before a run is killed


@dataclass(frozen=True)
class Instance:
    """One benchmark instance and its targets."""

    map_path: Path
    scen: str  # a .scen path, or "random:SEED" for 100 agents drawn here
    n: int
    ratio: float | None  # target: at most this many times the bound (None: a MovingAI map, solved in time)
    seconds: float  # target wall time, learning included (also the time limit); MovingAI maps: the least one
    issue_peer: str  # lacam3's figure as the issue gives it

    @property
    def name(self) -> str:
        return f"{self.map_path.stem} N={self.n}"


WAREHOUSE = MAPS_DIR / "warehouse-20-40-10-2-2.map"
WAREHOUSE_SCEN = str(MAPS_DIR / "warehouse-20-40-10-2-2-10000agents-1.scen")
SCALE = (
    Instance(WAREHOUSE, WAREHOUSE_SCEN, 1000, 1.0016, 30.0, "1.003 in 9 s"),
    Instance(WAREHOUSE, WAREHOUSE_SCEN, 2000, 1.0075, 60.0, "1.012 in 27 s"),
    Instance(WAREHOUSE, WAREHOUSE_SCEN, 4000, 1.0401, 90.0, "1.229 in 45 s"),
    Instance(WAREHOUSE, WAREHOUSE_SCEN, 10000, 1.30, 120.0, "1.52 in 53 s"),
)
MOVINGAI_AGENTS = 100
MOVINGAI_SECONDS = 10.0  # the least time limit; 10 x lacam3's first solution where that is longer
MOVINGAI_CAP = 120.0
QUICK = ("warehouse-20-40-10-2-2 N=1000", "warehouse-20-40-10-2-2 N=2000", "den520d N=100", "maze-128-128-1 N=100")


def movingai_instances(skipped: list[str]) -> list[Instance]:
    """100 random agents on every map of ``$FLEET_PEER_MAPS`` with room for them twice over."""
    from fleet.envs.maps import read_map

    out = []
    for path in sorted(PEER_MAPS.glob("*.map")) if PEER_MAPS.is_dir() else []:
        if len(read_map(path).largest_component()) < 2 * MOVINGAI_AGENTS:
            skipped.append(f"{path.stem}: fewer than {2 * MOVINGAI_AGENTS} cells in its largest part")
            continue
        out.append(Instance(path, "random:0", MOVINGAI_AGENTS, None, MOVINGAI_SECONDS, "-"))
    return out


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


def run_child(cmd: list[str], timeout: float, memory: int | None,
              env: dict[str, str] | None = None) -> tuple[int | None, str, str, float, float]:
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
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, text=True, preexec_fn=limits, cwd=ROOT,
                                env=None if env is None else {**os.environ, **env})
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
def independent_check(map_text: str, paths) -> str:
    """"" when the paths (each ``(row, col)`` cells, all of one length) are a
    valid plan on the MovingAI map text, else what is wrong. Shares no code
    with fleet: the free cells come from the text ('.', 'G' and 'S' are
    passable), the checks are numpy over the whole plan at once."""
    lines = map_text.splitlines()
    start = next(k for k, ln in enumerate(lines) if ln.strip() == "map") + 1
    grid = np.array([[ch in ".GS" for ch in ln.rstrip("\n")] for ln in lines[start:] if ln], dtype=bool)
    if len(paths) == 0:
        return ""
    cells = np.empty((len(paths), len(paths[0]), 2), dtype=np.int32)  # (robots, steps, 2), robot by robot
    for i, p in enumerate(paths):
        cells[i] = p
    r, c = cells[..., 0], cells[..., 1]
    inside = (r >= 0) & (r < grid.shape[0]) & (c >= 0) & (c < grid.shape[1])
    if not inside.all() or not grid[r, c].all():
        return "a path leaves the free cells of the map"
    step = np.abs(np.diff(cells, axis=1)).sum(axis=2)
    if (step > 1).any():
        return "a path jumps more than one cell in a step"
    key = r.astype(np.int64) * grid.shape[1] + c  # (robots, steps)
    srt = np.sort(key, axis=0)
    if (srt[1:] == srt[:-1]).any():
        return "two robots share a cell at one time"
    # a swap: robot a goes u -> v while b goes v -> u; edges (min, max) shared by two movers in one step
    a, b = key[:, :-1], key[:, 1:]
    moving = a != b
    span = int(key.max()) + 1
    edge = np.where(moving, np.minimum(a, b) * span + np.maximum(a, b), -1 - np.arange(a.size).reshape(a.shape))
    se = np.sort(edge, axis=0)
    if (se[1:] == se[:-1]).any():
        return "two robots swap cells"
    return ""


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
        ok = ok or independent_check(Path(map_path).read_text(), plan.paths)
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
                      "digest": hashlib.sha256(b"".join(plan.paths.cell_ids(i).tobytes()
                                                        for i in range(len(plan.paths)))).hexdigest()[:16],
                      "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}))  # KiB on Linux


# -------------------------------------------------------------------- runs
def run_fleet(inst: Instance, scen: Path, seconds: float) -> dict[str, Any]:
    cmd = [sys.executable, __file__, "--worker", str(inst.map_path), str(scen), str(inst.n), str(seconds),
           str(IMPROVE_SHARE)]
    code, text, err, _, peak = run_child(cmd, seconds + SLACK, MEMORY)
    if code is None:
        return {"solved": False, "reason": f"killed after {seconds + SLACK:g} s"}
    lines = [ln for ln in text.splitlines() if ln.startswith("{")]
    if code != 0 or not lines:
        return {"solved": False, "reason": f"exit status {code}: {err.strip()[-300:]}"}
    res = json.loads(lines[-1])
    res["improve_share"] = IMPROVE_SHARE
    res["time_limit"] = seconds
    res["peak_gb"] = max(res["peak_gb"], peak)
    return res


def run_lacam3(inst: Instance, scen: Path, seconds: float, anytime: bool) -> dict[str, Any] | None:
    """lacam3 on the same instance (its first solution, or ``anytime`` to the
    time limit), or None without the binary."""
    if LACAM3 is None or not LACAM3.is_file():
        return None
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.txt"
        cmd = [str(LACAM3), "-m", str(inst.map_path), "-i", str(scen), "-N", str(inst.n),
               "-t", f"{seconds:g}", "-o", str(out), "-v", "0", *([] if anytime else ["--no-star"])]
        # lacam3 writes its plan after its time limit: 35 s more at 10,000 agents, so it has more slack
        timeout = seconds + max(SLACK, seconds)
        code, _, err, wall, peak = run_child(cmd, timeout, None)
        if code is None or not out.is_file():
            why = f"killed after {timeout:g} s" if code is None else f"exit status {code}: {err.strip()[-200:]}"
            return {"solved": False, "reason": why}
        fields = dict(re.findall(r"^(\w+)=(.*)$", out.read_text(), re.M))
    solved = fields.get("solved") == "1"
    soc, lb = int(fields.get("soc", 0)), int(fields.get("soc_lb", 0))
    return {"solved": solved, "ratio": soc / lb if solved and lb else None, "sum_of_costs": soc,
            "seconds": int(fields.get("comp_time", 0)) / 1000, "wall_seconds": wall, "time_limit": seconds,
            "peak_gb": peak}


def _first_wall(f: dict[str, Any]) -> float | None:
    st = f.get("stats", {})
    return f["learning_seconds"] + st["first_seconds"] if "first_seconds" in st else None


def geomean_vs_lacam3(res: dict[str, Any]) -> tuple[float | None, int]:
    """The geometric mean over the MovingAI maps of fleet's sum of costs over
    lacam3's anytime one, where both solved, and how many maps that is."""
    logs = []
    for r in res["instances"].values():
        f, l3 = r["fleet"], r.get("lacam3_anytime")
        if r.get("kind") == "map" and f.get("solved") and l3 and l3.get("solved") and l3["sum_of_costs"]:
            logs.append(np.log(f["sum_of_costs"] / l3["sum_of_costs"]))
    return (float(np.exp(np.mean(logs))) if logs else None), len(logs)


def targets(res: dict[str, Any]) -> list[tuple[str, bool, str]]:
    out = []
    for name, r in res["instances"].items():
        f, any3 = r["fleet"], r.get("lacam3_anytime")
        limit = f.get("time_limit", r["seconds"])
        ratio = f["sum_of_costs"] / f["lower_bound"] if f.get("solved") and f.get("lower_bound") else None
        figure = (f"{ratio:.4f} x bound" if ratio is not None else f"not solved ({f.get('reason', '')})")
        if r["kind"] == "scale":
            out.append((f"{name}: solved, <= {r['ratio']:g} x bound", ratio is not None and ratio <= r["ratio"],
                        figure))
            wall = f.get("wall_seconds")
            out.append((f"{name}: <= {limit:g} s wall, learning included",
                        bool(f.get("solved")) and wall is not None and wall <= limit,
                        f"{wall:.1f} s" if wall is not None else "-"))
            first3 = r.get("lacam3_first")
            if any3 is not None:
                # lacam3's best within the limit: its anytime plan, or its first where that is better or the only one
                got = [x["ratio"] for x in (any3, first3) if x and x.get("solved") and x["seconds"] <= limit]
                peer_ratio = min(got, default=None)
                out.append((f"{name}: better than lacam3 (anytime, or its first solution) at {limit:g} s",
                            ratio is not None and (peer_ratio is None or ratio < peer_ratio),
                            f"{figure} against {peer_ratio:.4f}" if peer_ratio else f"{figure}, lacam3 not solved"))
        else:
            first = _first_wall(f)
            out.append((f"{name}: solved, first plan within {limit:g} s", bool(f.get("solved")) and first is not None
                        and first <= limit, f"{first:.1f} s" if first is not None else figure))
        out.append((f"{name}: <= 4 GB", f.get("peak_gb", 99) <= 4.0, f"{f.get('peak_gb', 0):.2f} GB peak"))
    gm, k = geomean_vs_lacam3(res)
    if gm is not None:
        out.append((f"MovingAI maps: geometric-mean sum of costs <= lacam3 anytime's ({k} maps)", gm <= 1.0,
                    f"{gm:.4f} x lacam3's"))
    return out


def _peer(r: dict[str, Any] | None) -> str:
    if r is None:
        return "not run ($FLEET_LACAM3 unset)"
    if r["solved"]:
        return f"{r['ratio']:.4f} in {r['seconds']:.1f} s, {r['peak_gb']:.2f} GB"
    return f"not solved ({r.get('reason', '')[:60]})"


def print_table(res: dict[str, Any]) -> None:
    head = ("instance", "limit s", "solved", "first plan", "SoC / bound", "learning s", "wall s", "peak GB",
            "method", "lacam3 first", "lacam3 anytime, same limit", "lacam3, the issue")
    rows = []
    for name, r in res["instances"].items():
        f = r["fleet"]
        st = f.get("stats", {})
        ratio = f"{f['sum_of_costs'] / f['lower_bound']:.4f}" if f.get("solved") and f.get("lower_bound") else "-"
        first = (f"{st['first_sum_of_costs'] / f['lower_bound']:.4f} at {_first_wall(f):.1f} s"
                 if "first_sum_of_costs" in st else "-")
        rows.append((name, f"{f.get('time_limit', r['seconds']):g}", "yes" if f.get("solved") else "NO", first, ratio,
                     f"{f.get('learning_seconds', 0):.1f}", f"{f.get('wall_seconds', 0):.1f}",
                     f"{f.get('peak_gb', 0):.2f}", str(st.get("method", "-")), _peer(r.get("lacam3_first")),
                     _peer(r.get("lacam3_anytime")), r["issue_peer"]))
    print("one-shot MAPF at scale: RouteTable(w).learn(goals), then Scheduler(w, table).solve(starts, goals, "
          f"time_limit=limit - learning, improve={IMPROVE_SHARE:g} x that)")
    print("limit: the target's wall time (warehouse), or max(10 s, 10 x lacam3's first solution) capped at 120 s "
          "(MovingAI maps, 100 random agents); first plan: its SoC / bound at its wall time, learning included")
    print("wall s: learning + planning in a child process limited to 4 GB of address space; peak GB: its peak "
          "resident memory")
    print("lacam3 on the same .scen files in this run: first solution (--no-star), and anytime to the same limit "
          "(killed above 4 GB resident; no address-space cap: its threads' stacks do not fit in one)\n")
    for command in res.get("runs", []):
        print(f"run: {command}")
    print_columns(head, rows)
    print()
    print_verdicts(targets(res), "; --quick: part of the instances" if res["quick"] else "")
    for note in res["skipped"]:
        print(f"skipped: {note}")


def cores(sizes: tuple[int, ...] = (2000, 4000), repeats: int = 3) -> None:
    """The first plan (``improve=0``) on one core and on two
    (``NUMBA_NUM_THREADS``), alternating, ``repeats`` times each: the median
    planning seconds, their ratio, and whether the plans are the same."""
    import statistics

    if not WAREHOUSE.is_file():
        print(f"bench/oneshot.py --cores: {WAREHOUSE} is absent (needs ../shared/maps); skipping")
        return
    print("first plan (prioritised planning, no improvement) on warehouse-20-40-10-2-2, one core against two, "
          f"alternating, {repeats} runs each: median planning seconds (learning apart)")
    for n in sizes:
        secs: dict[int, list[float]] = {1: [], 2: []}
        digests = set()
        for _ in range(repeats):
            for threads in (1, 2):
                cmd = [sys.executable, __file__, "--worker", str(WAREHOUSE), WAREHOUSE_SCEN, str(n), "600", "0"]
                code, text, err, _, _ = run_child(cmd, 600 + SLACK, MEMORY, {"NUMBA_NUM_THREADS": str(threads)})
                lines = [ln for ln in text.splitlines() if ln.startswith("{")]
                if code != 0 or not lines:
                    print(f"N={n}, {threads} thread(s): exit status {code}: {err.strip()[-300:]}")
                    return
                r = json.loads(lines[-1])
                secs[threads].append(r["planning_seconds"])
                digests.add((r["sum_of_costs"], r["digest"]))
        one, two = statistics.median(secs[1]), statistics.median(secs[2])
        print(f"  N={n}: one core {one:.2f} s, two {two:.2f} s: {one / two:.2f}x; "
              f"{'the same plan' if len(digests) == 1 else 'DIFFERENT plans'} on both "
              f"(runs: {', '.join(f'{x:.2f}' for x in secs[1])} / {', '.join(f'{x:.2f}' for x in secs[2])})")


def paths_memory(n: int = 10000, makespan: int = 483, seed: int = 0) -> None:
    """What a plan's paths take: tuples of ``(row, col)`` tuples padded to the
    makespan (how ``Plan.paths`` was held) against ``PlanPaths``, for ``n``
    random paths on warehouse-20-40-10-2-2 whose arrivals are drawn between
    180 and the makespan (the 10,000-agent plan's mean arrival is 356)."""
    import tracemalloc

    from fleet.envs.maps import read_map
    from fleet.planners.oneshot import PlanPaths

    if not WAREHOUSE.is_file():
        print(f"bench/oneshot.py --paths-memory: {WAREHOUSE} is absent (needs ../shared/maps); skipping")
        return
    w = read_map(WAREHOUSE)
    rng = np.random.default_rng(seed)
    lens = rng.integers(180, makespan + 1, size=n)
    paths = [rng.integers(0, w.n_cells, size=int(k)).astype(np.int32) for k in lens]
    tracemalloc.start()
    old = tuple(tuple(map(tuple, w.cells[np.concatenate([p, np.full(makespan + 1 - len(p), p[-1])])].tolist()))
                for p in paths)
    before = tracemalloc.get_traced_memory()[0]
    del old
    tracemalloc.stop()
    tracemalloc.start()
    new = PlanPaths.of(paths, makespan, w.cells)
    now = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    print(f"{n} paths, makespan {makespan}, mean arrival {lens.mean():.0f} (tracemalloc): tuples of tuples "
          f"{before / 2**20:.0f} MiB, PlanPaths {now / 2**20:.1f} MiB ({len(new)} paths)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 1,000 and 2,000, den520d and maze only")
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    ap.add_argument("--only", nargs="+", metavar="TEXT", help="only the instances whose names contain one of these")
    add_markdown(ap)
    ap.add_argument("--worker", nargs=5, metavar=("MAP", "SCEN", "N", "SECONDS", "SHARE"), help=argparse.SUPPRESS)
    ap.add_argument("--paths-memory", action="store_true", help="only measure what a 10,000-robot plan's paths take")
    ap.add_argument("--cores", action="store_true", help="only time the first plan on one core against two")
    ap.add_argument("--from-json", nargs="+", type=Path, metavar="RUN.json",
                    help="run nothing: print the table of earlier --json runs, an instance of a later file "
                         "replacing the same one of an earlier file")
    args = ap.parse_args(argv)
    if args.paths_memory:
        paths_memory()
        return 0
    if args.cores:
        cores()
        return 0
    if args.worker:
        m, s, n, secs, share = args.worker
        worker(m, s, int(n), float(secs), float(share))
        return 0
    given = argv if argv is not None else sys.argv[1:]
    res: dict[str, Any] = {"quick": args.quick, "instances": {}, "skipped": [],
                           "command": " ".join(["python bench/oneshot.py", *given])}
    if args.from_json:
        for path in args.from_json:
            old = json.loads(path.read_text())
            res["instances"].update(old["instances"])
            res["skipped"] = sorted(set(res["skipped"]) | set(old["skipped"]))
            res["quick"] = res["quick"] or old["quick"]
            res.setdefault("runs", []).append(old.get("command", f"python bench/oneshot.py --json > {path.name}"))
        return finish(res, targets(res), print_table, args.json, args.markdown)
    if not PEER_MAPS.is_dir():
        res["skipped"].append("MovingAI maps: $FLEET_PEER_MAPS is not a folder of maps (lacam3's scripts/map)")
    todo = [*SCALE, *movingai_instances(res["skipped"])]
    with tempfile.TemporaryDirectory() as tmp:
        for inst in todo:
            if args.quick and inst.name not in QUICK:
                continue
            if not inst.map_path.is_file():
                res["skipped"].append(f"{inst.name}: {inst.map_path} is absent (needs ../shared/maps)")
                log(f"skipping {inst.name}: {inst.map_path} is absent")
                continue
            if args.only and not any(k in inst.name for k in args.only):
                continue
            scen = (random_scen(inst.map_path, inst.n, int(inst.scen.split(":")[1]), Path(tmp))
                    if inst.scen.startswith("random:") else Path(inst.scen))
            kind = "scale" if inst.ratio is not None else "map"
            log(f"{inst.name}: lacam3 first ...")
            first3 = run_lacam3(inst, scen, inst.seconds if kind == "scale" else MOVINGAI_CAP, anytime=False)
            limit = inst.seconds
            if kind == "map" and first3 and first3.get("solved"):
                limit = min(MOVINGAI_CAP, max(MOVINGAI_SECONDS, 10 * first3["seconds"]))
            log(f"{inst.name}: fleet, {limit:g} s ...")
            fleet = run_fleet(inst, scen, limit)
            if fleet.get("error"):
                print(f"CORRECTNESS FAILURE: {inst.name}: {fleet['error']}", file=sys.stderr)
                return 1
            log(f"{inst.name}: lacam3 anytime, {limit:g} s ...")
            res["instances"][inst.name] = {
                "kind": kind, "ratio": inst.ratio, "seconds": inst.seconds, "issue_peer": inst.issue_peer,
                "fleet": fleet, "lacam3_first": first3,
                "lacam3_anytime": run_lacam3(inst, scen, limit, anytime=True),
            }
    if not res["instances"]:
        print("bench/oneshot.py: no maps found (../shared/maps/ and $FLEET_PEER_MAPS); skipping")
        return 0
    return finish(res, targets(res), print_table, args.json, args.markdown)


if __name__ == "__main__":
    sys.exit(main())
