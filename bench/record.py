"""What recording to MCAP costs: wall time with and without it, and file size.

Protocol (issue 5): ``kiva-33x46.map``, 100 robots from the home cells, random
endpoint goals, 1000 steps, seed 0, through ``fleet.sim.simulate``; the same
run with ``record=None`` and with ``record=FILE``, alternated ``--repeats``
times in one process (medians), the Q-table built once beforehand. The
overhead is the median recorded wall time over the median bare one; the size
is bytes per robot-step (file bytes / (robots x (steps + 1))). Targets: at
most 15 % more wall time and at most 60 bytes per robot-step. For scale, the
issue measured ``mcap-protobuf-support`` at about 55,000 small messages per
second here, so one message per topic per step is the design.

Needs ``../shared/maps/`` beside the repository (skips with a message if it
is absent). Run: ``python bench/record.py [--repeats 3] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

from _report import print_verdicts  # bench/ is on sys.path when a script in it runs

from envs.maps import read_map
from fleet.sim import goal_table, simulate
from logs import inspect
from planners.validate import validate_paths

MAPS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "maps"
ROBOTS, STEPS = 100, 1000


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="runs of each kind (default 3)")
    ap.add_argument("--steps", type=int, default=STEPS, help=f"steps per run (default {STEPS})")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    path = MAPS_DIR / "kiva-33x46.map"
    if not path.exists():
        print(f"bench/record.py needs {path} (the ../shared/maps/ folder beside the repository); skipping")
        return 0
    w = read_map(path)
    table = goal_table(w, "endpoints")
    bare, recorded, sizes = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run.mcap"
        for _ in range(args.repeats):
            r = simulate(w, ROBOTS, args.steps, table=table, validate=False)
            bare.append(r.seconds)
            r2 = simulate(w, ROBOTS, args.steps, table=table, validate=False, record=out)
            recorded.append(r2.seconds)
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
    per_robot_step = statistics.median(sizes) / (ROBOTS * (args.steps + 1))
    figures = {
        "map": "kiva-33x46", "robots": ROBOTS, "steps": args.steps, "repeats": args.repeats,
        "bare_seconds": bare, "recorded_seconds": recorded, "overhead": overhead,
        "file_bytes": statistics.median(sizes), "bytes_per_robot_step": per_robot_step,
        "ms_per_step_bare": 1000 * b / args.steps, "ms_per_step_recorded": 1000 * rec / args.steps,
    }
    if args.json:
        print(json.dumps(figures))
        return 0
    print(f"recording on kiva-33x46.map, {ROBOTS} robots, {args.steps} steps, median of {args.repeats} alternated runs")
    print(f"  wall time without recording   {b:.2f} s ({1000 * b / args.steps:.2f} ms per step)")
    print(f"  wall time with recording      {rec:.2f} s ({1000 * rec / args.steps:.2f} ms per step)")
    print(f"  overhead                      {overhead:+.1%}   target <= +15 %")
    print(f"  file size                     {statistics.median(sizes) / 1e6:.2f} MB, "
          f"{per_robot_step:.1f} bytes per robot-step   target <= 60")
    print(f"  inspect                       all checks pass ({len(report.checks)})")
    print_verdicts([("overhead <= 15 %", overhead <= 0.15, f"{overhead:+.1%}"),
                    ("<= 60 bytes per robot-step", per_robot_step <= 60, f"{per_robot_step:.1f}")])
    return 0


if __name__ == "__main__":
    sys.exit(main())
