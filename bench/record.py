"""What recording to MCAP costs: wall time with and without it, and file size.

Protocol (issue 5): ``kiva-33x46.map``, 100 robots from the home cells, random
endpoint goals, 1000 steps, seed 0, through ``fleet.sim.simulate``; the same
run with ``record=None`` and with ``record=FILE``, ``--repeats`` pairs in one
process, the Q-table built once beforehand, the order within a pair swapped
from pair to pair. The recorder writes from a second process
(``fleet.logs.background``; ``--inline`` records in the loop's thread instead).

Figures: the overhead is the median recorded wall time over the median bare
one (the target: at most 15 % more); beside it, the median of the pairs' own
ratios and the best-of ratio, because this machine's two virtual cores are
shared with other machines and a run can take twice as long as its twin for
no reason of its own. The loop's CPU time (``time.thread_time``, which leaves
out time the host gave to others) is the steadiest figure; the writing
process's CPU time per step is printed too. The size is bytes per robot-step
(file bytes / (robots x (steps + 1))), target at most 60. For scale, the
issue measured ``mcap-protobuf-support`` at about 55,000 small messages per
second here, so one message per topic per step is the design.

At warehouse scale: ``--map warehouse-20-40-10-2-1.map --robots 2000 --steps
100`` (a map of ``../shared/maps/``; random starts where it has no homes).

Needs ``../shared/maps/`` beside the repository (skips with a message if it
is absent). Run: ``python bench/record.py [--repeats 5] [--inline] [--map M]
[--robots N] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

from _report import print_verdicts  # bench/ is on sys.path when a script in it runs

from fleet.config import RunConfig
from fleet.envs.maps import read_map
from fleet.logs import inspect
from fleet.planners.validate import validate_paths
from fleet.sim import goal_table, simulate

MAPS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "maps"
ROBOTS, STEPS = 100, 1000


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="pairs of runs (default 5)")
    ap.add_argument("--steps", type=int, default=STEPS, help=f"steps per run (default {STEPS})")
    ap.add_argument("--inline", action="store_true", help="record in the loop's own thread (the old way)")
    ap.add_argument("--map", default="kiva-33x46.map", help="a map of ../shared/maps/ (default kiva-33x46.map)")
    ap.add_argument("--robots", type=int, default=ROBOTS, help=f"fleet size (default {ROBOTS})")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    path = MAPS_DIR / args.map
    if not path.exists():
        print(f"bench/record.py needs {path} (the ../shared/maps/ folder beside the repository); skipping")
        return 0
    w = read_map(path)
    table = goal_table(w, "endpoints")
    starts = "homes" if len(w.home_ids) >= args.robots else "random"
    bare, recorded, sizes, cpu_bare, cpu_rec, writer = [], [], [], [], [], []

    def run(record):
        c0, w0 = time.thread_time(), resource.getrusage(resource.RUSAGE_CHILDREN)
        r = simulate(RunConfig(map=w, robots=args.robots, steps=args.steps, tasks="endpoints", record=record,
                               starts=starts), table=table, validate=False, record_process=not args.inline)
        w1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        return r, time.thread_time() - c0, (w1.ru_utime + w1.ru_stime) - (w0.ru_utime + w0.ru_stime)

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run.mcap"
        for k in range(args.repeats):
            pair = {}
            for kind in (("bare", "rec") if k % 2 == 0 else ("rec", "bare")):
                pair[kind] = run(out if kind == "rec" else None)
            (r, cb, _), (r2, cr, cw) = pair["bare"], pair["rec"]
            bare.append(r.seconds)
            recorded.append(r2.seconds)
            cpu_bare.append(cb)
            cpu_rec.append(cr)
            writer.append(cw)
            sizes.append(out.stat().st_size)
            if (r.tasks_completed, r.throughput) != (r2.tasks_completed, r2.throughput):
                print("CORRECTNESS FAILURE: recording changed the run", file=sys.stderr)
                return 1
        report = inspect(out, validate=validate_paths)
        if not report.ok:
            print(f"CORRECTNESS FAILURE: the recording fails its checks:\n{report}", file=sys.stderr)
            return 1
    b, rec = statistics.median(bare), statistics.median(recorded)
    overhead = rec / b - 1.0
    pair_overhead = statistics.median([x / y for x, y in zip(recorded, bare, strict=True)]) - 1.0
    best_overhead = min(recorded) / min(bare) - 1.0
    cpu_overhead = statistics.median(cpu_rec) / statistics.median(cpu_bare) - 1.0
    per_robot_step = statistics.median(sizes) / (args.robots * (args.steps + 1))
    figures = {
        "map": w.name, "robots": args.robots, "steps": args.steps, "repeats": args.repeats,
        "writer": "inline" if args.inline else "process",
        "bare_seconds": bare, "recorded_seconds": recorded, "overhead": overhead,
        "pair_overhead": pair_overhead, "best_overhead": best_overhead,
        "loop_cpu_bare": cpu_bare, "loop_cpu_recorded": cpu_rec, "loop_cpu_overhead": cpu_overhead,
        "writer_cpu_seconds": writer,
        "file_bytes": statistics.median(sizes), "bytes_per_robot_step": per_robot_step,
        "ms_per_step_bare": 1000 * b / args.steps, "ms_per_step_recorded": 1000 * rec / args.steps,
    }
    if args.json:
        print(json.dumps(figures))
        return 0
    where = "in the loop's thread" if args.inline else "by a second process"
    print(f"recording on {args.map}, {args.robots} robots, {args.steps} steps, written {where}; "
          f"{args.repeats} pairs, medians")
    print(f"  wall time without recording   {b:.2f} s ({1000 * b / args.steps:.2f} ms per step)")
    print(f"  wall time with recording      {rec:.2f} s ({1000 * rec / args.steps:.2f} ms per step)")
    print(f"  overhead                      {overhead:+.1%}   target <= +15 %")
    print(f"    median of the pairs' ratios {pair_overhead:+.1%}; best of each {best_overhead:+.1%}")
    print(f"  loop CPU time                 {statistics.median(cpu_bare):.2f} s bare, "
          f"{statistics.median(cpu_rec):.2f} s recorded ({cpu_overhead:+.1%})")
    if not args.inline:
        print(f"  writing process CPU time      {1000 * statistics.median(writer) / args.steps:.2f} ms per step")
    print(f"  file size                     {statistics.median(sizes) / 1e6:.2f} MB, "
          f"{per_robot_step:.1f} bytes per robot-step   target <= 60")
    print(f"  inspect                       all checks pass ({len(report.checks)})")
    print_verdicts([("overhead <= 15 %", overhead <= 0.15, f"{overhead:+.1%}"),
                    ("<= 60 bytes per robot-step", per_robot_step <= 60, f"{per_robot_step:.1f}")])
    return 0


if __name__ == "__main__":
    sys.exit(main())
