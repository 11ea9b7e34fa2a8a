"""One-shot MAPF runs: a MovingAI scenario's agents and the route table that plans them.

``scenario_agents`` reads a ``.scen`` file's agents, checked against the
map; ``goal_routes`` makes the shared route table of their goals: one saved
by ``fleet train``, or a new one that learns each goal's routes ahead.
``fleet plan`` then hands both to ``fleet.planners.scheduler.Scheduler``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fleet.envs.errors import FleetError
from fleet.envs.maps import Cell, Warehouse

__all__ = ["goal_routes", "scenario_agents"]


def scenario_agents(warehouse: Warehouse, scen: str | Path, agents: int | None = None) -> list:
    """The first ``agents`` agents of ``scen`` (all by default), checked against the map."""
    from fleet.envs.scenarios import check_scen, read_scen

    found = read_scen(scen)
    check_scen(found, warehouse, scen)
    if agents is not None:
        if agents < 1 or agents > len(found):
            raise FleetError(f"--agents {agents}: {scen} has {len(found)} agents")
        found = found[:agents]
    return found


def goal_routes(warehouse: Warehouse, goals: Sequence[Cell], table: str | None = None,
                route_memory: Any = None) -> tuple[Any, float]:
    """The route table of ``goals`` (from the file ``table``, or learned now
    under ``route_memory``) and the seconds it took."""
    from fleet.planners.routes import DEFAULT_MEMORY, RouteTable, load_table

    t0 = time.perf_counter()
    if table:
        routes = load_table(table, warehouse, route_memory or DEFAULT_MEMORY)
    else:  # each goal's routes are learned ahead
        routes = RouteTable(warehouse, memory=route_memory or DEFAULT_MEMORY)
        routes.learn([warehouse.cell_id(g) for g in dict.fromkeys(goals)])
    return routes, time.perf_counter() - t0
