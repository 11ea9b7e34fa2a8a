"""What recording costs per step: a measurement, not a test.

``python bench/recorder_step.py [robots] [steps] [map]`` records random
robots with ``Recorder.step`` (default 100 robots, 1000 steps, on
``../shared/maps/kiva-33x46.map`` or a 33 x 46 open grid when it is absent) and
prints the milliseconds per step (building the ``RobotState`` values, and
recording) and the bytes on disk per robot-step. Robots random-walk on
passable cells; one in 25 changes phase (and replans a 32-cell route) each
step, every robot replans every 16 steps, as the lifelong scheduler does, and
there are a few events per step.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fleet.envs.maps import Warehouse, load_map
from fleet.logs import Event, Recorder, RobotState, inspect

PHASES = ("to_pick", "to_station", "waiting", "parked")
_KIVA = Path(__file__).resolve().parents[2] / "shared" / "maps" / "kiva-33x46.map"


def states(warehouse: Warehouse, robots: int, steps: int, seed: int = 0):
    """Per step: (cells (n, 2) list, phase per robot, goal per robot, routes dict, events)."""
    rng = np.random.default_rng(seed)
    cells = warehouse.cells
    ids = rng.choice(warehouse.n_cells, size=robots, replace=False)
    phase = rng.integers(0, 2, robots)
    goal = rng.integers(0, warehouse.n_cells, robots)
    names = [f"robot_{i}" for i in range(robots)]
    for t in range(steps):
        # Each robot in turn tries a random move into a free cell: no two robots
        # ever share a cell or swap, as in a conflict-free plan.
        occupied = set(ids.tolist())
        wanted = warehouse.neighbors[ids, rng.integers(0, 4, robots)]
        for i in rng.permutation(robots):
            target = int(wanted[i])
            if target != warehouse.shelf and target not in occupied:
                occupied.discard(int(ids[i]))
                occupied.add(target)
                ids[i] = target
        flip = rng.random(robots) < 0.04
        phase = np.where(flip, rng.integers(0, 4, robots), phase)
        goal = np.where(flip, rng.integers(0, warehouse.n_cells, robots), goal)
        who = range(robots) if t % 16 == 0 else np.flatnonzero(flip)
        routes = {}
        for i in who:
            path = [int(ids[i])]
            for _ in range(31):
                nxt = int(warehouse.neighbors[path[-1], rng.integers(0, 4)])
                path.append(path[-1] if nxt == warehouse.shelf else nxt)
            routes[names[i]] = [(int(cells[p, 0]), int(cells[p, 1])) for p in path]
        events = [Event("info", names[i], "task_assigned", f"goal {tuple(cells[goal[i]])}")
                  for i in np.flatnonzero(flip)]
        yield (cells[ids].tolist(), [PHASES[p] for p in phase], cells[goal].tolist(), routes, events)


def main(argv: list[str]) -> None:
    robots = int(argv[0]) if argv else 100
    steps = int(argv[1]) if len(argv) > 1 else 1000
    if len(argv) > 2:
        warehouse = load_map(argv[2])
    elif _KIVA.exists():
        warehouse = load_map(_KIVA)
    else:
        warehouse = Warehouse(np.zeros((33, 46), dtype=np.uint8), name="open-33x46")
    data = list(states(warehouse, robots, steps))
    names = [f"robot_{i}" for i in range(robots)]
    best = None
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(3):
            path = Path(tmp) / "bench.mcap"
            build = record = 0.0
            with Recorder(path, warehouse, metadata={"robots": robots, "seed": 0}) as rec:
                for t, (cells, phases, goals, routes, events) in enumerate(data):
                    t0 = time.perf_counter()
                    rs = [RobotState(n, r, c, p, (g[0], g[1]))
                          for n, (r, c), p, g in zip(names, cells, phases, goals, strict=True)]
                    t1 = time.perf_counter()
                    metrics = {"tasks_completed": t, "throughput": t / (t + 1), "waiting": 3, "collisions": 0}
                    rec.step(t, rs, metrics, events, routes)
                    t2 = time.perf_counter()
                    build += t1 - t0
                    record += t2 - t1
                t0 = time.perf_counter()
            close = time.perf_counter() - t0
            size = path.stat().st_size
            run = (record, build, close, size)
            best = run if best is None or run[0] < best[0] else best
        report = inspect(path)
    record, build, close, size = best
    print(f"{warehouse.name}, {robots} robots, {steps} steps (best of 3)")
    print(f"Recorder.step: {1000 * record / steps:.3f} ms/step; building the RobotStates: "
          f"{1000 * build / steps:.3f} ms/step; close: {1000 * close:.1f} ms")
    failed = "; ".join(f"{c.name}: {c.reason}" for c in report.failed) or "none"
    print(f"file: {size} bytes, {size / (robots * steps):.1f} bytes per robot-step; failed checks: {failed}")


if __name__ == "__main__":
    main(sys.argv[1:])
