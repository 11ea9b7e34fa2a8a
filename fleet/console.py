"""What the ``fleet`` commands share: progress bars, the compile notice, reading a cell or a map.

The command line (``fleet.cli``) parses; its command modules (``fleet.cli_run``
for the simulations, ``fleet.cli_tools`` for the rest) call the library
and print. Both use these.
"""

from __future__ import annotations

import argparse
import sys

from fleet.envs.errors import FleetError
from fleet.envs.maps import Cell, Warehouse, load_map, parse_cells

__all__ = ["Progress", "load_warehouse", "parse_cell", "say_if_compiling"]


def parse_cell(text: str, what: str) -> Cell:
    if not text.strip():
        raise FleetError(f"{what}: expected one R,C, got {text!r}")
    cells = parse_cells(text, what=what)
    if len(cells) != 1:
        raise FleetError(f"{what}: expected one R,C, got {text!r}")
    return cells[0]


def load_warehouse(args: argparse.Namespace) -> Warehouse:
    stations = parse_cells(args.stations, what="--stations") if getattr(args, "stations", None) else None
    return load_map(args.map, stations=stations)


class Progress:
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



#: The commands whose first run compiles numba kernels, and the kernels whose cache says whether it will.
COMPILING = {"simulate": ("windowed_plans", "plan_robots"), "sweep": ("windowed_plans", "plan_robots"),
             "regress": ("windowed_plans", "plan_robots"), "plan": ("lacam", "search_kernel"),
             "train": ("sweeping", "sweep")}


def say_if_compiling(command: str) -> None:
    """Tell the user, on stderr, that the kernels are compiling (the first
    run after an install or an upgrade: 10 to 30 s of silence otherwise).
    Each command says it once its input has been read and checked, so that
    a mistake is still one error line."""
    import importlib

    from fleet.planners import kernel_cache

    module, name = COMPILING[command]
    kernel = getattr(importlib.import_module(f"fleet.planners.{module}"), name, None)
    if kernel is not None and kernel_cache.cold([kernel]):
        print("fleet: compiling the planner's kernels with numba (the first run after installing or upgrading "
              "only; 10 to 30 s) ...", file=sys.stderr, flush=True)
