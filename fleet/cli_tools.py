"""The ``fleet`` commands beside the simulations: ``train``, ``route``, ``plan``,
``inspect``, ``layout`` and ``map``.

Each calls the library and prints what it did; the work itself is in
``fleet.training`` (route tables), ``fleet.planners`` (one-shot plans),
``fleet.logs`` (recordings) and ``fleet.envs`` (maps).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from fleet.console import Progress, load_warehouse, parse_cell, say_if_compiling
from fleet.envs.errors import FleetError
from fleet.envs.maps import load_map
from fleet.outputs import output_path, write_safely
from fleet.settings import check_settings
from fleet.training import bfs_fraction, train_table

__all__ = ["inspect_command", "layout_command", "map_generate_command", "map_show_command", "plan_command",
           "render_command", "route_command", "train_command", "view_command"]


def _train(args: argparse.Namespace, warehouse, goals, until_optimal: bool):
    quiet = getattr(args, "quiet", False)
    return train_table(warehouse, goals, args.mode, args.episodes, args.discount, until_optimal, args.seed,
                       getattr(args, "route_memory", None), lambda what: Progress(what, quiet))


def train_command(args: argparse.Namespace) -> int:
    from fleet.planners.bfs import distance_table, optimal_fraction
    from fleet.planners.routes import RouteTable

    warehouse = load_warehouse(args)
    out = output_path(args.out, "--out", {"--map": warehouse.source})  # before the training, not after it
    goals = [parse_cell(g, "--goal") for g in args.goal] if args.goal else args.goals
    say_if_compiling("train")
    table = _train(args, warehouse, goals, args.until_optimal)
    write_safely(out, "--out", "the table", table.save)
    if isinstance(table, RouteTable):
        # Every slice passed the BFS-free certificate as it was learned; BFS only on request.
        fraction = bfs_fraction(table) if args.bfs_check else 1.0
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


def route_command(args: argparse.Namespace) -> int:
    from fleet.planners.routes import DEFAULT_MEMORY, load_table

    warehouse = load_warehouse(args)
    goal = parse_cell(args.goal, "--goal") if args.goal else None
    start = parse_cell(args.start, "--from") if args.start is not None else None  # --from "" is a mistake, not --all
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


def plan_command(args: argparse.Namespace) -> int:
    from fleet.oneshot import goal_routes, scenario_agents, scenario_map
    from fleet.planners.scheduler import Scheduler, UnsolvableError
    from fleet.planners.validate import validate_paths

    check_settings({"seed": args.seed, "time_limit": args.time_limit, "agents": args.agents})
    if args.improve == math.inf:  # --improve alone: to the time limit, as an anytime planner runs
        args.improve = args.time_limit
    check_settings({"improve": args.improve})
    if args.map is None:  # the map the scenario names, as MovingAI's tools find it
        args.map = scenario_map(args.scen)
    warehouse = load_warehouse(args)
    agents = scenario_agents(warehouse, args.scen, args.agents)
    starts, goals = [a.start for a in agents], [a.goal for a in agents]
    say_if_compiling("plan")
    table, learned = goal_routes(warehouse, goals, args.table, args.route_memory)
    try:
        plan = Scheduler(warehouse, table, seed=args.seed).solve(
            starts, goals, time_limit=args.time_limit, improve=args.improve,
            progress=None if args.quiet else _best_so_far(),
        )
    except UnsolvableError as exc:
        out = {"solved": False, "reason": str(exc), "sum_of_costs": 0, "makespan": 0, "seconds": 0.0,
               "lower_bound": 0, "paths": []}
        print(json.dumps(out) if args.json else f"unsolvable: {exc}")
        return 1
    if plan.solved:
        validate_paths(warehouse, plan.paths)
    if args.json:
        _print_plan_json({
            "solved": plan.solved,
            "sum_of_costs": plan.sum_of_costs,
            "makespan": plan.makespan,
            "seconds": round(plan.seconds, 4),
            "lower_bound": plan.lower_bound,
            "learning_seconds": round(learned, 4),
            "reason": plan.reason,
            "interrupted": bool(plan.stats.get("interrupted", False)),
        }, plan.paths if plan.solved else ())
    elif plan.solved:
        ratio = plan.sum_of_costs / plan.lower_bound if plan.lower_bound else 1.0
        # The bound is the sum of the table's trip lengths: a lower bound only where they are shortest.
        certified = table.is_optimal()
        bound = "lower bound" if certified else "sum of the table's trips (not a lower bound: the table is not optimal)"
        print(f"solved {len(agents)} robots on {warehouse.name}: sum of costs {plan.sum_of_costs} "
              f"({ratio:.4f} x the {bound} {plan.lower_bound}), makespan {plan.makespan}")
        print(f"planning {plan.seconds:.2f} s ({plan.stats.get('method')}, {plan.stats.get('repairs', 0)} repairs), "
              f"learning the Q-routes {learned:.2f} s; validated: no collisions")
        if plan.stats.get("interrupted"):
            print("stopped by Ctrl-C: this is the best plan found until then")
    else:
        print(f"not solved: {plan.reason}")
    return 0 if plan.solved else 1


def _print_plan_json(head: dict, paths) -> None:
    """``json.dumps({**head, "paths": paths})`` and a newline, written a path at
    a time: 10,000 paths never become one string (nor a second copy as lists)."""
    out = sys.stdout
    out.write(json.dumps(head)[:-1] + ', "paths": [')
    for k, p in enumerate(paths):
        out.write((", " if k else "") + json.dumps([list(c) for c in p]))
    out.write("]}\n")


def _best_so_far(every: float = 1.0):
    """``Scheduler.solve``'s progress as lines on stderr: the first plan, then
    the best so far at most once every ``every`` seconds (Ctrl-C hands it back)."""
    last = [-every]

    def show(what: str, soc: int, lower_bound: int, seconds: float) -> None:
        if what == "lns" and seconds - last[0] < every:
            return
        last[0] = seconds
        ratio = f" ({soc / lower_bound:.4f} x the bound)" if lower_bound else ""
        note = "; Ctrl-C hands back the best so far" if what == "first" else ""
        print(f"  {seconds:7.2f} s  {'first plan' if what == 'first' else 'best so far'}: sum of costs {soc}"
              f"{ratio}{note}", file=sys.stderr, flush=True)

    return show


def layout_command(args: argparse.Namespace) -> int:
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


def inspect_command(args: argparse.Namespace) -> int:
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


def view_command(args: argparse.Namespace) -> int:
    """``fleet view``: the recording as one self-contained page (``fleet.view``)."""
    from fleet.logs.trajectories import read_trajectories
    from fleet.view import write_view

    if not (args.max_mb > 0):
        raise FleetError(f"--max-mb must be a number of megabytes > 0, got {args.max_mb}")
    out = output_path(args.out, "-o", {"RUN.mcap": args.file})
    info = write_safely(out, "-o", "the page", lambda path: write_view(read_trajectories(args.file), path,
                                                                      max_bytes=int(args.max_mb * 1e6)))
    kept = "every step" if info.stride == 1 else f"one step in {info.stride} (to stay under {args.max_mb:g} MB)"
    print(f"wrote {out}: {info.robots} robots, {info.frames} frames ({kept}), {info.bytes / 1e6:.1f} MB; "
          "open it in a browser")
    return 0


def render_command(args: argparse.Namespace) -> int:
    """``fleet render``: a picture or an animation of the recording (``fleet.render``)."""
    from fleet.logs.trajectories import read_trajectories
    from fleet.render import check_output, render

    if not (args.fps > 0):
        raise FleetError(f"--fps must be a number > 0, got {args.fps}")
    out = output_path(args.out, "-o", {"RUN.mcap": args.file})
    check_output(out, args.frames)  # before the recording is read
    run = read_trajectories(args.file)
    info = write_safely(out, "-o", "the picture", lambda path: render(run, path, at=args.at, frames=args.frames,
                                                                     fps=args.fps))
    what = f"step {info.steps[0]}" if len(info.steps) == 1 else f"{len(info.steps)} frames, steps {info.steps[0]} " \
        f"to {info.steps[-1]}"
    print(f"wrote {out}: {what}")
    return 0


def map_show_command(args: argparse.Namespace) -> int:
    warehouse = load_warehouse(args)
    print(warehouse.show())
    counts = warehouse.counts()
    inferred = " (inferred: aisle cells beside shelves)" if warehouse.endpoints_inferred else ""
    print(f"{warehouse.name}: {warehouse.height} rows x {warehouse.width} columns, {warehouse.n_cells} passable")
    print(f"  aisle {counts['aisle']}, shelf {counts['shelf']}, pick endpoint {counts['endpoint']}{inferred}, "
          f"robot home {counts['home']}, packaging station {counts['station']}")
    return 0


def map_generate_command(args: argparse.Namespace) -> int:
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
