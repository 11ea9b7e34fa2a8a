"""The ``fleet`` commands that run simulations: ``simulate``, ``sweep`` and ``regress``.

Each reads its settings (``fleet.config.RunConfig``, from the options and
the ``--config`` file), calls the library and prints what it did.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from fleet.config import RunConfig, from_arguments
from fleet.console import Progress, say_if_compiling
from fleet.envs.errors import FleetError
from fleet.envs.maps import BUILTIN_MAPS
from fleet.outputs import output_path, same_file

__all__ = ["regress_command", "simulate_command", "sweep_command"]


def regress_command(args: argparse.Namespace) -> int:
    from fleet.regress import format_table, run_dir

    say_if_compiling("regress")
    outcomes = run_dir(args.dir, update=args.update)
    print(format_table(outcomes))
    failed = [o for o in outcomes if o.problems]
    stale = [o for o in outcomes if o.stale and not o.problems]
    tally = f"{len(outcomes) - len(failed) - len(stale)} passed, {len(failed)} failed"
    print(tally + (f", {len(stale)} stale" if stale else ""))
    if stale:
        print(f"refresh the stale baselines once the change is accepted: fleet regress {args.dir} --update")
    return 1 if failed or stale else 0


def _run_config(args: argparse.Namespace, **extra) -> RunConfig:
    """The run's settings: the ``--config`` file's, then the options given (which win)."""
    return from_arguments(args, getattr(args, "config", None), **extra)


def simulate_command(args: argparse.Namespace) -> int:
    from fleet.setup import prepare
    from fleet.sim import outputs, simulate

    config = _run_config(args)
    setup = prepare(config)
    if config.record is None:  # the command line's default: runs/<map or problem name>.mcap
        setup = dataclasses.replace(setup, config=config.replace(record=f"runs/{setup.name}.mcap"))
    files = _check_outputs(setup, outputs, args.config)
    progress = Progress(f"simulating {setup.robots} robots", getattr(args, "quiet", False))
    try:
        say_if_compiling("simulate")
        result = simulate(setup=setup, progress=progress)
    except KeyboardInterrupt as stop:  # Ctrl-C or SIGTERM: the files are closed; the steps done are reported
        progress.close()
        if getattr(stop, "result", None) is not None:
            _report(args, setup, stop.result, files, interrupted=True)
        raise
    finally:
        progress.close()
    if "heatmap_note" in result.metrics:
        print(result.metrics.pop("heatmap_note"), file=sys.stderr)
    _report(args, setup, result, files)
    return 0


def _report(args: argparse.Namespace, setup, result, files: dict, interrupted: bool = False) -> None:
    """The run's summary (or JSON) on stdout; ``interrupted``: of the steps done before a stop."""
    record = files.get("--record")
    if args.json:
        out = result.to_dict()
        out["record"] = str(record) if record else None
        out["interrupted"] = interrupted
        print(json.dumps(out), flush=True)
        return
    lines = _summary(setup, result, record)
    if interrupted:
        lines.insert(0, f"interrupted after {result.steps} of {setup.steps} steps: the figures are of the steps done")
    print("\n".join(lines), flush=True)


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
        fit = "" if w.name == "seed" else f" --map {c.map if c.map in BUILTIN_MAPS else w.source or c.map}"
        kind = "pickpack" if setup.tasks == "pickpack" else "endpoints"
        out.append(f"  recording        {record}  (its Foxglove layout: fleet layout{fit} --tasks {kind})")
    if c.lorr_output and setup.problem is None:
        from fleet.logs.planviz import map_beside

        out.append(f"  LoRR output      {c.lorr_output}  (the 2023 Start-Kit's format; PlanViz: "
                   f"python script/run.py --map {map_beside(c.lorr_output)} --plan {c.lorr_output})")
    elif c.lorr_output:
        out.append(f"  LoRR output      {c.lorr_output}  (the Start-Kit's output format)")
        if "lorr_output" in m:
            t = m["lorr_output"]
            k = t["entry_timeouts"]
            out.append(f"  LoRR timeouts    {k} planner call{'' if k == 1 else 's'} over the {t['time_limit_s']:g} s "
                       f"limit (numEntryTimeouts), longest call {t['longest_call_ms']:.0f} ms")
    return out


def _order_lines(m: dict) -> list[str]:
    """The orders and stations of a pickpack run."""
    if "orders_delivered" not in m:
        return []
    out = [f"  orders           {m['orders_delivered']} delivered ({m['orders_per_hour']:.0f} per hour), "
           f"{m['orders_arrived']} arrived, {m['orders_waiting']} waiting at the end; robots drove empty to a "
           f"pick {m['driving_empty_share']:.0%} of the time"]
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


def sweep_command(args: argparse.Namespace) -> int:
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
    progress = Progress(f"{len(robots) * len(seeds) * len(rates)} runs", getattr(args, "quiet", False))
    try:
        say_if_compiling("sweep")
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
