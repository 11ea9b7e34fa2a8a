"""Benchmark: LaCAM (``fleet.planners.lacam``) against lacam3 (C++) on large MovingAI instances.

What it measures: how long ``lacam`` takes to its plan, and the plan's sum of
costs against the BFS lower bound, beside lacam3 (Okumura, AAMAS 2024) run on
the same instances on this machine in the same run.

Instances:

- ``maze-128-128-1.map`` (one-cell corridors), 100 robots; ``den520d.map``,
  100 and 1000 robots: starts and goals drawn uniformly without repeats from
  the map's largest connected component (``numpy.random.default_rng(0)``,
  starts first, then goals); they are written as ``.scen`` files for lacam3;
- ``warehouse-20-40-10-2-2.map`` with the first 1000 and 4000 agents of
  ``warehouse-20-40-10-2-2-10000agents-1.scen`` (``../shared/maps/``).

Protocol, per instance:

- the distance pool (one BFS row per distinct goal, uint16 or int32) is
  built by a numba BFS in this script and timed on its own ("BFS s"); eight
  of its rows are checked against networkx BFS on a graph built from the map
  text alone;
- ``lacam(w.neighbors, starts, goals, pool, rows, deadline=now + 30, seed=k)``
  for k = 0 .. ``--runs`` - 1, once with ``refine=0`` (LaCAM's first solution,
  what lacam3 ``--no-star`` returns) and once with the default ``refine``
  (the first solution plus 65,536 robot-steps of LaCAM*); "s" is the wall
  time of the call alone (numba's compile or cache load is done before, on a
  tiny instance, and reported once);
- lacam3 ``-t 30 -s k``: ``--no-star`` (its first solution, with its default
  SUO and ten PIBT runs per step on two threads), ``--no-star --no-scatter
  --pibt-num 1 --no-multi-thread`` (the same algorithm as ours: LaCAM, PIBT
  with swaps, parent rewriting) and, once, its default anytime LaCAM* (which
  uses the whole 30 s; its first-solution time is reported beside its final
  cost). lacam3's seconds (its ``comp_time``) include building its distance
  table, so compare them with our s + BFS s;
- figures are medians over the runs with min..max; the sum of costs counts
  each robot's last arrival at its goal (lacam3's definition too).

Every plan of ours is checked here, independently of ``fleet.planners.lacam``: cells
on the map text, moves to 4-neighbours or waits, no two robots in one cell,
no two exchanging cells, starts and goals (vectorised, every run); the seed-0
plan of each mode also goes through ``fleet.planners.validate.validate_paths``.
lacam3's lower bound must equal ours (same instance). A failure prints
``CORRECTNESS FAILURE`` and exits 1.

Targets: maze-128-128-1 with 100 robots solved in at most 3 s (median, first
solution); every instance solved within 10 s (the budget of ``fleet plan``).
A miss prints ``MISSED`` and the script still exits 0.

Needs: numpy, numba, networkx, the project; ``../shared/maps/`` for the
warehouse map and scenario; the peers, found only through environment
variables:

- ``FLEET_PEER_MAPS``: a folder with ``maze-128-128-1.map`` and
  ``den520d.map`` (from lacam3's ``scripts/map/``);
- ``FLEET_LACAM3``: the lacam3 binary;
- ``FLEET_PEERS_SCEN`` (optional): where the random instances are written
  for lacam3 (default: a new temporary folder).

Without the maps it says so, naming the variable, and exits 0; without the
binary it runs ours only. Building lacam3 (commit 1a269b7 of
github.com/Kei18/lacam3, with its submodule p-ranav/argparse at 69dabd8 in
``third_party/argparse``), in folders of your choosing (LACAM3_SRC, MAPS)::

    git clone --recursive https://github.com/Kei18/lacam3.git LACAM3_SRC   (or a snapshot, and argparse's)
    bash bench/peers/build_lacam3.sh LACAM3_SRC [ARGPARSE_SRC]
    mkdir -p MAPS && cp LACAM3_SRC/scripts/map/{maze-128-128-1,den520d}.map MAPS/
    export FLEET_LACAM3=LACAM3_SRC/build/main FLEET_PEER_MAPS=MAPS

Run from the repository root::

    python bench/lacam.py             # five instances, 3 runs each (about 6 minutes, most of it lacam3)
    python bench/lacam.py --quick     # maze and den520d N=100, 1 run, no lacam3 default run
    python bench/lacam.py --runs 5 --json
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx
import numba
import numpy as np
from _oracle import OBSTACLES, grid_graph, map_rows  # bench/ is on sys.path when a script in it runs

# bench/ is on sys.path when a script in it runs
from _report import add_markdown, finish, missing_peer, peer, print_columns, print_verdicts, spread

from fleet.envs.maps import Warehouse, read_map
from fleet.envs.scenarios import read_scen
from fleet.planners.lacam import lacam
from fleet.planners.validate import PlanError, validate_paths

ROOT = Path(__file__).resolve().parents[1].parent
PEERS_MAPS = peer("FLEET_PEER_MAPS") or Path("FLEET_PEER_MAPS-is-not-set")  # MovingAI maps beyond ../shared/maps
LACAM3 = peer("FLEET_LACAM3")  # lacam3 binary (bench/peers/build_lacam3.sh), None where unset
_SCEN: list[Path] = []


def scen_dir() -> Path:
    """Where the random instances are written for lacam3: ``$FLEET_PEERS_SCEN``, else a new temporary folder."""
    if not _SCEN:
        given = os.environ.get("FLEET_PEERS_SCEN", "").strip()
        _SCEN.append(Path(given).expanduser() if given else Path(tempfile.mkdtemp(prefix="fleet-lacam-")))
        _SCEN[0].mkdir(parents=True, exist_ok=True)
    return _SCEN[0]
SHARED_MAPS = ROOT / "shared" / "maps"
TIME_LIMIT = 30.0  # seconds, ours and lacam3's
RUNS = 3
MAZE_TARGET = 3.0  # seconds, maze-128-128-1 N=100, first solution (median)
BUDGET = 10.0  # seconds: every instance solved within the budget of ``fleet plan``
PEER_MODES = {
    "first": ["--no-star"],
    "like ours": ["--no-star", "--no-scatter", "--pibt-num", "1", "--no-multi-thread"],
    "default": [],
}


@dataclass(frozen=True)
class Instance:
    map_path: Path
    n: int
    scen: Path | None  # None: random starts and goals, seed 0

    @property
    def name(self) -> str:
        return f"{self.map_path.stem} N={self.n}"


def instances() -> list[Instance]:
    wh = SHARED_MAPS / "warehouse-20-40-10-2-2.map"
    wh_scen = SHARED_MAPS / "warehouse-20-40-10-2-2-10000agents-1.scen"
    return [
        Instance(PEERS_MAPS / "maze-128-128-1.map", 100, None),
        Instance(PEERS_MAPS / "den520d.map", 100, None),
        Instance(PEERS_MAPS / "den520d.map", 1000, None),
        Instance(wh, 1000, wh_scen),
        Instance(wh, 4000, wh_scen),
    ]


class CorrectnessError(Exception):
    """A plan that breaks a rule, or a figure that an independent check does not confirm."""


def log(msg: str) -> None:
    """Progress on stderr, so that ``--json`` output stays one object."""
    print(msg, file=sys.stderr, flush=True)


def med(xs: list[float]) -> dict[str, float]:
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs)}


# -------------------------------------------------------------- instances
@numba.njit(cache=True)
def _bfs_pool(nbrs, goals, out):
    """``out[k, c]``: BFS distance from cell ``c`` to ``goals[k]`` (the dtype's max if unreachable)."""
    n = nbrs.shape[0]
    queue = np.empty(n, np.int64)
    far = np.iinfo(out.dtype).max
    for k in range(goals.size):
        row = out[k]
        row[:] = far
        row[goals[k]] = 0
        queue[0] = goals[k]
        head, tail = 0, 1
        while head < tail:
            c = queue[head]
            head += 1
            for a in range(4):
                u = nbrs[c, a]
                if u != n and u != c and row[u] == far:
                    row[u] = row[c] + 1
                    queue[tail] = u
                    tail += 1


def distance_pool(w: Warehouse, goal_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(pool, rows)`` in the route tables' contract: one row per distinct goal."""
    uniq, rows = np.unique(goal_ids, return_inverse=True)
    dtype = np.uint16 if w.n_cells < np.iinfo(np.uint16).max else np.int32
    pool = np.empty((len(uniq), w.n_cells), dtype)
    _bfs_pool(np.ascontiguousarray(w.neighbors), uniq.astype(np.int64), pool)
    return pool, rows.astype(np.int32)


def random_agents(w: Warehouse, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Starts, then goals, uniformly without repeats from the largest connected component."""
    labels = w.components()
    cells = np.flatnonzero(labels == np.bincount(labels).argmax())
    rng = np.random.default_rng(seed)
    return rng.choice(cells, n, replace=False), rng.choice(cells, n, replace=False)


def write_scen(w: Warehouse, starts: np.ndarray, goals: np.ndarray, path: Path) -> None:
    """A MovingAI ``.scen`` for lacam3 (x = column, y = row)."""
    lines = ["version 1"]
    for s, g in zip(starts.tolist(), goals.tolist(), strict=True):
        (sr, sc), (gr, gc) = w.cell(s), w.cell(g)
        lines.append(f"0\t{w.name}.map\t{w.width}\t{w.height}\t{sc}\t{sr}\t{gc}\t{gr}\t0")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


# ------------------------------------------------------------------ oracle
def text_cells(text: str) -> np.ndarray:
    """``(n_cells, 2)`` (row, col) of the passable cells in row-major order, from the text alone."""
    return np.array(
        [(r, c) for r, row in enumerate(map_rows(text)) for c, ch in enumerate(row) if ch not in OBSTACLES],
        dtype=np.int64,
    )


def check_configs(cells: np.ndarray, q: np.ndarray, starts: np.ndarray, goals: np.ndarray, what: str) -> None:
    """Vectorised plan rules on ``q`` (steps x robots cell ids), cells read from the map text."""
    if q.ndim != 2 or q.shape[1] != len(starts) or q.min() < 0 or q.max() >= len(cells):
        raise CorrectnessError(f"{what}: configurations of shape {q.shape} are not cell ids of the map")
    if not (np.array_equal(q[0], starts) and np.array_equal(q[-1], goals)):
        raise CorrectnessError(f"{what}: the plan does not run from the starts to the goals")
    pos = cells[q]
    jump = np.abs(np.diff(pos, axis=0)).sum(axis=2)
    if (jump > 1).any():
        t, i = np.argwhere(jump > 1)[0]
        raise CorrectnessError(f"{what}: robot {i} jumps between t={t} and t={t + 1}")
    srt = np.sort(q, axis=1)
    if (srt[:, 1:] == srt[:, :-1]).any():
        t = int(np.argwhere(srt[:, 1:] == srt[:, :-1])[0][0])
        raise CorrectnessError(f"{what}: two robots in one cell at t={t}")
    v = np.int64(len(cells))
    t = np.arange(len(q) - 1, dtype=np.int64)[:, None]
    a, b = q[:-1].astype(np.int64), q[1:].astype(np.int64)
    moved = a != b
    edge = ((t * v + a) * v + b)[moved]
    back = ((t * v + b) * v + a)[moved]
    if np.isin(back, edge).any():
        raise CorrectnessError(f"{what}: two robots exchange cells")


def arrivals(q: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """Each robot's last arrival at its goal (the step from which it stays there)."""
    away = q != goals[None, :]
    steps = np.arange(len(q))[:, None]
    return (np.where(away, steps, -1).max(axis=0) + 1).astype(np.int64)


# ------------------------------------------------------------------- runs
def run_ours(inst: Instance, runs: int, cache: dict) -> dict[str, Any]:
    w = read_map(inst.map_path)
    text = inst.map_path.read_text(encoding="utf-8")
    if inst.scen is None:
        starts, goals = random_agents(w, inst.n)
        scen = scen_dir() / f"{inst.map_path.stem}-random-{inst.n}-seed0.scen"
        write_scen(w, starts, goals, scen)
    else:
        agents = read_scen(inst.scen)[: inst.n]
        starts = np.array([w.cell_id(a.start) for a in agents])
        goals = np.array([w.cell_id(a.goal) for a in agents])
        scen = inst.scen
    starts, goals = starts.astype(np.int32), goals.astype(np.int32)
    if "bfs" not in cache:  # numba's compile or cache load of the BFS, not timed
        t1 = time.perf_counter()
        distance_pool(w, goals[:1])
        cache["bfs"] = time.perf_counter() - t1
    t0 = time.perf_counter()
    pool, rows = distance_pool(w, goals)
    bfs_s = time.perf_counter() - t0
    graph = grid_graph(text)
    cells = text_cells(text)
    for k in np.random.default_rng(1).choice(len(goals), min(8, len(goals)), replace=False).tolist():
        d = nx.single_source_shortest_path_length(graph, tuple(cells[goals[k]].tolist()))
        want = np.array([d.get((int(r), int(c)), np.iinfo(pool.dtype).max) for r, c in cells])
        if not np.array_equal(pool[rows[k]].astype(np.int64), want):
            raise CorrectnessError(f"{inst.name}: the BFS pool's row for robot {k} differs from networkx")
    bound = int(pool[rows, starts].astype(np.int64).sum())
    key = f"lacam, {pool.dtype} pool"
    if key not in cache:  # numba's compile or cache load, on a trivial instance, not timed
        t1 = time.perf_counter()
        lacam(w.neighbors, goals[:1], goals[:1], np.zeros((1, w.n_cells), pool.dtype), [0])
        cache[key] = time.perf_counter() - t1
    out: dict[str, Any] = {
        "map": inst.map_path.name,
        "n": inst.n,
        "cells": w.n_cells,
        "scen": str(scen),
        "bound": bound,
        "bfs_seconds": bfs_s,
        "pool": f"{pool.shape[0]} x {pool.shape[1]} {pool.dtype}",
    }
    for mode, refine in (("first", 0), ("refined", None)):
        kw = {} if refine is None else {"refine": refine}
        secs, socs, spans, solved = [], [], [], 0
        for k in range(runs):
            log(f"{inst.name}: ours, {mode}, seed {k} ...")
            t1 = time.perf_counter()
            q = lacam(w.neighbors, starts, goals, pool, rows, deadline=time.perf_counter() + TIME_LIMIT, seed=k, **kw)
            secs.append(time.perf_counter() - t1)
            if q is None:
                continue
            solved += 1
            check_configs(cells, q, starts, goals, f"{inst.name}, ours {mode}, seed {k}")
            if k == 0:
                paths = [list(map(tuple, cells[q[:, i]].tolist())) for i in range(inst.n)]
                try:
                    validate_paths(w, paths)
                except PlanError as exc:
                    raise CorrectnessError(f"{inst.name}, ours {mode}: validate_paths: {exc}") from None
            socs.append(int(arrivals(q, goals).sum()))
            spans.append(len(q) - 1)
        out[mode] = {
            "solved": solved,
            "runs": runs,
            "seconds": med(secs),
            "sum_of_costs": med(socs) if socs else None,
            "ratio": med([s / bound for s in socs]) if socs else None,
            "makespan": med(spans) if spans else None,
        }
    return out


def run_peer(inst: Instance, scen: str, flags: list[str], runs: int, bound: int) -> dict[str, Any] | str:
    """lacam3 on the instance, ``runs`` seeds; its figures from its log file."""
    res = []
    for k in range(runs):
        out = scen_dir() / "lacam3-result.txt"
        cmd = [
            str(LACAM3),
            "-m",
            str(inst.map_path),
            "-i",
            scen,
            "-N",
            str(inst.n),
            "-t",
            str(int(TIME_LIMIT)),
            "-s",
            str(k),
            "-o",
            str(out),
            "-l",
            *flags,
        ]
        log(f"{inst.name}: lacam3 {' '.join(flags) or '(default)'}, seed {k} ...")
        try:
            subprocess.run(cmd, check=True, capture_output=True, timeout=TIME_LIMIT + 60)
        except subprocess.TimeoutExpired:
            return f"killed after {TIME_LIMIT + 60:g} s"
        except subprocess.CalledProcessError as exc:
            return f"exit {exc.returncode}"
        kv = dict(line.split("=", 1) for line in out.read_text().splitlines() if "=" in line)
        if int(kv["soc_lb"]) != bound:
            raise CorrectnessError(f"{inst.name}: lacam3's lower bound {kv['soc_lb']} is not ours {bound}")
        res.append(kv)
    solved = [kv for kv in res if kv["solved"] == "1"]
    socs = [int(kv["soc"]) for kv in solved]
    return {
        "solved": len(solved),
        "runs": runs,
        "seconds": med([float(kv["comp_time"]) / 1000 for kv in res]),
        "first_seconds": med([float(kv["comp_time_initial_solution"]) / 1000 for kv in solved]) if solved else None,
        "first_ratio": med([int(kv["cost_initial_solution"]) / bound for kv in solved]) if solved else None,
        "sum_of_costs": med(socs) if socs else None,
        "ratio": med([s / bound for s in socs]) if socs else None,
    }


# ------------------------------------------------------------------ report
def targets(res: dict[str, Any]) -> list[tuple[str, bool, str]]:
    out = []
    for name, r in res["instances"].items():
        first = r["first"]
        ok = first["solved"] == first["runs"]
        if name == "maze-128-128-1 N=100":
            out.append(
                (
                    f"{name}: first solution <= {MAZE_TARGET:g} s",
                    ok and first["seconds"]["median"] <= MAZE_TARGET,
                    f"{first['seconds']['median']:.2f} s, {first['solved']} of {first['runs']} solved",
                )
            )
        out.append(
            (
                f"{name}: solved within {BUDGET:g} s",
                ok and first["seconds"]["max"] <= BUDGET,
                f"{first['solved']} of {first['runs']} solved, at most {first['seconds']['max']:.2f} s",
            )
        )
    return out


def ratio_text(x: dict[str, Any], key: str = "ratio") -> str:
    return spread(x[key]) if x.get(key) else "-"


def print_table(res: dict[str, Any]) -> None:
    head = ("instance", "solver", "solved", "SoC / bound", "seconds", "")
    rows = []
    for name, r in res["instances"].items():
        for mode, label in (("first", "ours, refine=0 (first solution)"), ("refined", "ours, default refine")):
            x = r[mode]
            rows.append(
                (
                    name if mode == "first" else "",
                    label,
                    f"{x['solved']} of {x['runs']}",
                    ratio_text(x),
                    spread(x["seconds"], ".2f"),
                    f"+ BFS {r['bfs_seconds']:.2f} s" if mode == "first" else "",
                )
            )
        for mode, x in r.get("lacam3", {}).items():
            label = f"lacam3 {' '.join(PEER_MODES[mode]) or '(default, anytime)'}"
            if isinstance(x, str):
                rows.append(("", label, x, "-", "-", ""))
            elif mode == "default":
                first = (
                    f"first {ratio_text(x, 'first_ratio')} at {spread(x['first_seconds'], '.2f')} s"
                    if x["solved"]
                    else ""
                )
                rows.append(
                    ("", label, f"{x['solved']} of {x['runs']}", ratio_text(x), spread(x["seconds"], ".2f"), first)
                )
            else:
                rows.append(
                    ("", label, f"{x['solved']} of {x['runs']}", ratio_text(x), spread(x["seconds"], ".2f"), "")
                )
    print(
        f"LaCAM on large MovingAI instances, seeds 0..{res['runs'] - 1}, median (min..max); time limit {TIME_LIMIT:g} s"
    )
    print("ours: the lacam(...) call alone, the distance pool (BFS) beside it; SoC: each robot's last arrival")
    print("lacam3: its comp_time, which includes building its distance table; the default (anytime) run is one seed")
    warm = ", ".join(f"{k}: {v:.2f} s" for k, v in res["numba_load_seconds"].items())
    print(f"numba compile or cache load before the runs ({warm}); lacam3: {res['lacam3']}\n")
    print_columns(head, rows)
    print()
    print_verdicts(targets(res), " (--quick)" if res["quick"] else "")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=RUNS, help=f"seeds per instance and mode (default {RUNS})")
    ap.add_argument("--quick", action="store_true", help="maze and den520d N=100, one run, no lacam3 default run")
    ap.add_argument("--no-peer", action="store_true", help="ours only")
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    add_markdown(ap)
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be positive")
    chosen = instances()
    if args.quick:
        chosen, args.runs = [i for i in chosen if i.n == 100], 1
    missing = sorted(
        {str(i.map_path) for i in chosen if not i.map_path.is_file()}
        | {str(i.scen) for i in chosen if i.scen is not None and not i.scen.is_file()}
    )
    if missing:
        where = missing_peer("FLEET_PEER_MAPS", "a folder with maze-128-128-1.map and den520d.map") \
            if PEERS_MAPS.name.endswith("-is-not-set") else f"{', '.join(missing)} absent; skipped"
        print(f"bench/lacam.py needs its maps (see its docstring): {where}")
        return 0
    peer = not args.no_peer and LACAM3 is not None and LACAM3.is_file() and os.access(LACAM3, os.X_OK)
    res: dict[str, Any] = {
        "runs": args.runs,
        "quick": args.quick,
        "time_limit": TIME_LIMIT,
        "lacam3": str(LACAM3) if peer else f"not run ({'--no-peer' if args.no_peer else '$FLEET_LACAM3 unset'})",
        "instances": {},
    }
    if not peer and not args.no_peer:
        log(f"bench/lacam.py: {missing_peer('FLEET_LACAM3', 'the lacam3 binary (bench/peers/build_lacam3.sh)')}; "
            "running ours only")
    cache: dict = {}
    try:
        for inst in chosen:
            r = run_ours(inst, args.runs, cache)
            if peer:
                modes = {k: v for k, v in PEER_MODES.items() if not (args.quick and k == "default")}
                r["lacam3"] = {
                    k: run_peer(inst, r["scen"], flags, 1 if k == "default" else args.runs, r["bound"])
                    for k, flags in modes.items()
                }
            res["instances"][inst.name] = r
    except CorrectnessError as exc:
        print(f"CORRECTNESS FAILURE: {exc}", file=sys.stderr)
        return 1
    res["numba_load_seconds"] = {str(k): v for k, v in cache.items()}
    return finish(res, targets(res), print_table, args.json, args.markdown)


if __name__ == "__main__":
    sys.exit(main())
