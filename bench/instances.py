"""Dense LoRR instances of our own, written as LoRR 2023 problem files.

Issue 20's tuning instances: the map and the task file of a LoRR problem
(by default ``TR23-random``: random-32-32-20, 819 free cells), ``N`` robots
at seeded random distinct free start cells (``np.random.default_rng(seed)``
choosing from the map's free cells in row-major order), round-robin tasks,
one revealed per robot. Bigger fleets on the warehouse maps are built the
same way from their 8,000-robot files: the first robots of the file keep
their starts and the rest are added at seeded free cells.

The files are the competition's own format, so that fleet (``fleet simulate
--problem``) and the peers (the Start-Kit, WPPL) read the very same instance::

    python bench/instances.py --robots 200 400 600 800 --out /some/scratch/folder
    python bench/instances.py --base ../shared/lorr/2023/warehouse_large_8000.json --robots 10000 --keep-starts \
        --out DIR

Needs ``../shared/lorr/`` beside the repository (or ``--base``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TR23_RANDOM = ROOT.parent / "shared" / "lorr" / "2023-test" / "random.domain" / "TR23-random.json"


def write_instance(base: Path, robots: int, out: Path, seed: int = 0, keep_starts: bool = False) -> Path:
    """Write ``base``'s map and tasks with ``robots`` robots to the folder
    ``out``; returns the problem file. Every robot starts at a seeded random
    free cell, all distinct; with ``keep_starts`` the base's robots keep
    their starts, in order, and only the robots beyond them are placed so."""
    from fleet.envs.lorr import read_problem

    problem = read_problem(base)
    w = problem.warehouse
    spec = json.loads(base.read_text(encoding="utf-8"))
    if robots > w.n_cells:
        raise SystemExit(f"{robots} robots do not fit on {w.name}'s {w.n_cells} free cells")
    out.mkdir(parents=True, exist_ok=True)
    for key in ("mapFile", "taskFile"):
        src = base.parent / spec[key]
        (out / spec[key]).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, out / spec[key])
    linear = np.array([r * w.width + c for r, c in w.cells_of(range(w.n_cells))], dtype=np.int64)
    rng = np.random.default_rng(seed)
    if not keep_starts:
        starts = rng.choice(w.n_cells, size=robots, replace=False)
    else:
        keep = problem.starts[:robots].astype(np.int64)
        free = np.setdiff1d(np.arange(w.n_cells), keep)
        starts = np.concatenate([keep, rng.choice(free, size=robots - len(keep), replace=False)])
    name = f"{w.name}_{robots}"
    agents = out / "agents" / f"{name}.agents"
    agents.parent.mkdir(parents=True, exist_ok=True)
    agents.write_text(f"{robots}\n" + "".join(f"{v}\n" for v in linear[starts]), encoding="utf-8")
    spec.update({"agentFile": f"agents/{name}.agents", "teamSize": robots})
    path = out / f"{name}.json"
    path.write_text(json.dumps(spec, indent=4), encoding="utf-8")
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", type=Path, default=TR23_RANDOM, help="the LoRR problem whose map and tasks are used")
    ap.add_argument("--robots", type=int, nargs="+", default=[200, 400, 600, 800])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep-starts", action="store_true", help="the base's robots keep their starts (the 10,000-robot "
                    "instances from the 8,000-robot files)")
    ap.add_argument("--out", type=Path, required=True, help="a folder outside the repository")
    args = ap.parse_args(argv)
    if not args.base.exists():
        print(f"{args.base} is absent (the LoRR problems belong in ../shared/lorr/): nothing to write")
        return 0
    for n in args.robots:
        print(write_instance(args.base, n, args.out, args.seed, args.keep_starts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
