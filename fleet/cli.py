"""The ``fleet`` command line.

    fleet simulate                             the lifelong simulation, recorded for Foxglove
    fleet sweep --map MAP --out DIR            many fleet sizes and seeds, in parallel
    fleet route --map seed --from 3,9          learn the seed map's routes, print one
    fleet train --map MAP --out q.npz          learn a shared Q-table and save it
    fleet plan --map MAP --scen SCEN           one-shot: conflict-free paths for a scenario
    fleet regress tests/scenarios              scheduler regression scenarios against baselines
    fleet inspect RUN.mcap                     summarise and check a recording (or recover one)
    fleet layout                               write the Foxglove layout for the recordings
    fleet map show MAP                         print a map and its cell counts
    fleet map generate --blocks 4x3 > w.map    write a Kiva-style layout

``fleet COMMAND --help`` describes each with examples.

A user mistake (a bad map, a bad cell, a missing file) prints one line,
``fleet: error: ...``, and exits with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fleet import __version__
from fleet.config import RunConfig, add_arguments, from_arguments
from fleet.envs.errors import FleetError
from fleet.envs.maps import Cell, Warehouse, load_map, parse_cells
from fleet.outputs import output_path, same_file, write_safely
from fleet.settings import check_settings

__all__ = ["main"]

#: ``--mode auto`` trains with the tutorial's loop on maps of up to this many
#: passable cells and (goal, cell) pairs, and by synchronous sweeps beyond, where
#: random episodes take seconds to minutes to reach every cell (kiva-33x46 with one
#: station: 5.8 s in tutorial mode, 0.01 s by sweeps).
AUTO_TUTORIAL_CELLS = 400
AUTO_TUTORIAL_PAIRS = 20_000
#: ``fleet sweep``'s axes and output folder by default; every other setting of its runs is ``RunConfig``'s.
SWEEP_ROBOTS = "2,4,6,8"
SWEEP_SEEDS = "0-4"
SWEEP_OUT = "runs/sweep"


def _cell(text: str, what: str) -> Cell:
    if not text.strip():
        raise FleetError(f"{what}: expected one R,C, got {text!r}")
    cells = parse_cells(text, what=what)
    if len(cells) != 1:
        raise FleetError(f"{what}: expected one R,C, got {text!r}")
    return cells[0]


def _load(args: argparse.Namespace) -> Warehouse:
    stations = parse_cells(args.stations, what="--stations") if getattr(args, "stations", None) else None
    return load_map(args.map, stations=stations)


class _Progress:
    """A progress bar on stderr (a terminal only) that appears only for work
    longer than a second, counts its rate and time from when the work began,
    and leaves the terminal clean when it closes; ``quiet``: none at all."""

    def __init__(self, what: str, quiet: bool = False) -> None:
        from tqdm import tqdm

        self.bar = None if quiet else tqdm(total=None, desc=what, delay=1.0, leave=False, file=sys.stderr,
                                           disable=None, dynamic_ncols=True)

    def __call__(self, done: int, total: int) -> None:
        bar = self.bar
        if bar is None or bar.disable:
            return
        if bar.total != total:
            bar.total = total
        bar.update(done - bar.n)  # tqdm's own path: its delay, its rate, and what it drew, which close clears

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _train(args: argparse.Namespace, warehouse: Warehouse, goals, until_optimal: bool):
    from fleet.planners.qlearning import train

    mode = args.mode
    if mode == "auto":
        n_goals = len(goals) if isinstance(goals, list) else (
            len(warehouse.endpoint_ids) if goals == "endpoints" else max(1, len(warehouse.station_ids))
        )
        small = warehouse.n_cells <= AUTO_TUTORIAL_CELLS and n_goals * warehouse.n_cells <= AUTO_TUTORIAL_PAIRS
        mode = "tutorial" if small else "prioritised"
    if mode == "prioritised":
        return _learn_routes(warehouse, goals, getattr(args, "route_memory", None), getattr(args, "quiet", False))
    progress = _Progress(f"training ({mode})", getattr(args, "quiet", False))
    try:
        return train(
            warehouse,
            goals,
            mode=mode,
            episodes=args.episodes,
            discount=args.discount,
            until_optimal=until_optimal,
            seed=args.seed,
            progress=progress,
        )
    finally:
        progress.close()


def _learn_routes(warehouse: Warehouse, goals, memory, quiet: bool = False):
    """Every goal's routes learned ahead, by prioritised sweeping (``fleet.planners.routes``)."""
    from fleet.planners.qlearning import goal_ids_of
    from fleet.planners.routes import DEFAULT_MEMORY, RouteTable, parse_memory

    ids = goal_ids_of(warehouse, goals)
    memory = parse_memory(DEFAULT_MEMORY if memory is None else memory)
    table = RouteTable(warehouse, memory=memory, goals=ids)
    if len(ids) > table.max_slots:
        need = len(ids) * table.row_bytes
        raise FleetError(f"the routes to {len(ids)} goals take {need / 2**20:.0f} MiB on {warehouse.name}, more than "
                         f"--route-memory {memory / 2**20:.0f} MiB: raise it (e.g. --route-memory "
                         f"{need / 2**30 + 0.05:.1f}G)")
    progress = _Progress("learning routes", quiet)
    try:
        table.learn(progress=progress)
    finally:
        progress.close()
    return table


def _discount(text: str) -> float | str:
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1) or 'auto', got {text!r}") from None


def _add_training_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mode", choices=("auto", "tutorial", "walkers", "sweep", "prioritised"), default="auto",
                   help="training loop: the tutorial's (exact), many walkers, synchronous sweeps, or prioritised "
                   "sweeping (undiscounted, one pass per goal, compact); auto = tutorial up to "
                   f"{AUTO_TUTORIAL_CELLS} cells and {AUTO_TUTORIAL_PAIRS} (goal, cell) pairs, else prioritised")
    p.add_argument("--episodes", type=int, default=None,
                   help="episodes (tutorial, walkers; default 1000, the tutorial's; a cap with --until-optimal)")
    p.add_argument("--discount", type=_discount, default="auto", help="discount factor, or auto (default)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    route_memory_arg(p)


def route_memory_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--route-memory", metavar="SIZE",
                   help="cap on the memory of the learned routes, e.g. 512M or 2G (default 1G, 2G for turning robots); "
                        "beyond it the least recently used goal's routes are dropped and learned again when needed")


def _cmd_train(args: argparse.Namespace) -> int:
    from fleet.planners.bfs import distance_table, optimal_fraction
    from fleet.planners.routes import RouteTable

    warehouse = _load(args)
    out = output_path(args.out, "--out", {"--map": warehouse.source})  # before the training, not after it
    goals = [_cell(g, "--goal") for g in args.goal] if args.goal else args.goals
    _say_if_compiling("train")
    table = _train(args, warehouse, goals, args.until_optimal)
    write_safely(out, "--out", "the table", table.save)
    if isinstance(table, RouteTable):
        # Every slice passed the BFS-free certificate as it was learned; BFS only on request.
        fraction = _bfs_fraction(table) if args.bfs_check else 1.0
        st = {"episodes": 0, "sweeps": 0, "seconds": table.stats["seconds"]}
        mode, discount, dtype = "prioritised", 1.0, table.dtype.name
    else:
        fraction = optimal_fraction(table.steps, distance_table(warehouse, table.goal_ids))
        st = table.stats
        mode, discount, dtype = table.hyper.mode, table.hyper.discount, table.hyper.dtype
    if args.json:
        print(json.dumps({
            "goals": len(table.goal_ids),
            "episodes": st["episodes"],
            "sweeps": st["sweeps"],
            "seconds": round(st["seconds"], 6),
            "optimal_fraction": fraction,
            "mode": mode,
            "discount": discount,
            "dtype": dtype,
            "out": args.out,
        }))
    else:
        work = {"sweep": f"{st['sweeps']} sweeps", "prioritised": "one prioritised sweep per goal"}.get(
            mode, f"{st['episodes']} episodes")
        print(f"trained {len(table.goal_ids)} goal(s) on {warehouse.name} ({mode}, {work}, "
              f"discount {discount}, {dtype}) in {st['seconds']:.3f} s")
        how = "certified, BFS-free" if mode == "prioritised" and not args.bfs_check else "BFS length"
        print(f"shortest routes ({how}): {fraction:.1%} of cells; saved {args.out}")
    return 0


def _bfs_fraction(table) -> float:
    """Share of cells whose learned routes to every goal have the BFS length,
    checked a chunk of goals at a time."""
    from fleet.planners.bfs import distance_table

    w = table.warehouse
    ok = np.ones(w.n_cells, dtype=bool)
    goals = table.goal_ids
    for k in range(0, len(goals), 256):
        chunk = goals[k:k + 256]
        pool, rows = table.rows(chunk)
        d = distance_table(w, chunk).astype(np.int64)
        steps = pool[rows].astype(np.int64)
        steps[steps == table.unreachable] = -1
        ok &= ((steps == d) & (d >= 0)).all(axis=0)
    return float(ok.mean())


def _cmd_route(args: argparse.Namespace) -> int:
    from fleet.planners.routes import DEFAULT_MEMORY, load_table

    warehouse = _load(args)
    goal = _cell(args.goal, "--goal") if args.goal else None
    start = _cell(args.start, "--from") if args.start is not None else None  # --from "" is a mistake, not --all
    if start is not None:
        warehouse.cell_id(start, what="--from")
    if goal is not None:
        warehouse.cell_id(goal, what="--goal")
    if args.table:
        table = load_table(args.table, warehouse, args.route_memory or DEFAULT_MEMORY)
    else:
        table = _train(args, warehouse, [goal] if goal is not None else "stations", until_optimal=True)
    goal_set = set(table.goals)
    starts = [start] if start is not None else [c for c in warehouse.cells_of(range(warehouse.n_cells))
                                                 if c not in goal_set]
    routes = []
    for s in starts:
        g = goal if goal is not None else table.nearest_goal(s)
        path = table.route_from(g, s) if args.from_station else table.route_to(s, g)
        routes.append((s, g, [list(c) for c in path]))
    if args.json:
        if start is not None:
            s, g, path = routes[0]
            print(json.dumps({"goal": list(g), "path": path, "length": len(path) - 1}))
        else:
            print(json.dumps({"routes": [{"from": list(s), "goal": list(g), "path": p} for s, g, p in routes]}))
    else:
        for _, _, path in routes:
            print(json.dumps(path))
    return 0


def _cmd_plan(args: argparse.Namespace) -> int:
    import time

    from fleet.envs.scenarios import check_scen, read_scen
    from fleet.planners.routes import DEFAULT_MEMORY, RouteTable, load_table
    from fleet.planners.scheduler import Scheduler, UnsolvableError
    from fleet.planners.validate import validate_paths

    check_settings({"seed": args.seed, "time_limit": args.time_limit, "improve": args.improve, "agents": args.agents})
    warehouse = _load(args)
    agents = read_scen(args.scen)
    check_scen(agents, warehouse, args.scen)
    if args.agents is not None:
        if args.agents < 1 or args.agents > len(agents):
            raise FleetError(f"--agents {args.agents}: {args.scen} has {len(agents)} agents")
        agents = agents[: args.agents]
    starts, goals = [a.start for a in agents], [a.goal for a in agents]
    t0 = time.perf_counter()
    _say_if_compiling("plan")
    if args.table:
        table = load_table(args.table, warehouse, args.route_memory or DEFAULT_MEMORY)
    else:  # each goal's routes are learned as the scheduler first asks for them
        table = RouteTable(warehouse, memory=args.route_memory or DEFAULT_MEMORY)
        table.learn([warehouse.cell_id(g) for g in dict.fromkeys(goals)])
    learned = time.perf_counter() - t0
    try:
        plan = Scheduler(warehouse, table, seed=args.seed).solve(
            starts, goals, time_limit=args.time_limit, improve=args.improve
        )
    except UnsolvableError as exc:
        out = {"solved": False, "reason": str(exc), "sum_of_costs": 0, "makespan": 0, "seconds": 0.0,
               "lower_bound": 0, "paths": []}
        print(json.dumps(out) if args.json else f"unsolvable: {exc}")
        return 1
    if plan.solved:
        validate_paths(warehouse, plan.paths)
    if args.json:
        print(json.dumps({
            "solved": plan.solved,
            "sum_of_costs": plan.sum_of_costs,
            "makespan": plan.makespan,
            "seconds": round(plan.seconds, 4),
            "lower_bound": plan.lower_bound,
            "learning_seconds": round(learned, 4),
            "reason": plan.reason,
            "paths": [[list(c) for c in p] for p in plan.paths] if plan.solved else [],
        }))
    elif plan.solved:
        ratio = plan.sum_of_costs / plan.lower_bound if plan.lower_bound else 1.0
        # The bound is the sum of the table's trip lengths: a lower bound only where they are shortest.
        certified = table.is_optimal()
        bound = "lower bound" if certified else "sum of the table's trips (not a lower bound: the table is not optimal)"
        print(f"solved {len(agents)} robots on {warehouse.name}: sum of costs {plan.sum_of_costs} "
              f"({ratio:.4f} x the {bound} {plan.lower_bound}), makespan {plan.makespan}")
        print(f"planning {plan.seconds:.2f} s ({plan.stats.get('method')}, {plan.stats.get('repairs', 0)} repairs), "
              f"learning the Q-routes {learned:.2f} s; validated: no collisions")
    else:
        print(f"not solved: {plan.reason}")
    return 0 if plan.solved else 1


def _cmd_regress(args: argparse.Namespace) -> int:
    from fleet.regress import format_table, run_dir

    _say_if_compiling("regress")
    outcomes = run_dir(args.dir, update=args.update)
    print(format_table(outcomes))
    failed = [o for o in outcomes if not o.passed]
    print(f"{len(outcomes) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0


def _run_config(args: argparse.Namespace, **extra) -> RunConfig:
    """The run's settings: the ``--config`` file's, then the options given (which win)."""
    return from_arguments(args, getattr(args, "config", None), **extra)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from fleet.setup import prepare
    from fleet.sim import outputs, simulate

    config = _run_config(args)
    setup = prepare(config)
    if config.record is None:  # the command line's default: runs/<map or problem name>.mcap
        setup = dataclasses.replace(setup, config=config.replace(record=f"runs/{setup.name}.mcap"))
    files = _check_outputs(setup, outputs, args.config)
    progress = _Progress(f"simulating {setup.robots} robots", getattr(args, "quiet", False))
    try:
        _say_if_compiling("simulate")
        result = simulate(setup=setup, progress=progress)
    finally:
        progress.close()
    if "heatmap_note" in result.metrics:
        print(result.metrics.pop("heatmap_note"), file=sys.stderr)
    record = files.get("--record")
    if args.json:
        out = result.to_dict()
        out["record"] = str(record) if record else None
        print(json.dumps(out))
    else:
        print("\n".join(_summary(setup, result, record)))
    return 0


def _check_outputs(setup, outputs, config_file: str | None) -> dict:
    """The run's output files, checked against its inputs, ``--config`` among them."""
    if config_file:
        for opt in ("record", "heatmap", "lorr_output"):
            value = getattr(setup.config, opt)
            if value is not None and str(value) != "none" and same_file(Path(value), Path(config_file)):
                raise FleetError(f"--{opt.replace('_', '-')} {value}: that is the --config file of this run; write "
                                 "to another file")
    return outputs(setup)


def _summary(setup, result, record: Path | None) -> list[str]:
    """``fleet simulate``'s report of a run, line by line."""
    c, w, problem, m = setup.config, setup.warehouse, setup.problem, result.metrics
    what = (f"{problem.name} (LoRR {problem.edition}, {problem.strategy} tasks)" if problem
            else f"{w.name}: {setup.robots} robots, {setup.tasks} tasks")
    if setup.motion == "turn":
        what += ", turning robots"
    if problem:
        what = f"{what}: {setup.robots} robots on {w.name}"
    out = [f"{what}, {result.steps} steps, seed {c.seed}"]
    if "pool" in m:
        pool = m["pool"]
        out.append(f"  tasks finished   {pool['tasks_finished']} in {pool['ticks']} ticks ({pool['ticks_per_action']} "
                   f"per forward or turn), {pool['errands']} errands reached")
    out.append(f"  {'errands reached' if 'pool' in m else 'tasks completed'}  {result.tasks_completed}  "
               f"({result.throughput:.3f} per step, "
               f"{m['throughput_per_hour']:.0f} per hour at {c.step_seconds:g} s per step)")
    if m["task_time_median"] is not None:
        out.append(f"  task time        median {m['task_time_median']:.0f} steps, 95th percentile "
                   f"{m['task_time_p95']:.0f}")
    out += _order_lines(m)
    shares = m["robot_shares"]
    out.append(f"  robots           {shares['moving']:.0%} moving, {shares['waiting']:.0%} waiting, "
               f"{shares['working']:.0%} working, {shares['idle']:.0%} idle")
    out.append(f"  collisions       {result.collisions}")
    out += _planner_lines(setup, result)
    if record:
        fit = "" if w.name == "seed" else f" --map {w.source or c.map}"
        kind = "pickpack" if setup.tasks == "pickpack" else "endpoints"
        out.append(f"  recording        {record}  (its Foxglove layout: fleet layout{fit} --tasks {kind})")
    if c.lorr_output:
        out.append(f"  LoRR output      {c.lorr_output}  (the Start-Kit's output format)")
    return out


def _order_lines(m: dict) -> list[str]:
    """The orders and stations of a pickpack run."""
    if "orders_delivered" not in m:
        return []
    out = [f"  orders           {m['orders_delivered']} delivered ({m['orders_per_hour']:.0f} per hour), "
           f"{m['orders_arrived']} arrived, {m['orders_waiting']} waiting at the end"]
    if m["order_cycle_time_median_s"] is not None:
        out.append(f"  order cycle time median {m['order_cycle_time_median_s']:.0f} s, 95th percentile "
                   f"{m['order_cycle_time_p95_s']:.0f} s (arrival to delivery)")
    for st in m["stations"]:
        out.append(f"  station {tuple(st['cell'])}  busy {st['busy']:.0%}, queue mean {st['queue_mean']:.2f}, "
                   f"longest {st['queue_max']}")
    return out


def _planner_lines(setup, result) -> list[str]:
    """Faults, the planner's time, its budget and guidance, relearning."""
    m, out = result.metrics, []
    if "faults" in m:
        f = m["faults"]
        out.append(f"  faults           {f['delays']} delays, {f['breakdowns']} breakdowns: {f['robot_steps_lost']} "
                   f"robot-{f.get('unit', 'step')}s lost ({f['robot_steps_lost_share']:.1%}); goals cut off by "
                   f"closed cells: {f['unreachable_goals']} ({f['response']} response)")
    out.append(f"  planner          {result.ms_per_step:.2f} ms per step (longest step {m['ms_per_step_max']:.0f} ms, "
               f"99th percentile {m['ms_per_step_p99']:.1f} ms)")
    if "step_budget" in m:
        b = m["step_budget"]
        if b["seconds"] is not None:
            out.append(f"  step budget      {b['seconds']:g} s: {b['steps_over']} steps over it, "
                       f"{b['steps_over_10pct']} more than 10 % over; {b['lns_neighbourhoods_per_step']:.0f} LNS "
                       "neighbourhoods per step")
        else:
            out.append(f"  step budget      {b['iterations']} LNS iterations per step "
                       f"({b['lns_neighbourhoods_per_step']:.0f} made a neighbourhood)")
        lanes = m["guidance"]["lanes"]
        out.append(f"  lanes            {f'crisscross, {lanes:g} steps against a lane' if lanes else 'none'}")
    if setup.config.learn_congestion:
        k = result.stats.get("relearned", 0)
        out.append(f"  routes           learned again {k} time{'' if k == 1 else 's'} from where robots waited "
                   "(--learn-congestion)")
    return out


def _numbers(text, what: str, kind=float, lo: float = 0.0, hi: float = float("inf")) -> list:
    """A comma-separated list of numbers in ``[lo, hi]``; a ``FleetError`` names the bad item."""
    out = []
    for item in str(text).split(","):
        try:
            v = kind(item.strip())
        except ValueError:
            raise FleetError(f"{what} {text!r}: cannot read {item.strip()!r} as a number") from None
        if not lo <= v <= hi:
            raise FleetError(f"{what} {text!r}: {item.strip()} is outside {lo:g}..{hi:g}")
        out.append(v)
    return out


def _fault_axis(args: argparse.Namespace) -> tuple[str | None, list, dict]:
    """A sweep's fault axis from ``--delay-p`` and ``--breakdown-mtbf`` lists:
    ``(axis or None, its values, the one-value settings)``."""
    delay = _numbers(args.delay_p_list, "--delay-p", float, 0.0, 1.0) if args.delay_p_list else []
    mtbf = _numbers(args.breakdown_mtbf_list, "--breakdown-mtbf", float, 0.0) if args.breakdown_mtbf_list else []
    if len(delay) > 1 and len(mtbf) > 1:
        raise FleetError("sweep one fault rate at a time: --delay-p or --breakdown-mtbf, not both as lists")
    if any(0 < m < 1 for m in mtbf):
        raise FleetError(f"--breakdown-mtbf {args.breakdown_mtbf_list}: a mean time between failures is at least 1 "
                         "step (0: no breakdowns)")
    single = {}
    if len(delay) == 1:
        single["delay_p"] = delay[0]
    if len(mtbf) == 1:
        single["breakdown_mtbf"] = mtbf[0] or None
    if len(delay) > 1:
        return "delay_p", delay, single
    if len(mtbf) > 1:
        return "breakdown_mtbf", mtbf, single
    return None, [None], single


def _cmd_sweep(args: argparse.Namespace) -> int:
    from fleet.sweep import SweepSpec, check_runs, main_sweep, parse_counts

    axis, rates, single = _fault_axis(args)
    config = _run_config(args, **single)
    robots = parse_counts(args.robot_counts, "--robots")
    seeds = parse_counts(args.seeds, "--seeds")
    if min(robots) < 1:
        raise FleetError(f"--robots: fleet sizes must be at least 1, got {args.robot_counts!r}")
    spec = SweepSpec(config, axis)
    check_runs(spec, max(robots))  # a bad map or station fails here, before any worker starts
    out = output_path(args.out, "--out", {"--map": getattr(config.map, "source", config.map)}, folder=True)
    progress = _Progress(f"{len(robots) * len(seeds) * len(rates)} runs", getattr(args, "quiet", False))
    try:
        _say_if_compiling("sweep")
        summary, notes = main_sweep(spec, robots, seeds, args.engine, args.address, out, progress, rates)
    finally:
        progress.close()
    if args.json:
        print(json.dumps(summary))
    else:
        print("\n".join(_sweep_lines(args, summary, axis, config, len(robots) * len(seeds) * len(rates))))
    for note in notes:
        print(note, file=sys.stderr)
    return 1 if summary["failed"] else 0


def _sweep_lines(args: argparse.Namespace, summary: dict, axis: str | None, config: RunConfig, runs: int) -> list[str]:
    """``fleet sweep``'s report, line by line."""
    written = [f for f in ("results.csv", "summary.json", "throughput.png") if (Path(args.out) / f).exists()]
    out = [f"{runs} runs in {summary['seconds']:.1f} s ({args.engine} engine); "
           f"results in {args.out}/{', '.join(written)}"]
    faults = any(getattr(config, k) for k in ("delay_p", "breakdown_mtbf", "close", "breakdown")) or axis
    orders = any("orders_per_hour_median" in p for p in summary["sizes"])
    head = ("robots" + (f"  {axis:>14}" if axis else "") + "  throughput (median, min..max)  free-flow  waiting"
            + ("  robot-steps lost" if faults else ""))
    out.append(head + ("  orders/h  p95 cycle s" if orders else ""))
    for p in summary["sizes"]:
        rate = f"  {p['fault_rate']:>14g}" if axis else ""
        if p["throughput_median"] is None:
            out.append(f"{p['robots']:>6}{rate}  all {p['failed']} runs failed")
            continue
        spread = f"{p['throughput_median']:.3f} ({p['throughput_min']:.3f}..{p['throughput_max']:.3f})"
        line = f"{p['robots']:>6}{rate}  {spread:<30} {p['free_flow']:>9.2f}  {p['waiting_share']:>7.0%}"
        if faults:
            line += f"  {p['robot_steps_lost_share']:>16.1%}"
        if "orders_per_hour_median" in p:
            p95 = p["order_cycle_time_p95_s_median"]
            line += f"  {p['orders_per_hour_median']:>8.0f}  {'-' if p95 is None else f'{p95:.0f}':>8}"
        out.append(line)
    if summary["knee"] is not None:
        out.append(f"knee: {summary['knee']} robots ({summary['knee_rule']})")
    return out


def _cmd_layout(args: argparse.Namespace) -> int:
    """Write the Foxglove layout shipped with the package (it lives inside the
    installed ``logs`` package, where a user of a wheel cannot see it)."""
    from fleet.logs.layout import layout, shipped_text

    if args.map is None and args.tasks is None:
        text = shipped_text()
    else:
        warehouse = load_map(args.map) if args.map is not None else None
        text = json.dumps(layout(warehouse, args.tasks), indent=2) + "\n"
    out = Path(args.out)
    if out.is_dir():
        out = out / "foxglove-layout.json"
    if not out.parent.is_dir():
        raise FleetError(f"--out {args.out}: no such folder {out.parent}")
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise FleetError(f"--out {args.out}: cannot write the layout ({exc.strerror or exc})") from None
    print(f"wrote {out}: in Foxglove, Layouts -> Import from file, then open a recording")
    return 0


def _cmd_inspect(args: argparse.Namespace) -> int:
    from fleet.logs import inspect, recover
    from fleet.planners.validate import validate_paths

    if args.recover:
        output_path(args.recover, "--recover", {"RUN.mcap": args.file})
        stats: dict = {}
        kept = recover(args.file, args.recover, stats)
        lost = stats.get("damaged_chunks", 0)
        skipped = f"; skipped {lost} damaged chunk{'' if lost == 1 else 's'}" if lost else ""
        print(f"kept {kept} complete messages of {args.file} in {args.recover}{skipped}")
        return 0
    report = inspect(args.file, validate=validate_paths)
    print(json.dumps(report.to_dict()) if args.json else report)
    return 0 if report.ok else 1


def _cmd_map_show(args: argparse.Namespace) -> int:
    warehouse = _load(args)
    print(warehouse.show())
    counts = warehouse.counts()
    inferred = " (inferred: aisle cells beside shelves)" if warehouse.endpoints_inferred else ""
    print(f"{warehouse.name}: {warehouse.height} rows x {warehouse.width} columns, {warehouse.n_cells} passable")
    print(f"  aisle {counts['aisle']}, shelf {counts['shelf']}, pick endpoint {counts['endpoint']}{inferred}, "
          f"robot home {counts['home']}, packaging station {counts['station']}")
    return 0


def _cmd_map_generate(args: argparse.Namespace) -> int:
    from fleet.envs.generate import kiva_text, parse_size, parse_walls

    text = kiva_text(
        blocks=parse_size(args.blocks, "--blocks"),
        shelf=parse_size(args.shelf, "--shelf"),
        aisle=args.aisle,
        border=args.border,
        stations=parse_walls(args.stations_on, "--stations-on"),
        homes=list(parse_walls(args.homes_on, "--homes-on")) if args.homes_on else [],
        endpoints=not args.no_endpoints,
    )
    sys.stdout.write(text)
    return 0


def _subcommand(sub, name: str, summary: str, examples: list[str]) -> argparse.ArgumentParser:
    """A subcommand with its one-line description and examples in its ``--help``."""
    return sub.add_parser(name, help=summary, description=summary[0].upper() + summary[1:] + ".",
                          epilog="examples:\n" + "".join(f"  {e}\n" for e in examples),
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fleet", description="Multi-robot warehouse fleet planner.")
    parser.add_argument("--version", action="version", version=f"fleet {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    def map_args(p: argparse.ArgumentParser, positional: bool = False) -> None:
        if positional:
            p.add_argument("map", metavar="MAP", help="a built-in map (seed) or a .map file")
        else:
            p.add_argument("--map", default="seed", help="a built-in map (seed) or a .map file (default seed)")
        p.add_argument("--stations", metavar="R,C;R,C", help="add packaging stations at these cells")

    p = _subcommand(sub, "train", "learn a shared Q-table and save it (.npz)",
                    ["fleet train --map seed --until-optimal --out q.npz"])
    map_args(p)
    p.add_argument("--goals", choices=("stations", "endpoints"), default="stations",
                   help="goal cells of the table (default stations)")
    p.add_argument("--goal", action="append", metavar="R,C", help="a goal cell (repeatable; replaces --goals)")
    _add_training_args(p)
    p.add_argument("--until-optimal", action="store_true", help="train until every greedy route is shortest")
    p.add_argument("--bfs-check", action="store_true",
                   help="prioritised mode: also check every route against BFS for optimal_fraction (slow on big maps)")
    p.add_argument("--out", required=True, metavar="Q.npz", help="where to save the table")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=_cmd_train)

    p = _subcommand(sub, "route", "print learned routes to (or from) the packaging stations",
                    ["fleet route --map seed --from 3,9", "fleet route --map seed --from 3,9 --from-station --json"])
    map_args(p)
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--from", dest="start", metavar="R,C", help="the route from this cell")
    which.add_argument("--all", action="store_true", help="the routes from every aisle cell")
    way = p.add_mutually_exclusive_group()
    way.add_argument("--to-station", action="store_true", help="to the station (the default)")
    way.add_argument("--from-station", action="store_true", help="the reversed route, out of the station")
    p.add_argument("--goal", metavar="R,C", help="route to this goal instead of the nearest station")
    p.add_argument("--table", metavar="Q.npz", help="a table saved by fleet train (default: train now)")
    _add_training_args(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_route)

    p = _subcommand(sub, "plan", "plan a MovingAI scenario: conflict-free paths for every robot",
                    ["fleet plan --map MAP.map --scen MAP-random-1.scen --agents 100 --time-limit 30"])
    map_args(p)
    p.add_argument("--scen", required=True, metavar="SCEN", help="a MovingAI .scen file")
    p.add_argument("--agents", type=int, metavar="N", help="the first N agents (default: all)")
    p.add_argument("--time-limit", type=float, default=30.0, metavar="S", help="seconds for the search (default 30)")
    p.add_argument("--improve", type=float, default=0.0, metavar="S",
                   help="improve the first plan until S seconds from the start (default 0: first plan)")
    p.add_argument("--table", metavar="Q.npz", help="a table from fleet train with every goal (default: learn now)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    route_memory_arg(p)
    p.add_argument("--json", action="store_true", help="print JSON with every path")
    p.set_defaults(func=_cmd_plan)

    p = _subcommand(sub, "regress", "run scheduler regression scenarios against their baselines",
                    ["fleet regress tests/scenarios"])
    p.add_argument("dir", metavar="DIR", help="a folder of *.toml scenarios")
    p.add_argument("--update", action="store_true", help="rewrite the baselines with this run's figures")
    p.set_defaults(func=_cmd_regress)

    p = _subcommand(sub, "simulate", "run the lifelong fleet simulation (and record it for Foxglove)",
                    ["fleet simulate --robots 8 --steps 1000 --record runs/seed.mcap",
                     "fleet simulate --problem ../shared/lorr/2026/fulfill-example_2500.json --lorr-output out.json"])
    p.add_argument("--config", metavar="FILE.toml", help="settings from a TOML file (the command line wins)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_arguments(p)
    p.set_defaults(func=_cmd_simulate)

    p = _subcommand(sub, "sweep", "simulate many fleet sizes and seeds in parallel (local or Ray)",
                    ["fleet sweep --robots 2,4,6 --seeds 0-4 --out sweep/",
                     "fleet sweep --map kiva.map --tasks endpoints --starts homes --robots 20,40,...,200 --out s/"])
    p.add_argument("--config", metavar="FILE.toml", help="settings of every run from a TOML file (the command line "
                   "wins; its robots and seed are the sweep's axes)")
    p.add_argument("--robots", dest="robot_counts", default=SWEEP_ROBOTS,
                   help=f"fleet sizes, e.g. 20,40,...,200 (default {SWEEP_ROBOTS})")
    p.add_argument("--seeds", default=SWEEP_SEEDS, help=f"seeds, e.g. 0-9 (default {SWEEP_SEEDS})")
    p.add_argument("--delay-p", dest="delay_p_list", metavar="P[,P...]",
                   help="chance per robot and step that a robot is delayed (default 0); a list, e.g. 0,0.001,0.003, "
                        "is one sweep axis")
    p.add_argument("--breakdown-mtbf", dest="breakdown_mtbf_list", metavar="STEPS[,STEPS...]",
                   help="mean steps between breakdowns of one robot (default: none); a list is one sweep axis")
    p.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="a process pool here, or Ray tasks (default local)")
    p.add_argument("--address", help="the Ray cluster to use (default: start a local Ray for the sweep)")
    p.add_argument("--out", default=SWEEP_OUT, metavar="DIR",
                   help=f"folder for results.csv, summary.json, throughput.png (default {SWEEP_OUT})")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_arguments(p, exclude=("robots", "seed", "delay_p", "breakdown_mtbf", "problem", "ticks", "record", "heatmap",
                              "lorr_output"))
    p.set_defaults(func=_cmd_sweep)

    p = _subcommand(sub, "inspect", "summarise and check a recording (or recover a truncated one)",
                    ["fleet inspect runs/seed.mcap", "fleet inspect broken.mcap --recover fixed.mcap"])
    p.add_argument("file", metavar="RUN.mcap", help="a recording made by fleet simulate --record")
    p.add_argument("--recover", metavar="FIXED.mcap", help="copy every complete message of a damaged file here")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=_cmd_inspect)

    p = _subcommand(sub, "layout", "write the Foxglove layout for fleet's recordings",
                    ["fleet layout", "fleet layout --map kiva.map --tasks endpoints --out kiva-layout.json"])
    p.add_argument("--out", default="foxglove-layout.json", metavar="FILE",
                   help="where to write it (default foxglove-layout.json here; a folder: that file in it)")
    p.add_argument("--map", help="frame this map (a built-in name or a .map file) in the 3D panel")
    p.add_argument("--tasks", choices=("pickpack", "endpoints"),
                   help="endpoints: leave out the orders-waiting series, which such runs do not record")
    p.set_defaults(func=_cmd_layout)

    p = _subcommand(sub, "map", "show or generate warehouse maps",
                    ["fleet map show seed", "fleet map generate --blocks 6x4 > kiva.map"])
    msub = p.add_subparsers(dest="map_command", metavar="ACTION")
    msub.required = True
    s = msub.add_parser("show", help="print a map with its counts of each cell kind")
    map_args(s, positional=True)
    s.set_defaults(func=_cmd_map_show)
    g = msub.add_parser("generate", help="write a Kiva-style layout to standard output")
    g.add_argument("--blocks", default="4x3", metavar="RxC", help="shelf blocks, rows x columns (default 4x3)")
    g.add_argument("--shelf", default="1x10", metavar="HxW", help="size of one shelf block (default 1x10)")
    g.add_argument("--aisle", type=int, default=1, help="aisle width between blocks (default 1)")
    g.add_argument("--border", type=int, default=1, help="width of the aisle ring around the shelves (default 1)")
    g.add_argument("--stations-on", default="left:2", metavar="WALL:N,...",
                   help="packaging stations per wall (default left:2)")
    g.add_argument("--homes-on", default="right", metavar="WALL,...",
                   help="walls with robot homes beside them (default right; '' for none)")
    g.add_argument("--no-endpoints", action="store_true", help="do not mark pick endpoints")
    g.set_defaults(func=_cmd_map_generate)
    return parser


#: The commands whose first run compiles numba kernels, and the kernels whose cache says whether it will.
_COMPILING = {"simulate": ("lifelong", "_plan_robots"), "sweep": ("lifelong", "_plan_robots"),
              "regress": ("lifelong", "_plan_robots"), "plan": ("lacam", "_search"), "train": ("routes", "_sweep")}


def _say_if_compiling(command: str) -> None:
    """Tell the user, on stderr, that the kernels are compiling (the first
    run after an install or an upgrade: 10 to 30 s of silence otherwise).
    Each command says it once its input has been read and checked, so that
    a mistake is still one error line."""
    import importlib

    from fleet.planners import kernel_cache

    module, name = _COMPILING[command]
    kernel = getattr(importlib.import_module(f"fleet.planners.{module}"), name, None)
    if kernel is not None and kernel_cache.cold([kernel]):
        print("fleet: compiling the planner's kernels with numba (the first run after installing or upgrading "
              "only; 10 to 30 s) ...", file=sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    own_process = argv is None  # the fleet command itself, not a caller in its own program
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not argv:  # bare ``fleet``: the help, not an error
        parser.print_help()
        return 0
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except FleetError as exc:
        print(f"fleet: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        # The files are closed by now: a second Ctrl-C changes nothing, in the
        # command's own process to its end (its exit waits for the recording's).
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            print("fleet: interrupted", file=sys.stderr)
        finally:
            if not own_process:
                signal.signal(signal.SIGINT, previous)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
