"""Benchmark: learned routes on demand (``fleet.planners.routes.RouteTable``) at real-warehouse scale.

What it measures, in one run:

1. One goal's slice of ``warehouse-20-40-10-2-1.map`` (123 x 321, 22,599
   passable cells, 10,356 endpoints), learned and certified: the time of
   ``RouteTable.rows([goal])`` for 200 random endpoints (seeded), each the
   first request for that goal, median and max. Target: median <= 20 ms.
2. Every endpoint of that map learned ahead, as ``fleet train --map
   ../shared/maps/warehouse-20-40-10-2-1.map --goals endpoints --until-optimal
   --out FILE`` does it: the whole command is run and timed (wall clock, in
   a child process, with its peak memory). Target: <= 120 s. The issue's
   figure for the dense table it replaces: it failed for lack of memory
   ("Unable to allocate 3.49 GiB"); the dense sweep on the smaller
   ``warehouse-10-20-10-2-1`` (2,776 endpoints) took 170 s and 1.36 GB, and
   ``--baseline`` runs that here for the side-by-side figure (about 3 minutes).
3. The LoRR 2023 ``warehouse_large`` map (140 x 500, 38,586 passable cells):
   a table with the default memory cap (1 GiB) asked, one step at a time, for
   the routes of every one of its 25,602 task locations (``S`` and ``E``
   cells), in a child process whose peak memory (``ru_maxrss``) is read.
   Target: peak memory < 2 GB.
4. Correctness: the learned routes of 30 sampled goals on each map equal
   networkx BFS distances on a graph built from the map text (never through
   the project's parser); a mismatch is a correctness failure (exit 1).

Needs ``../shared/maps/`` and ``../shared/lorr/`` beside the repository
(each part is skipped, with a message, when its folder is absent).

Run from the repository root::

    python bench/routes.py            # about half a minute
    python bench/routes.py --baseline # also the dense sweep on warehouse-10-20 (about 3 more minutes)
    python bench/routes.py --json
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import networkx as nx
import numpy as np
from _oracle import grid_graph  # bench/ is on sys.path when a script in it runs
from _report import add_markdown, finish, print_verdicts

from fleet.envs.maps import read_map
from fleet.planners.routes import RouteTable

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
BIG = SHARED / "maps" / "warehouse-20-40-10-2-1.map"
MID = SHARED / "maps" / "warehouse-10-20-10-2-1.map"
LARGE = SHARED / "lorr" / "2023" / "maps" / "warehouse_large.map"
ONE_GOAL_MS, ALL_SECONDS, LARGE_GB = 20.0, 120.0, 2.0
ISSUE = {"dense warehouse-10-20 (2,776 goals)": "170 s, 1.36 GB", "dense warehouse-20-40": "out of memory (3.49 GiB)"}
TIMEOUT = 900

_TOUCH_ALL = """
import resource, sys, time
import numpy as np
from fleet.envs.maps import Kind, read_map
from fleet.planners.routes import RouteTable
w = read_map(sys.argv[1])
table = RouteTable(w)
locations = np.flatnonzero(w.kind_of == Kind.ENDPOINT)
t0 = time.perf_counter()
for k in range(0, len(locations), 500):  # 500 new goals a step, as a fleet's tasks would name them
    table.rows(locations[k:k + 500])
print(len(locations), time.perf_counter() - t0, table.stats["evicted"], table.held,
      resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
"""


def check_against_bfs(path: Path, table: RouteTable, rng: np.random.Generator, k: int = 30) -> int:
    """Compare ``k`` random goals' learned lengths with networkx BFS; returns the mismatches."""
    g = grid_graph(path.read_text())
    w = table.warehouse
    bad = 0
    for gid in rng.choice(w.n_cells, k, replace=False).tolist():
        d = nx.single_source_shortest_path_length(g, w.cell(gid))
        want = np.full(w.n_cells, table.unreachable, dtype=np.int64)
        for cell, dist in d.items():
            want[w.index[cell]] = dist
        bad += int((table.cost(gid).astype(np.int64) != want).sum())
    return bad


def child(argv: list[str], code: str | None = None) -> tuple[str, float, float]:
    """Run a command (or ``python -c code``) from the repository root: (stdout, wall s, peak GB)."""
    cmd = [sys.executable, "-c", code, *argv] if code is not None else argv
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT, check=True).stdout
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return out, wall, max(peak, before) * 1024 / 1e9


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", action="store_true", help="also time the dense sweep on warehouse-10-20")
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    add_markdown(ap)
    args = ap.parse_args()
    res: dict = {"issue": ISSUE}
    targets = []
    failures = 0
    if not BIG.exists():
        print(f"skipped parts 1, 2 and 4: {BIG} is absent (the benchmark maps live in ../shared/maps)")
    else:
        w = read_map(BIG)
        RouteTable(w).rows([0])  # compile (numba's cache) outside the timings
        rng = np.random.default_rng(0)
        goals = rng.choice(w.endpoint_ids, 200, replace=False)
        table = RouteTable(w)
        ms = []
        for g in goals.tolist():
            t0 = time.perf_counter()
            table.rows([g])
            ms.append(1000 * (time.perf_counter() - t0))
        res["one_goal_ms"] = {"median": float(np.median(ms)), "max": float(max(ms)), "goals": len(ms),
                              "cells": w.n_cells}
        targets.append((f"one goal of warehouse-20-40 <= {ONE_GOAL_MS:g} ms (median of 200)",
                        res["one_goal_ms"]["median"] <= ONE_GOAL_MS, f"{res['one_goal_ms']['median']:.2f} ms"))
        failures += check_against_bfs(BIG, table, rng)
        with tempfile.TemporaryDirectory() as tmp:
            out, wall, peak = child(["fleet", "train", "--map", str(BIG), "--goals", "endpoints", "--until-optimal",
                                     "--out", f"{tmp}/w.npz", "--json"])
        info = json.loads(out)
        res["train_all"] = {"goals": info["goals"], "wall_seconds": wall, "learning_seconds": info["seconds"],
                            "peak_gb": peak}
        targets.append((f"fleet train, all {info['goals']} endpoints <= {ALL_SECONDS:g} s", wall <= ALL_SECONDS,
                        f"{wall:.1f} s wall ({info['seconds']:.1f} s learning), {peak:.2f} GB peak"))
        if args.baseline and MID.exists():
            with tempfile.TemporaryDirectory() as tmp:
                _, wall, peak = child(["fleet", "train", "--map", str(MID), "--goals", "endpoints", "--until-optimal",
                                       "--mode", "sweep", "--out", f"{tmp}/d.npz"])
                _, wall2, peak2 = child(["fleet", "train", "--map", str(MID), "--goals", "endpoints",
                                         "--until-optimal", "--out", f"{tmp}/r.npz"])
            res["baseline_warehouse_10_20"] = {"dense_sweep_s": wall, "dense_sweep_gb": peak,
                                               "prioritised_s": wall2, "prioritised_gb": peak2}
    if not LARGE.exists():
        print(f"skipped part 3: {LARGE} is absent (the LoRR problems live in ../shared/lorr)")
    else:
        out, _, _ = child([str(LARGE)], code=_TOUCH_ALL)
        n, seconds, evicted, held, rss = out.split()
        gb = int(rss) / 1e9
        res["warehouse_large_all_locations"] = {"goals": int(n), "seconds": float(seconds), "evicted": int(evicted),
                                                "held_at_end": int(held), "peak_gb": gb}
        targets.append((f"warehouse_large, all {int(n)} task locations, default cap: peak < {LARGE_GB:g} GB",
                        gb < LARGE_GB, f"{gb:.2f} GB ({float(seconds):.1f} s, {int(evicted)} evicted)"))
        failures += check_against_bfs(LARGE, RouteTable(read_map(LARGE)), np.random.default_rng(1))
    res["bfs_mismatches"] = failures

    def table_(r: dict) -> None:
        if "one_goal_ms" in r:
            o = r["one_goal_ms"]
            print(f"one goal ({o['cells']} cells): median {o['median']:.2f} ms, max {o['max']:.2f} ms, "
                  f"{o['goals']} goals")
        if "train_all" in r:
            t = r["train_all"]
            print(f"fleet train, {t['goals']} endpoints: {t['wall_seconds']:.1f} s wall, {t['peak_gb']:.2f} GB peak")
        if "baseline_warehouse_10_20" in r:
            b = r["baseline_warehouse_10_20"]
            print(f"warehouse-10-20, 2,776 endpoints: dense sweep {b['dense_sweep_s']:.1f} s / "
                  f"{b['dense_sweep_gb']:.2f} GB; prioritised {b['prioritised_s']:.1f} s / "
                  f"{b['prioritised_gb']:.2f} GB")
        if "warehouse_large_all_locations" in r:
            t = r["warehouse_large_all_locations"]
            print(f"warehouse_large, {t['goals']} locations: {t['seconds']:.1f} s, {t['evicted']} evicted, "
                  f"{t['peak_gb']:.2f} GB peak")
        print(f"the issue's figures for the dense table: {r['issue']}")
        print(f"routes differing from networkx BFS: {r['bfs_mismatches']}")
        print()
        print_verdicts(targets)

    finish(res, targets, table_, args.json, args.markdown)
    if failures:
        print(f"correctness failure: {failures} route lengths differ from BFS", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
