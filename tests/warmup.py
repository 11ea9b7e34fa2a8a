"""Compile fleet's numba kernels ahead of the tests that need them.

``tests/conftest.py`` starts this in a second process when the suite begins
on a cold kernel cache (a fresh clone: each kernel compiles on its first
call and saves itself beside its module). The tests run on one core, so the
other core compiles here what they are about to load from the cache; a test
that gets to a kernel first compiles it itself, as it would have anyway.
Nothing here is checked: the tests check the same commands.
"""

from __future__ import annotations

import contextlib
import io
import sys
import tempfile
from pathlib import Path

RUNS = [
    ["simulate", "--robots", "2", "--steps", "3", "--record", "none"],
    ["simulate", "--map", "kiva-6x4", "--motion", "turn", "--robots", "6", "--steps", "3", "--record", "none"],
    ["simulate", "--map", "kiva-6x4", "--robots", "6", "--steps", "3", "--delay-p", "0.2", "--breakdown-mtbf", "20",
     "--record", "none"],
    ["simulate", "--map", "kiva-6x4", "--robots", "6", "--steps", "3", "--step-iterations", "5", "--record", "none"],
    ["simulate", "--map", "kiva-6x4", "--motion", "turn", "--robots", "6", "--steps", "3", "--step-iterations", "5",
     "--record", "none"],
]
# two robots that must pass in a corridor with one siding: prioritised planning, then LaCAM and LNS
MAP = "type octile\nheight 2\nwidth 9\nmap\n.........\n@@@@.@@@@\n"
SCEN = "version 1\n0\tm.map\t9\t2\t0\t0\t8\t0\t8\n0\tm.map\t9\t2\t8\t0\t0\t0\t8\n"


def main() -> None:
    from fleet.cli import main as fleet

    with tempfile.TemporaryDirectory() as d, contextlib.redirect_stdout(io.StringIO()), \
            contextlib.redirect_stderr(io.StringIO()):
        (Path(d) / "m.map").write_text(MAP)
        (Path(d) / "m.scen").write_text(SCEN)
        runs = [*RUNS, ["plan", "--map", str(Path(d) / "m.map"), "--scen", str(Path(d) / "m.scen"),
                        "--time-limit", "5", "--improve", "1"]]
        for argv in runs:
            try:
                fleet(argv)
            except (Exception, SystemExit):  # noqa: BLE001 - a warm-up: the tests report what breaks
                pass


if __name__ == "__main__":
    sys.exit(main())
