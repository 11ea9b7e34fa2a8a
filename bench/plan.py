"""Benchmark: one-shot multi-robot planning, the scheduler against lacam3, ECBS and pypibt.

What it measures: for MovingAI MAPF instances, the cost of the scheduler's
plan against the BFS lower bound, and how long planning takes.

Protocol, per instance:

- ``warehouse-10-20-10-2-1.map`` with ``warehouse-10-20-10-2-1-even-1.scen``,
  the first N agents for N = 50, 100, 200, 400; and ``random-32-32-10.map``
  with ``random-32-32-10-random-1.scen``, the first 200 agents (robots move in
  4 directions or wait; MovingAI's octile lengths in the scenario are ignored);
- the shared route table learns the agents' goals ahead
  (``fleet.planners.routes.RouteTable(w).learn(goal ids)``, prioritised sweeping, as
  ``fleet plan`` does), timed on its own and reported as "training s";
- the first plan: ``Scheduler(w, table).solve(starts, goals, time_limit=30.0)``
  with the default ``improve=0.0``; "planning s" is the wall time around
  ``Scheduler(...)`` and ``solve``, training excluded;
- an anytime row, ``improve=4.5`` (the first plan, then large-neighbourhood
  search until 4.5 s from the start), for the instances whose first plan took
  less than 4.5 s.

Figures per row: solved, sum of costs (each robot's last arrival at its goal),
the BFS lower bound (``plan.lower_bound``, the sum of the robots' shortest
route lengths), sum of costs / bound, planning seconds, makespan. Beside them,
the peers' figures from the issue (measured on this machine by the issue's
author, not in this run): lacam3's first solution and ECBS w=1.5 (both C++)
and pypibt (Python).

Targets, judged on the first-plan row: solved and at most 1.03 x the bound
at N = 50, 100, 200; solved, at most 1.10 x the bound and at most 5 s at
N = 400; solved and at most 1.25 x the bound on random-32-32-10 at 200. A
missed target is printed as MISSED with its figure; the script still exits 0.

Correctness, checked independently of the scheduler, for every plan: the
paths pass ``fleet.planners.validate.validate_paths`` (moves to neighbours, free
cells, no vertex conflict, no swap) with the plan's makespan; every path
starts at its robot's start and, when solved, ends at its goal; the sum of
costs recomputed from the paths is the plan's; and the lower bound is
recomputed with networkx BFS on a 4-neighbour graph built straight from the
map text (every first-plan row). Any failure is printed and the script exits 1.

Needs: numpy, networkx and the project; ``../shared/maps/`` beside the
repository (without it the script says so and exits 0).

Run from the repository root::

    python bench/plan.py             # every instance (about 1.5 minutes)
    python bench/plan.py --quick     # N = 50 and 100 only
    python bench/plan.py --json      # every figure as one JSON object
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx
from _oracle import grid_graph  # bench/ is on sys.path when a script in it runs

# bench/ is on sys.path when a script in it runs
from _report import add_markdown, finish, print_columns, print_verdicts, ran

from fleet.envs.maps import Cell, Warehouse, read_map
from fleet.envs.scenarios import read_scen
from fleet.planners.routes import RouteTable
from fleet.planners.scheduler import Plan, Scheduler
from fleet.planners.validate import PlanError, validate_paths

MAPS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "maps"
TIME_LIMIT = 30.0  # seconds for one solve
IMPROVE = 4.5  # the anytime row: improve until this many seconds from the start
# MovingAI obstacle letters; every other letter is passable.

# A peer's figure: (sum of costs, seconds), or (ratio to the bound, seconds), or a note.
Peer = tuple[float, float] | str | None


@dataclass(frozen=True)
class Instance:
    """One benchmark instance, with the issue's figures for it."""

    map_name: str
    scen_name: str
    n: int
    target_ratio: float
    target_seconds: float | None  # None: no time target
    issue_bound: int | None
    lacam3: Peer
    ecbs: Peer
    pypibt: Peer
    peer_is_ratio: bool = False  # the peers' numbers are ratios to the bound, not sums of costs

    @property
    def name(self) -> str:
        return f"{self.map_name.removesuffix('.map')} N={self.n}"


WAREHOUSE = ("warehouse-10-20-10-2-1.map", "warehouse-10-20-10-2-1-even-1.scen")
RANDOM = ("random-32-32-10.map", "random-32-32-10-random-1.scen")
INSTANCES = (
    Instance(*WAREHOUSE, 50, 1.03, None, 4820, (4842, 0.5), (4822, 0.4), (5919, 0.3)),
    Instance(*WAREHOUSE, 100, 1.03, None, 9762, (9850, 0.4), (9852, 1.9), "livelock, 98 of 100 arrive"),
    Instance(*WAREHOUSE, 200, 1.03, None, 19713, (20469, 0.8), (20117, 12.6), "livelock"),
    Instance(*WAREHOUSE, 400, 1.10, 5.0, 39198, (46443, 1.0), None, None),
    Instance(*RANDOM, 200, 1.25, None, None, None, None, (1.58, 0.3), peer_is_ratio=True),
)
QUICK = (50, 100)  # --quick: these warehouse instances only


class CorrectnessError(Exception):
    """A plan that breaks a rule, or a figure that an independent check does not confirm."""


def log(msg: str) -> None:
    """Progress on stderr, so that ``--json`` output stays one object."""
    print(msg, file=sys.stderr, flush=True)


# ------------------------------------------------------------------ oracle
def nx_bound(graph: nx.Graph, starts: list[Cell], goals: list[Cell]) -> int:
    """Sum of the robots' BFS distances, start to goal, on ``graph``."""
    return sum(nx.shortest_path_length(graph, s, g) for s, g in zip(starts, goals, strict=True))


def arrival(path: tuple[Cell, ...], goal: Cell) -> int:
    """Time of the path's last arrival at ``goal`` (it stays there afterwards)."""
    t = len(path) - 1
    while t > 0 and path[t - 1] == goal:
        t -= 1
    return t


def check_plan(w: Warehouse, plan: Plan, starts: list[Cell], goals: list[Cell], what: str) -> None:
    """Independent checks of a plan; ``CorrectnessError`` names the first failure."""
    if len(plan.paths) != len(starts):
        raise CorrectnessError(f"{what}: {len(plan.paths)} paths for {len(starts)} robots")
    try:
        makespan = validate_paths(w, plan.paths)
    except PlanError as exc:
        raise CorrectnessError(f"{what}: validate_paths: {exc}") from None
    if makespan != plan.makespan:
        raise CorrectnessError(f"{what}: the plan says makespan {plan.makespan}, its paths {makespan}")
    for i, (path, s, g) in enumerate(zip(plan.paths, starts, goals, strict=True)):
        if path[0] != s:
            raise CorrectnessError(f"{what}: robot {i} starts at {path[0]}, not at its start {s}")
        if plan.solved and path[-1] != g:
            raise CorrectnessError(f"{what}: solved, but robot {i} ends at {path[-1]}, not at its goal {g}")
    if plan.solved:
        soc = sum(arrival(p, g) for p, g in zip(plan.paths, goals, strict=True))
        if soc != plan.sum_of_costs:
            raise CorrectnessError(f"{what}: the plan says sum of costs {plan.sum_of_costs}, its paths {soc}")
        if soc < plan.lower_bound:
            raise CorrectnessError(f"{what}: sum of costs {soc} below the lower bound {plan.lower_bound}")


# ------------------------------------------------------------------- runs
def solve(w: Warehouse, table: Any, starts: list[Cell], goals: list[Cell], improve: float) -> tuple[float, Plan]:
    t0 = time.perf_counter()
    plan = Scheduler(w, table).solve(starts, goals, time_limit=TIME_LIMIT, improve=improve)
    return time.perf_counter() - t0, plan


def row(plan: Plan, seconds: float, mode: str) -> dict[str, Any]:
    return {
        "mode": mode,
        "solved": plan.solved,
        "sum_of_costs": plan.sum_of_costs,
        "lower_bound": plan.lower_bound,
        "ratio": plan.sum_of_costs / plan.lower_bound if plan.solved and plan.lower_bound else None,
        "seconds": seconds,
        "solve_seconds": plan.seconds,  # measured inside solve()
        "makespan": plan.makespan,
        "reason": plan.reason,
        "stats": plan.stats,
    }


def run_instance(inst: Instance, cache: dict[str, Any]) -> dict[str, Any]:
    if inst.map_name not in cache:
        text = (MAPS_DIR / inst.map_name).read_text(encoding="utf-8")
        cache[inst.map_name] = (read_map(MAPS_DIR / inst.map_name), grid_graph(text))
    w, graph = cache[inst.map_name]
    agents = read_scen(MAPS_DIR / inst.scen_name)
    if len(agents) < inst.n:
        raise CorrectnessError(f"{inst.scen_name} has {len(agents)} agents, fewer than {inst.n}")
    starts = [a.start for a in agents[: inst.n]]
    goals = [a.goal for a in agents[: inst.n]]

    log(f"{inst.name}: training the Q-table on {len(set(goals))} goals ...")
    t0 = time.perf_counter()
    table = RouteTable(w)
    table.learn([w.cell_id(g) for g in dict.fromkeys(goals)])
    training = time.perf_counter() - t0

    log(f"{inst.name}: first plan ...")
    secs, plan = solve(w, table, starts, goals, 0.0)
    check_plan(w, plan, starts, goals, f"{inst.name}, first plan")
    bound = nx_bound(graph, starts, goals)
    if bound != plan.lower_bound:
        raise CorrectnessError(f"{inst.name}: plan.lower_bound is {plan.lower_bound}, networkx BFS gives {bound}")
    rows = [row(plan, secs, "first plan")]
    if secs < IMPROVE:
        log(f"{inst.name}: anytime, improve={IMPROVE:g} ...")
        secs2, plan2 = solve(w, table, starts, goals, IMPROVE)
        check_plan(w, plan2, starts, goals, f"{inst.name}, improve={IMPROVE:g}")
        rows.append(row(plan2, secs2, f"improve={IMPROVE:g}"))
    return {
        "map": inst.map_name,
        "scen": inst.scen_name,
        "n": inst.n,
        "cells": w.n_cells,
        "training_seconds": training,
        "table_optimal": bool(table.stats["optimal"]),
        "networkx_bound": bound,
        "issue_bound": inst.issue_bound,
        "rows": rows,
        "peers": {"lacam3_first": inst.lacam3, "ecbs_w1.5": inst.ecbs, "pypibt": inst.pypibt},
        "target": {"ratio": inst.target_ratio, "seconds": inst.target_seconds},
    }


# ------------------------------------------------------------------ report
def target_text(inst: Instance) -> str:
    return f"solved, <= {inst.target_ratio:.2f} x bound" + (
        f", <= {inst.target_seconds:g} s" if inst.target_seconds is not None else ""
    )


def targets(res: dict[str, Any]) -> list[tuple[str, bool, str]]:
    """(name, met, figure) for every target, on the first-plan rows."""
    out = []
    for inst, r in ran(res, INSTANCES):
        first = r["rows"][0]
        ratio = first["ratio"]
        figure = f"{ratio:.3f} x bound" if first["solved"] else f"not solved ({first['reason']})"
        out.append(
            (
                f"{inst.name}: solved, <= {inst.target_ratio:.2f} x bound",
                ratio is not None and ratio <= inst.target_ratio,
                figure,
            )
        )
        if inst.target_seconds is not None:
            out.append(
                (
                    f"{inst.name}: first plan <= {inst.target_seconds:g} s",
                    first["seconds"] <= inst.target_seconds,
                    f"{first['seconds']:.2f} s",
                )
            )
    return out


def peer_text(peer: Peer, bound: int | None, is_ratio: bool) -> str:
    if peer is None:
        return "-"
    if isinstance(peer, str):
        return peer
    value, secs = peer
    if is_ratio:
        return f"{value:.2f}x in {secs:g} s"
    return f"{value:.0f} ({value / bound:.3f}x) in {secs:g} s" if bound else f"{value:.0f} in {secs:g} s"


def print_table(res: dict[str, Any]) -> None:
    head = (
        "instance",
        "run",
        "solved",
        "SoC",
        "BFS bound",
        "networkx",
        "issue",
        "SoC/bound",
        "planning s",
        "makespan",
        "training s",
        "lacam3 first (C++)",
        "ECBS w=1.5 (C++)",
        "pypibt (Python)",
        "target (first plan)",
    )
    rows: list[tuple[str, ...]] = []
    for inst in INSTANCES:
        r = res["instances"].get(inst.name)
        if r is None:
            continue
        bound = inst.issue_bound
        for k, x in enumerate(r["rows"]):
            first = k == 0
            rows.append(
                (
                    inst.name if first else "",
                    x["mode"],
                    "yes" if x["solved"] else "NO",
                    f"{x['sum_of_costs']}" if x["solved"] else "-",
                    f"{x['lower_bound']}",
                    f"{r['networkx_bound']}" if first else "",
                    (f"{bound}" if bound is not None else "-") if first else "",
                    f"{x['ratio']:.4f}" if x["ratio"] is not None else "-",
                    f"{x['seconds']:.2f}",
                    f"{x['makespan']}",
                    f"{r['training_seconds']:.2f}" if first else "",
                    peer_text(inst.lacam3, bound, inst.peer_is_ratio) if first else "",
                    peer_text(inst.ecbs, bound, inst.peer_is_ratio) if first else "",
                    peer_text(inst.pypibt, bound, inst.peer_is_ratio) if first else "",
                    target_text(inst) if first else "(info)",
                )
            )
    print("one-shot MAPF: Scheduler(w, table).solve(starts, goals, time_limit=30.0), first N agents of each scenario")
    print(
        "planning s: wall time of Scheduler(...) + solve(), Q-table training excluded (reported beside it as "
        "'training s');"
    )
    print(
        f"targets are judged on the first-plan row (improve=0.0); the improve={IMPROVE:g} row is the anytime mode "
        f"(first plan, then LNS until {IMPROVE:g} s), run where the first plan took under {IMPROVE:g} s"
    )
    print(
        "BFS bound: plan.lower_bound; networkx: the same sum recomputed with networkx BFS on the map text; "
        "issue: the bound the issue gives"
    )
    print("peers: the issue's figures (sum of costs (x bound) in s), measured on this machine by its author\n")
    print_columns(head, rows)
    print("\nsearch statistics (plan.stats)")
    wname = max(len(name) for name in res["instances"])
    for name, r in res["instances"].items():
        stats = [x["stats"] for x in r["rows"]]
        parts = [
            f"{x['mode']}: attempts {s.get('attempts')}, repairs {s.get('repairs')}, method {s.get('method')}"
            + (
                f" (first plan {s['first_sum_of_costs']} at {s['first_seconds']:g} s), "
                f"LNS {s.get('lns_accepted')} of {s.get('lns_iterations')} kept"
                if x["mode"] != "first plan" and "first_sum_of_costs" in s
                else ""
            )
            for x, s in zip(r["rows"], stats, strict=True)
        ]
        print(f"  {name:<{wname}}  {'; '.join(parts)}")
    print()
    quick = "; --quick: N=200, N=400 and random-32-32-10 not run" if res["quick"] else ""
    print_verdicts(targets(res), quick)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only warehouse N=50 and N=100")
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    add_markdown(ap)
    args = ap.parse_args(argv)
    if not MAPS_DIR.is_dir():
        print(
            f"bench/plan.py needs {MAPS_DIR} (the ../shared/maps/ folder beside the repository); it is absent, skipping"
        )
        return 0
    chosen = [i for i in INSTANCES if not args.quick or (i.map_name == WAREHOUSE[0] and i.n in QUICK)]
    res: dict[str, Any] = {"quick": args.quick, "time_limit": TIME_LIMIT, "improve": IMPROVE, "instances": {}}
    cache: dict[str, Any] = {}
    try:
        for inst in chosen:
            res["instances"][inst.name] = run_instance(inst, cache)
    except CorrectnessError as exc:
        print(f"CORRECTNESS FAILURE: {exc}", file=sys.stderr)
        return 1
    return finish(res, targets(res), print_table, args.json, args.markdown)


if __name__ == "__main__":
    sys.exit(main())
