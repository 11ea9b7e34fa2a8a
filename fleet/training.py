"""Learning route tables for the ``fleet train`` and ``fleet route`` commands.

``train_table`` picks the training loop (``mode="auto"``: the tutorial's
exact loop on small maps, prioritised sweeping beyond) and learns the
table; ``learn_routes`` learns every goal's routes ahead into a
``RouteTable`` under a memory cap; ``bfs_fraction`` checks a table's routes
against BFS.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from fleet.envs.errors import FleetError
from fleet.envs.maps import Warehouse

__all__ = ["AUTO_TUTORIAL_CELLS", "AUTO_TUTORIAL_PAIRS", "bfs_fraction", "learn_routes", "train_table"]

#: ``--mode auto`` trains with the tutorial's loop on maps of up to this many
#: passable cells and (goal, cell) pairs, and by prioritised sweeping beyond, where
#: random episodes take seconds to minutes to reach every cell and sweeps take
#: hundredths of a second (``bench/qlearning.py`` measures both).
AUTO_TUTORIAL_CELLS = 400
AUTO_TUTORIAL_PAIRS = 20_000


def train_table(warehouse: Warehouse, goals, mode: str = "auto", episodes: int | None = None,
                discount: float | str = "auto", until_optimal: bool = False, seed: int = 0,
                route_memory: Any = None, progress: Callable[[str], Any] | None = None):
    """A table of routes to ``goals`` ("stations", "endpoints" or cells),
    learned by ``mode``; ``progress(what)`` makes a progress callback (with
    ``close``) for the work it names."""
    from fleet.planners.qlearning import train

    if mode == "auto":
        n_goals = len(goals) if isinstance(goals, list) else (
            len(warehouse.endpoint_ids) if goals == "endpoints" else max(1, len(warehouse.station_ids))
        )
        small = warehouse.n_cells <= AUTO_TUTORIAL_CELLS and n_goals * warehouse.n_cells <= AUTO_TUTORIAL_PAIRS
        mode = "tutorial" if small else "prioritised"
    if mode == "prioritised":
        return learn_routes(warehouse, goals, route_memory, progress)
    bar = progress(f"training ({mode})") if progress else None
    try:
        return train(warehouse, goals, mode=mode, episodes=episodes, discount=discount, until_optimal=until_optimal,
                     seed=seed, progress=bar)
    finally:
        if bar is not None:
            bar.close()


def learn_routes(warehouse: Warehouse, goals, memory, progress: Callable[[str], Any] | None = None):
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
    bar = progress("learning routes") if progress else None
    try:
        table.learn(progress=bar)
    finally:
        if bar is not None:
            bar.close()
    return table


def bfs_fraction(table) -> float:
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
