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
import math
import signal
import sys
import threading
from collections.abc import Sequence

from fleet import __version__
from fleet.cli_run import regress_command, simulate_command, sweep_command
from fleet.cli_tools import (
    inspect_command,
    layout_command,
    map_generate_command,
    map_show_command,
    plan_command,
    render_command,
    route_command,
    train_command,
    view_command,
)
from fleet.config import add_arguments
from fleet.envs.errors import FleetError
from fleet.training import AUTO_TUTORIAL_CELLS, AUTO_TUTORIAL_PAIRS

__all__ = ["build_parser", "main"]

#: ``fleet sweep``'s axes and output folder by default; every other setting of its runs is ``RunConfig``'s.
SWEEP_ROBOTS = "2,4,6,8"
SWEEP_SEEDS = "0-4"
SWEEP_OUT = "runs/sweep"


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


def _subcommand(sub, name: str, summary: str, examples: list[str]) -> argparse.ArgumentParser:
    """A subcommand with its one-line description and examples in its ``--help``."""
    return sub.add_parser(name, help=summary, description=summary[0].upper() + summary[1:] + ".",
                          epilog="examples:\n" + "".join(f"  {e}\n" for e in examples),
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def _output_flags(p: argparse.ArgumentParser, json_help: str, progress: bool = False) -> None:
    """``--json`` (what it prints) and, for long work, ``--quiet`` (no progress on stderr)."""
    p.add_argument("--json", action="store_true", help=json_help)
    if progress:
        p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _map_args(p: argparse.ArgumentParser, positional: bool = False) -> None:
    if positional:
        p.add_argument("map", metavar="MAP", help="a built-in map (seed) or a .map file")
    else:
        p.add_argument("--map", default="seed", help="a built-in map (seed) or a .map file (default seed)")
    p.add_argument("--stations", metavar="R,C;R,C", help="add packaging stations at these cells")


def _train_parser(sub) -> None:
    p = _subcommand(sub, "train", "learn a shared Q-table and save it (.npz)",
                    ["fleet train --map seed --until-optimal --out q.npz"])
    _map_args(p)
    p.add_argument("--goals", choices=("stations", "endpoints"), default="stations",
                   help="goal cells of the table (default stations)")
    p.add_argument("--goal", action="append", metavar="R,C", help="a goal cell (repeatable; replaces --goals)")
    _add_training_args(p)
    p.add_argument("--until-optimal", action="store_true", help="train until every greedy route is shortest")
    p.add_argument("--bfs-check", action="store_true",
                   help="prioritised mode: also check every route against BFS for optimal_fraction (slow on big maps)")
    p.add_argument("--out", required=True, metavar="Q.npz", help="where to save the table")
    _output_flags(p, "print a JSON summary", progress=True)
    p.set_defaults(func=train_command)


def _route_parser(sub) -> None:
    p = _subcommand(sub, "route", "print learned routes to (or from) the packaging stations",
                    ["fleet route --map seed --from 3,9", "fleet route --map seed --from 3,9 --from-station --json"])
    _map_args(p)
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--from", dest="start", metavar="R,C", help="the route from this cell")
    which.add_argument("--all", action="store_true", help="the routes from every aisle cell")
    way = p.add_mutually_exclusive_group()
    way.add_argument("--to-station", action="store_true", help="to the station (the default)")
    way.add_argument("--from-station", action="store_true", help="the reversed route, out of the station")
    p.add_argument("--goal", metavar="R,C", help="route to this goal instead of the nearest station")
    p.add_argument("--table", metavar="Q.npz", help="a table saved by fleet train (default: train now)")
    _add_training_args(p)
    _output_flags(p, "print JSON")
    p.set_defaults(func=route_command)


def _plan_parser(sub) -> None:
    p = _subcommand(sub, "plan", "plan a MovingAI scenario: conflict-free paths for every robot",
                    ["fleet plan --map MAP.map --scen MAP-random-1.scen --agents 100 --time-limit 30"])
    _map_args(p)
    p.set_defaults(map=None)
    p.add_argument("--scen", required=True, metavar="SCEN",
                   help="a MovingAI .scen file; without --map, the map it names, beside it (or a built-in map)")
    p.add_argument("--agents", type=int, metavar="N", help="the first N agents (default: all)")
    p.add_argument("--time-limit", type=float, default=30.0, metavar="S", help="seconds for the search (default 30)")
    p.add_argument("--improve", type=float, nargs="?", const=math.inf, default=0.0, metavar="S",
                   help="improve the first plan until S seconds from the start; --improve alone: until "
                        "--time-limit (default 0: the first plan)")
    p.add_argument("--table", metavar="Q.npz", help="a table from fleet train with every goal (default: learn now)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    route_memory_arg(p)
    _output_flags(p, "print JSON with every path", progress=True)
    p.set_defaults(func=plan_command)


def _regress_parser(sub) -> None:
    p = _subcommand(sub, "regress", "run scheduler regression scenarios against their baselines",
                    ["fleet regress tests/scenarios"])
    p.add_argument("dir", metavar="DIR", help="a folder of *.toml scenarios")
    p.add_argument("--update", action="store_true", help="rewrite the baselines with this run's figures")
    p.set_defaults(func=regress_command)


def _simulate_parser(sub) -> None:
    p = _subcommand(sub, "simulate", "run the lifelong fleet simulation (and record it for Foxglove)",
                    ["fleet simulate --robots 8 --steps 1000 --record runs/seed.mcap",
                     "fleet simulate --problem ../shared/lorr/2026/fulfill-example_2500.json --lorr-output out.json"])
    p.add_argument("--config", metavar="FILE.toml", help="settings from a TOML file (the command line wins)")
    _output_flags(p, "print the result as JSON", progress=True)
    add_arguments(p)
    p.set_defaults(func=simulate_command)


def _sweep_parser(sub) -> None:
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
                   help="mean steps between breakdowns of one robot (default 0: none); a list, e.g. 0,500,2000, "
                        "is one sweep axis")
    p.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="a process pool here, or Ray tasks (default local)")
    p.add_argument("--address", help="the Ray cluster to use (default: start a local Ray for the sweep)")
    p.add_argument("--out", default=SWEEP_OUT, metavar="DIR",
                   help=f"folder for results.csv, summary.json, throughput.png (default {SWEEP_OUT})")
    _output_flags(p, "print the summary as JSON", progress=True)
    add_arguments(p, exclude=("robots", "seed", "delay_p", "breakdown_mtbf", "problem", "ticks", "record", "heatmap",
                              "lorr_output"))
    p.set_defaults(func=sweep_command)


def _inspect_parser(sub) -> None:
    p = _subcommand(sub, "inspect", "summarise and check a recording (or recover a truncated one)",
                    ["fleet inspect runs/seed.mcap", "fleet inspect broken.mcap --recover fixed.mcap"])
    p.add_argument("file", metavar="RUN.mcap", help="a recording made by fleet simulate --record")
    p.add_argument("--recover", metavar="FIXED.mcap", help="copy every complete message of a damaged file here")
    _output_flags(p, "print the report as JSON")
    p.set_defaults(func=inspect_command)


def _view_parser(sub) -> None:
    p = _subcommand(sub, "view", "write a recording as one web page that plays it (no network, no install)",
                    ["fleet view runs/seed.mcap -o run.html", "fleet view big.mcap -o big.html --max-mb 10"])
    p.add_argument("file", metavar="RUN.mcap", help="a recording made by fleet simulate --record")
    p.add_argument("-o", "--out", required=True, metavar="PAGE.html", help="the page to write")
    p.add_argument("--max-mb", type=float, default=20.0, metavar="MB",
                   help="the page's largest size; a longer run keeps every k-th step, and says so (default 20)")
    p.set_defaults(func=view_command)


def _render_parser(sub) -> None:
    p = _subcommand(sub, "render", "draw a recording as a picture or an animation (needs matplotlib)",
                    ["fleet render runs/seed.mcap -o run.gif", "fleet render runs/seed.mcap -o frame.png --at 200"])
    p.add_argument("file", metavar="RUN.mcap", help="a recording made by fleet simulate --record")
    p.add_argument("-o", "--out", required=True, metavar="run.gif|run.mp4|frame.png",
                   help="the file to write: .gif or .mp4 (needs ffmpeg) for an animation, a picture suffix for one "
                        "frame")
    p.add_argument("--at", type=int, metavar="STEP", help="a picture's step (default the last)")
    p.add_argument("--frames", type=int, default=200, metavar="N",
                   help="an animation's frames, spread over the run (default 200)")
    p.add_argument("--fps", type=float, default=10.0, help="an animation's frames per second (default 10)")
    p.set_defaults(func=render_command)


def _layout_parser(sub) -> None:
    p = _subcommand(sub, "layout", "write the Foxglove layout for fleet's recordings",
                    ["fleet layout", "fleet layout --map kiva.map --tasks endpoints --out kiva-layout.json"])
    p.add_argument("--out", default="foxglove-layout.json", metavar="FILE",
                   help="where to write it (default foxglove-layout.json here; a folder: that file in it)")
    p.add_argument("--map", help="frame this map (a built-in name or a .map file) in the 3D panel")
    p.add_argument("--tasks", choices=("pickpack", "endpoints"),
                   help="endpoints: leave out the orders-waiting series, which such runs do not record")
    p.set_defaults(func=layout_command)


def _map_parser(sub) -> None:
    p = _subcommand(sub, "map", "show or generate warehouse maps",
                    ["fleet map show seed", "fleet map generate --blocks 6x4 > kiva.map"])
    msub = p.add_subparsers(dest="map_command", metavar="ACTION")
    msub.required = True
    s = msub.add_parser("show", help="print a map with its counts of each cell kind")
    _map_args(s, positional=True)
    s.set_defaults(func=map_show_command)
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
    g.set_defaults(func=map_generate_command)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fleet", description="Multi-robot warehouse fleet planner.")
    parser.add_argument("--version", action="version", version=f"fleet {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    _train_parser(sub)
    _route_parser(sub)
    _plan_parser(sub)
    _regress_parser(sub)
    _simulate_parser(sub)
    _sweep_parser(sub)
    _inspect_parser(sub)
    _view_parser(sub)
    _render_parser(sub)
    _layout_parser(sub)
    _map_parser(sub)
    return parser



def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    own_process = argv is None  # the fleet command itself, not a caller in its own program
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not argv:  # bare ``fleet``: the help, not an error
        parser.print_help()
        return 0
    args = parser.parse_args(argv)
    # SIGTERM (a scheduler's or a container's stop) ends a run as a Ctrl-C does: recording closed, outputs
    # written, the steps done reported; exit 143 (128 + 15) as a shell counts it.
    in_main = threading.current_thread() is threading.main_thread()
    before_term = signal.signal(signal.SIGTERM, _terminate) if in_main else None
    try:
        return args.func(args)
    except FleetError as exc:
        print(f"fleet: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as stop:
        # The files are closed by now: a second Ctrl-C changes nothing, in the
        # command's own process to its end (its exit waits for the recording's).
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if in_main else None
        try:
            print(f"fleet: {'terminated' if isinstance(stop, Terminated) else 'interrupted'}", file=sys.stderr)
        finally:
            if not own_process and previous is not None:
                signal.signal(signal.SIGINT, previous)
        return 143 if isinstance(stop, Terminated) else 130
    except BrokenPipeError:
        return 0
    finally:
        if before_term is not None and not own_process:
            signal.signal(signal.SIGTERM, before_term)


class Terminated(KeyboardInterrupt):
    """A SIGTERM, raised where Python handles it: every path that closes files on a Ctrl-C closes them."""


def _terminate(signum, frame) -> None:
    raise Terminated


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

