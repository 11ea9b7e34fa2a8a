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
import json
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fleet import __version__
from fleet.config import SIMULATE_CHOICES
from fleet.envs.errors import FleetError
from fleet.envs.faults import DELAY_MODELS, DURATION_MODELS
from fleet.envs.maps import Cell, Warehouse, load_map, parse_cells
from fleet.settings import check_settings
from fleet.sim import DROP_TIME, FAULT_RESPONSES, PICK_TIME

__all__ = ["main"]

#: ``--mode auto`` trains with the tutorial's loop on maps of up to this many
#: passable cells and (goal, cell) pairs, and by synchronous sweeps beyond, where
#: random episodes take seconds to minutes to reach every cell (kiva-33x46 with one
#: station: 5.8 s in tutorial mode, 0.01 s by sweeps).
AUTO_TUTORIAL_CELLS = 400
AUTO_TUTORIAL_PAIRS = 20_000
#: The picture formats ``--heatmap`` writes (matplotlib's, by the file's suffix).
HEATMAP_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg", "webp", "tif", "tiff", "eps")


def _cell(text: str, what: str) -> Cell:
    if not text.strip():
        raise FleetError(f"{what}: expected one R,C, got {text!r}")
    cells = parse_cells(text, what=what)
    if len(cells) != 1:
        raise FleetError(f"{what}: expected one R,C, got {text!r}")
    return cells[0]


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def _output(text: str, option: str, inputs: dict[str, Path] | None = None, folder: bool = False) -> Path:
    """The path of an output file (or ``folder``), checked before the work
    starts: not one of the run's ``inputs`` (option -> file), not a folder
    where a file is meant (nor a file where a folder is), and its parent folder
    made if it is missing. A ``FleetError`` names the option and the path."""
    path = Path(text)
    for given, source in (inputs or {}).items():
        if source is not None and _same_file(path, Path(source)):
            raise FleetError(f"{option} {text}: that is the {given} file of this run; write to another file")
    if folder:
        if path.exists() and not path.is_dir():
            raise FleetError(f"{option} {text}: a file, not a folder")
    elif path.is_dir():
        raise FleetError(f"{option} {text}: a folder, not a file")
    parent = path if folder else path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FleetError(f"{option} {text}: cannot make the folder {parent} ({exc.strerror or exc})") from None
    if not os.access(parent, os.W_OK):
        raise FleetError(f"{option} {text}: the folder {parent} is not writable")
    if not folder and not path.exists():  # can a file be made here? (root passes os.access everywhere)
        try:
            path.open("ab").close()
        except OSError as exc:
            raise FleetError(f"{option} {text}: cannot write there ({exc.strerror or exc})") from None
        path.unlink(missing_ok=True)
    return path


def _write_safely(path: Path, option: str, what: str, write):
    """``write(path)`` and what it returns, with an ``OSError`` (a full disk) as a
    ``FleetError`` and no half-written file left behind where there was none before."""
    existed = path.exists()
    try:
        return write(path)
    except OSError as exc:
        if not existed and path.is_file():
            path.unlink(missing_ok=True)
        raise FleetError(f"{option} {path}: cannot write {what} ({exc.strerror or exc})") from None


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
    out = _output(args.out, "--out", {"--map": warehouse.source})  # before the training, not after it
    goals = [_cell(g, "--goal") for g in args.goal] if args.goal else args.goals
    _say_if_compiling("train")
    table = _train(args, warehouse, goals, args.until_optimal)
    _write_safely(out, "--out", "the table", table.save)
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


def _apply_config(args: argparse.Namespace) -> None:
    """Settings from ``--config`` for every option the command line does not give
    (a value given on the command line wins, even when it equals the default)."""
    from fleet.config import SIMULATE_CHOICES, SIMULATE_KEYS, load_config

    for key, value in load_config(args.config, SIMULATE_KEYS, SIMULATE_CHOICES).items():
        if key not in args.given:
            setattr(args, key, value)


def _given(args: argparse.Namespace, *options: str) -> list[str]:
    """Which of these options the command line gives (in any spelling argparse takes)."""
    return [o for o in options if o.lstrip("-").replace("-", "_") in args.given]


def _suppress_defaults(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The same parser with no defaults: what it parses is what the command line gave."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                _suppress_defaults(sub)
        elif action.dest != "help":
            action.default = argparse.SUPPRESS
    parser._defaults.clear()
    return parser


def _given_dests(argv: list[str]) -> set[str]:
    """The options (by their ``dest``) that ``argv`` gives."""
    return set(vars(_suppress_defaults(build_parser()).parse_args(argv)))


def _cmd_simulate(args: argparse.Namespace) -> int:
    from fleet.sim import goal_table, simulate

    if args.config:
        _apply_config(args)
    problem = None
    if args.problem:
        from fleet.envs.lorr import LoRRTasks, read_problem

        clash = _given(args, "--map", "--stations", "--robots", "--tasks", "--starts")
        if clash:
            raise FleetError(f"{', '.join(clash)}: the map, robots, starts and tasks come from --problem "
                             f"{args.problem}; leave {'it' if len(clash) == 1 else 'them'} out")
        problem = read_problem(args.problem)
        warehouse, args.robots, args.tasks = problem.warehouse, problem.team_size, "problem"
    else:
        warehouse = _load(args)
        for given in _given(args, "--ticks", "--lorr-output"):
            raise FleetError(f"{given} is for League of Robot Runners problems: give one with --problem FILE.json")
    if args.motion is None:  # a LoRR problem's robots turn; the others move in four directions
        args.motion = "turn" if problem else "grid"
    if args.lorr_output and args.motion != "turn":
        raise FleetError("--lorr-output writes the Start-Kit's output, of turning robots: leave out --motion grid")
    ticks_per_action = problem.agent_counter if problem is not None and args.motion == "turn" else 1
    if args.ticks is not None and _given(args, "--steps"):
        raise FleetError("--ticks and --steps both say how long to run: give one")
    check_settings(vars(args))
    _check_stations(warehouse, args.tasks)
    _check_orders(args)
    faults = _fault_model(args, warehouse)
    if problem is not None and problem.delay is not None and problem.delay.p_delay > 0:
        mine = _given(args, "--delay-p", "--delay-model", "--delay-steps", "--delay-durations")
        if mine:
            raise FleetError(f"{', '.join(mine)}: the delays come from the problem's delayConfig "
                             f"({args.problem}); leave {'it' if len(mine) == 1 else 'them'} out")
        more = {} if faults is None else {"breakdown_mtbf": faults.breakdown_mtbf, "breakdowns": faults.breakdowns,
                                          "repair_steps": faults.repair_steps, "closures": faults.closures}
        faults = problem.fault_model(**more)
    if faults is not None and args.learn_congestion:
        raise FleetError("--learn-congestion and faults (--delay-p, --breakdown-mtbf, --close) do not go together yet")
    table = goal_table(warehouse, args.tasks, args.route_memory, dense=args.learn_congestion, motion=args.motion)
    if args.record is None:  # the default: runs/<map or problem name>.mcap
        args.record = f"runs/{problem.name if problem else warehouse.name}.mcap"
    inputs = {"--map": warehouse.source, "--config": args.config}
    if problem is not None:
        inputs.update({"--problem": problem.source, "problem's map": warehouse.source})
    if args.heatmap and Path(args.heatmap).suffix.lower().lstrip(".") not in HEATMAP_FORMATS:
        raise FleetError(f"--heatmap {args.heatmap}: the picture's format comes from its suffix; use one of "
                         f"{', '.join('.' + f for f in HEATMAP_FORMATS)}")
    outputs: dict[str, Path] = {}
    for opt, text in (("--record", args.record), ("--heatmap", args.heatmap), ("--lorr-output", args.lorr_output)):
        if text and not (opt == "--record" and text == "none"):  # --record none: no recording
            outputs[opt] = _output(text, opt, {**inputs, **outputs})
    record = outputs.get("--record")
    progress = _Progress(f"simulating {args.robots} robots", getattr(args, "quiet", False))
    try:
        orders = {"pick_time": args.pick_time, "drop_time": args.drop_time, "order_rate": args.order_rate,
                  "backlog": args.backlog} if args.tasks == "pickpack" else {}
        if problem is None:
            tasks, starts = args.tasks, args.starts
        else:
            from fleet.envs.lorr import LoRRPool

            tasks = LoRRPool(problem) if problem.edition == 2026 else LoRRTasks(problem)
            starts = problem.start_cells
        ticks = args.ticks if args.ticks is not None else (args.steps * ticks_per_action if ticks_per_action > 1
                                                           else None)
        _say_if_compiling("simulate")
        result = simulate(warehouse, args.robots, args.steps, seed=args.seed, tasks=tasks, starts=starts,
                          table=table, record=record, step_seconds=args.step_seconds, progress=progress,
                          learn_congestion=args.learn_congestion, faults=faults,
                          fault_response=args.fault_response, motion=args.motion, agent_counter=ticks_per_action,
                          ticks=ticks, lorr_output=args.lorr_output, step_budget=args.step_budget,
                          step_iterations=args.step_iterations, lanes=args.lanes, **orders)
    finally:
        progress.close()
    if args.heatmap:
        from fleet.metrics import save_heatmap

        note = _write_safely(Path(args.heatmap), "--heatmap", "the heatmap",
                             lambda path: save_heatmap(warehouse, result.metrics["congestion"], path))
        if note:
            print(note, file=sys.stderr)
    if args.json:
        out = result.to_dict()
        out["record"] = str(record) if record else None
        print(json.dumps(out))
    else:
        what = (f"{problem.name} (LoRR {problem.edition}, {problem.strategy} tasks)" if problem
                else f"{warehouse.name}: {args.robots} robots, {args.tasks} tasks")
        if args.motion == "turn":
            what += ", turning robots"

        if problem:
            what = f"{what}: {args.robots} robots on {warehouse.name}"
        print(f"{what}, {result.steps} steps, seed {args.seed}")
        m = result.metrics
        shares = m["robot_shares"]
        if "pool" in m:
            pool = m["pool"]
            print(f"  tasks finished   {pool['tasks_finished']} in {pool['ticks']} ticks ({pool['ticks_per_action']} "
                  f"per forward or turn), {pool['errands']} errands reached")
        print(f"  {'errands reached' if 'pool' in m else 'tasks completed'}  {result.tasks_completed}  "
              f"({result.throughput:.3f} per step, "
              f"{m['throughput_per_hour']:.0f} per hour at {args.step_seconds:g} s per step)")
        if m["task_time_median"] is not None:
            print(f"  task time        median {m['task_time_median']:.0f} steps, 95th percentile "
                  f"{m['task_time_p95']:.0f}")
        if "orders_delivered" in m:
            print(f"  orders           {m['orders_delivered']} delivered ({m['orders_per_hour']:.0f} per hour), "
                  f"{m['orders_arrived']} arrived, {m['orders_waiting']} waiting at the end")
            if m["order_cycle_time_median_s"] is not None:
                print(f"  order cycle time median {m['order_cycle_time_median_s']:.0f} s, 95th percentile "
                      f"{m['order_cycle_time_p95_s']:.0f} s (arrival to delivery)")
            for st in m["stations"]:
                print(f"  station {tuple(st['cell'])}  busy {st['busy']:.0%}, queue mean {st['queue_mean']:.2f}, "
                      f"longest {st['queue_max']}")
        print(f"  robots           {shares['moving']:.0%} moving, {shares['waiting']:.0%} waiting, "
              f"{shares['working']:.0%} working, {shares['idle']:.0%} idle")
        print(f"  collisions       {result.collisions}")
        if "faults" in m:
            f = m["faults"]
            print(f"  faults           {f['delays']} delays, {f['breakdowns']} breakdowns: {f['robot_steps_lost']} "
                  f"robot-{f.get('unit', 'step')}s lost ({f['robot_steps_lost_share']:.1%}); goals cut off by closed "
                  "cells: "
                  f"{f['unreachable_goals']} ({f['response']} response)")
        print(f"  planner          {result.ms_per_step:.2f} ms per step (longest step {m['ms_per_step_max']:.0f} ms, "
              f"99th percentile {m['ms_per_step_p99']:.1f} ms)")
        if "step_budget" in m:
            b = m["step_budget"]
            if b["seconds"] is not None:
                print(f"  step budget      {b['seconds']:g} s: {b['steps_over']} steps over it, "
                      f"{b['steps_over_10pct']} more than 10 % over; {b['lns_neighbourhoods_per_step']:.0f} LNS "
                      "neighbourhoods per step")
            else:
                print(f"  step budget      {b['iterations']} LNS iterations per step "
                      f"({b['lns_neighbourhoods_per_step']:.0f} made a neighbourhood)")
            lanes = m["guidance"]["lanes"]
            print(f"  lanes            {f'crisscross, {lanes:g} steps against a lane' if lanes else 'none'}")
        if args.learn_congestion:
            k = result.stats.get("relearned", 0)
            print(f"  routes           learned again {k} time{'' if k == 1 else 's'} from where robots waited "
                  "(--learn-congestion)")
        if record:
            fit = "" if warehouse.name == "seed" else f" --map {args.problem and warehouse.source or args.map}"
            kind = "pickpack" if args.tasks == "pickpack" else "endpoints"
            print(f"  recording        {record}  (its Foxglove layout: fleet layout{fit} --tasks {kind})")
        if args.lorr_output:
            print(f"  LoRR output      {args.lorr_output}  (the Start-Kit's output format)")
    return 0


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


def _fault_model(args: argparse.Namespace, warehouse: Warehouse, sweep: bool = False):
    """The ``FaultModel`` the options describe (``None``: no faults), and for a
    sweep the fault axis: ``(model, axis name or None, values)``."""
    from fleet.envs.faults import FaultModel, parse_closure, parse_steps

    delay = _numbers(args.delay_p, "--delay-p", float, 0.0, 1.0) if args.delay_p not in (None, "") else [0.0]
    mtbf = (_numbers(args.breakdown_mtbf, "--breakdown-mtbf", float, 0.0) if args.breakdown_mtbf not in (None, "")
            else [0.0])
    if not sweep and (len(delay) > 1 or len(mtbf) > 1):
        raise FleetError("--delay-p and --breakdown-mtbf take one value here (lists are for fleet sweep)")
    if len(delay) > 1 and len(mtbf) > 1:
        raise FleetError("sweep one fault rate at a time: --delay-p or --breakdown-mtbf, not both as lists")
    if any(0 < m < 1 for m in mtbf):
        raise FleetError(f"--breakdown-mtbf {args.breakdown_mtbf}: a mean time between failures is at least 1 step "
                         "(0: no breakdowns)")
    repair = str(args.repair_steps).strip()
    if repair == "never":
        repair_steps = None
    elif repair.isdigit() and int(repair) >= 1:
        repair_steps = int(repair)
    else:
        raise FleetError(f"--repair-steps {args.repair_steps!r}: expected a whole number of steps >= 1 or 'never'")
    closures = []
    for text in args.close or []:
        rc, start, end = parse_closure(text)
        closures.append((warehouse.cell_id(rc, what=f"--close {text}: the cell"), start, end))
    scripted = []
    for text in args.breakdown or []:
        robot, _, step = str(text).partition("@")
        if not (robot.strip().isdigit() and step.strip().isdigit() and int(step) >= 1):
            raise FleetError(f"--breakdown {text!r}: expected ROBOT@STEP, e.g. 3@100 (robot 3 at step 100)")
        scripted.append((int(robot), int(step)))
    model = FaultModel(delay_p=delay[0], delay_model=args.delay_model,
                       delay_steps=parse_steps(args.delay_steps), delay_durations=args.delay_durations,
                       breakdown_mtbf=mtbf[0] or None, breakdowns=tuple(scripted), repair_steps=repair_steps,
                       closures=tuple(closures))
    axis, values = None, [None]
    if len(delay) > 1:
        axis, values = "delay_p", delay
    elif len(mtbf) > 1:
        axis, values = "breakdown_mtbf", mtbf
    if not sweep:
        return model if model.active else None
    return model, axis, values


def _check_orders(args: argparse.Namespace) -> None:
    """Order options are for pickpack runs, and must make sense."""
    if args.tasks != "pickpack":
        given = [f"--{k.replace('_', '-')}" for k in ("order_rate", "backlog") if getattr(args, k, None) is not None]
        if given:
            verb = "need" if len(given) > 1 else "needs"
            raise FleetError(f"{' and '.join(given)} {verb} --tasks pickpack (the orders model), not {args.tasks}")
    check_settings({k: getattr(args, k, None) for k in ("pick_time", "drop_time", "order_rate", "backlog",
                                                         "step_seconds")})


def _check_stations(warehouse: Warehouse, tasks: str) -> None:
    """Pickpack tasks need packaging stations on the map."""
    if tasks == "pickpack" and warehouse.station_ids.size == 0:
        raise FleetError(f"{warehouse.source or warehouse.name}: pickpack tasks need packaging stations and the map "
                         "has none: add some with --stations R,C;R,C, or use --tasks endpoints")


def _check_world(warehouse: Warehouse, robots: int, tasks: str, starts: str, route_memory=None) -> None:
    """The map, tasks and starts of a run, checked once, before any worker
    starts: the route table is set up as ``fleet simulate`` sets it up, and an
    environment of the largest fleet is set up and reset (their ``FleetError``
    is the one line the user sees, the same as ``fleet simulate``'s)."""
    from fleet.envs.warehouse_v0 import parallel_env
    from fleet.sim import goal_table

    _check_stations(warehouse, tasks)
    goal_table(warehouse, tasks, route_memory)  # learns nothing yet: each goal is learned when first asked for
    hint = " (use --starts random)" if starts == "homes" and len(warehouse.home_ids) == 0 else ""
    try:
        parallel_env(map=warehouse, n_robots=robots, tasks=tasks, starts=starts, max_cycles=1).reset(seed=0)
    except FleetError as exc:
        raise FleetError(f"{exc}{hint}") from None


def _cmd_sweep(args: argparse.Namespace) -> int:
    from fleet.planners.routes import parse_memory
    from fleet.sweep import SweepSpec, main_sweep, parse_counts

    warehouse = _load(args)  # a bad map or station fails here, before any worker starts
    faults, axis, rates = _fault_model(args, warehouse, sweep=True)
    robots = parse_counts(args.robots, "--robots")
    seeds = parse_counts(args.seeds, "--seeds")
    if min(robots) < 1:
        raise FleetError(f"--robots: fleet sizes must be at least 1, got {args.robots!r}")
    check_settings({"steps": args.steps})  # the seeds and sizes: parse_counts takes whole numbers >= 0 only
    _check_orders(args)
    _check_world(warehouse, max(robots), args.tasks, args.starts, args.route_memory)
    out = _output(args.out, "--out", {"--map": warehouse.source}, folder=True)
    spec = SweepSpec(map=str(args.map), steps=args.steps, tasks=args.tasks, starts=args.starts, stations=args.stations,
                     pick_time=args.pick_time, drop_time=args.drop_time, order_rate=args.order_rate,
                     learn_congestion=args.learn_congestion,
                     route_memory=None if args.route_memory is None else parse_memory(args.route_memory),
                     faults=faults if faults.active or axis else None, fault_axis=axis,
                     fault_response=args.fault_response)
    progress = _Progress(f"{len(robots) * len(seeds) * len(rates)} runs", getattr(args, "quiet", False))
    try:
        _say_if_compiling("sweep")
        summary, notes = main_sweep(spec, robots, seeds, args.engine, args.address, out, progress, rates)
    finally:
        progress.close()
    if args.json:
        print(json.dumps(summary))
    else:
        written = [f for f in ("results.csv", "summary.json", "throughput.png") if (Path(args.out) / f).exists()]
        print(f"{len(robots) * len(seeds) * len(rates)} runs in {summary['seconds']:.1f} s ({args.engine} engine); "
              f"results in {args.out}/{', '.join(written)}")
        orders = any("orders_per_hour_median" in p for p in summary["sizes"])
        head = ("robots" + (f"  {axis:>14}" if axis else "") + "  throughput (median, min..max)  free-flow  waiting"
                + ("  robot-steps lost" if spec.faults else ""))
        print(head + ("  orders/h  p95 cycle s" if orders else ""))
        for p in summary["sizes"]:
            rate = f"  {p['fault_rate']:>14g}" if axis else ""
            if p["throughput_median"] is None:
                print(f"{p['robots']:>6}{rate}  all {p['failed']} runs failed")
                continue
            spread = f"{p['throughput_median']:.3f} ({p['throughput_min']:.3f}..{p['throughput_max']:.3f})"
            line = f"{p['robots']:>6}{rate}  {spread:<30} {p['free_flow']:>9.2f}  {p['waiting_share']:>7.0%}"
            if spec.faults:
                line += f"  {p['robot_steps_lost_share']:>16.1%}"
            if "orders_per_hour_median" in p:
                p95 = p["order_cycle_time_p95_s_median"]
                line += f"  {p['orders_per_hour_median']:>8.0f}  {'-' if p95 is None else f'{p95:.0f}':>8}"
            print(line)
        if summary["knee"] is not None:
            print(f"knee: {summary['knee']} robots ({summary['knee_rule']})")
    for note in notes:
        print(note, file=sys.stderr)
    return 1 if summary["failed"] else 0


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
        _output(args.recover, "--recover", {"RUN.mcap": args.file})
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

    def fault_args(p: argparse.ArgumentParser, sweep: bool = False) -> None:
        g = p.add_argument_group("faults (fleet.envs.faults)")
        many = " (a list, e.g. 0,0.001,0.003: one sweep axis)" if sweep else ""
        g.add_argument("--delay-p", default=None, metavar="P",
                       help=f"chance per robot and step that a robot is delayed (default 0){many}")
        g.add_argument("--delay-model", choices=DELAY_MODELS, default="bernoulli",
                       help="bernoulli: each robot by itself; poisson: a stream of n*P delays a step for the fleet")
        g.add_argument("--delay-steps", default="2-8", metavar="MIN-MAX", help="how long a delay lasts (default 2-8)")
        g.add_argument("--delay-durations", choices=DURATION_MODELS, default="uniform",
                       help="delay lengths uniform in MIN..MAX or Gaussian about the middle (default uniform)")
        g.add_argument("--breakdown-mtbf", default=None, metavar="STEPS",
                       help=f"mean steps between breakdowns of one robot (default: none){many}")
        g.add_argument("--breakdown", action="append", default=None, metavar="ROBOT@STEP",
                       help="robot number ROBOT breaks down at step STEP (repeatable)")
        g.add_argument("--repair-steps", default="20", metavar="N|never",
                       help="steps a broken robot stays stopped, or never repaired (default 20)")
        g.add_argument("--close", action="append", default=None, metavar="R,C@FROM-TO",
                       help="close an aisle cell from step FROM to TO (repeatable; R,C@FROM- closes it for good)")
        g.add_argument("--fault-response", choices=FAULT_RESPONSES, default="robust",
                       help="robust (default); the baselines: replan (everybody at every fault), "
                            "wait (the whole fleet waits while a robot is delayed or stopped)")

    def order_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("--order-rate", type=float, metavar="R",
                       help="pickpack: orders arrive as a Poisson stream of R per hour (default: an endless backlog)")
        p.add_argument("--pick-time", type=float, default=PICK_TIME, metavar="S",
                       help=f"pickpack: seconds a robot spends picking at the endpoint (default {PICK_TIME:g})")
        p.add_argument("--drop-time", type=float, default=DROP_TIME, metavar="S",
                       help=f"pickpack: seconds a robot spends at the packaging station (default {DROP_TIME:g})")
        p.add_argument("--learn-congestion", action="store_true",
                       help="keep learning the shared Q-table from where robots wait, so routes avoid hot spots "
                            "(+3.6%% tasks per step at 200 robots on kiva-33x46, nothing at 60 or 100)")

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
    map_args(p)
    p.add_argument("--robots", type=int, default=4, help="fleet size (default 4)")
    p.add_argument("--steps", type=int, default=500, help="steps to simulate (default 500)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--tasks", choices=SIMULATE_CHOICES["tasks"], default="pickpack",
                   help="task model (default pickpack)")
    p.add_argument("--starts", choices=SIMULATE_CHOICES["starts"], default="random",
                   help="where robots start (default random)")
    p.add_argument("--step-seconds", type=float, default=1.0, help="simulated seconds per step (default 1)")
    p.add_argument("--motion", choices=("grid", "turn"), default=None,
                   help="grid: moves in four directions (the default, but with --problem); turn: robots with "
                        "headings drive forward and turn in place (the League of Robot Runners' model, the "
                        "default with --problem)")
    order_args(p)
    p.add_argument("--problem", metavar="FILE.json",
                   help="a League of Robot Runners problem (2023 or 2026 edition): its map, robots, starts, tasks, "
                        "ticks per action and delays")
    p.add_argument("--ticks", type=int, metavar="N",
                   help="with a 2026 problem: execution ticks to simulate, as the Start-Kit's --simulationTime "
                        "(default: --steps times its agentCounter)")
    p.add_argument("--lorr-output", metavar="FILE.json",
                   help="with --problem: also write the run in the Start-Kit's output format")
    p.add_argument("--step-budget", type=float, metavar="SECONDS",
                   help="plan with the anytime planner (EPIBT over short operations, guided by the windowed plans, "
                        "then windowed LNS), giving each step this much wall time in all; the JSON result holds "
                        "every step's planning time and the steps over the budget")
    p.add_argument("--step-iterations", type=int, metavar="N",
                   help="the anytime planner with N LNS neighbourhoods a step instead of a time budget: the same "
                        "seed gives the same run, bit for bit (0: EPIBT alone)")
    p.add_argument("--lanes", type=float, metavar="STEPS",
                   help="with the anytime planner: crisscross lanes (every row and column one way, alternately), a "
                        "move against its lane costing STEPS more; 0 for none (default: lanes of 1 where the robots "
                        "fill 55 %% of the free cells, none below)")
    p.add_argument("--backlog", type=int, metavar="N",
                   help="pickpack: orders waiting at the start (default: endless without --order-rate, 0 with it)")
    p.add_argument("--record", metavar="RUN.mcap",
                   help="MCAP file to record to (default runs/MAP.mcap, runs/seed.mcap for the built-in map; "
                        "'none' for no recording)")
    p.add_argument("--heatmap", metavar="FILE.png", help="draw where robots waited over the layout")
    route_memory_arg(p)
    fault_args(p)
    p.add_argument("--config", metavar="FILE.toml", help="settings from a TOML file (the command line wins)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_simulate)

    p = _subcommand(sub, "sweep", "simulate many fleet sizes and seeds in parallel (local or Ray)",
                    ["fleet sweep --map seed --robots 2,4,6 --seeds 0-4 --starts random --out sweep/"])
    map_args(p)
    p.add_argument("--robots", default="20,40,...,200", help="fleet sizes, e.g. 20,40,...,200 (default)")
    p.add_argument("--seeds", default="0-9", help="seeds, e.g. 0-9 (default)")
    p.add_argument("--steps", type=int, default=1000, help="steps per run (default 1000)")
    p.add_argument("--tasks", choices=("pickpack", "endpoints"), default="endpoints",
                   help="task model (default endpoints: a sweep's defaults are the RHCR throughput protocol, where "
                        "fleet simulate's are the tutorial's pickpack run)")
    p.add_argument("--starts", choices=("homes", "random"), default="homes",
                   help="where robots start (default homes, the RHCR protocol's; maps without 'r' cells, such as "
                        "the seed map, need --starts random)")
    order_args(p)
    route_memory_arg(p)
    p.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="a process pool here, or Ray tasks (default local)")
    p.add_argument("--address", help="the Ray cluster to use (default: start a local Ray for the sweep)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for results.csv, summary.json, throughput.png")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    fault_args(p, sweep=True)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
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
    args.given = _given_dests(argv)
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
