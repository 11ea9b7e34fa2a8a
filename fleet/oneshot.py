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

__all__ = ["goal_routes", "scenario_agents", "scenario_map"]


def scenario_agents(warehouse: Warehouse, scen: str | Path, agents: int | None = None) -> list:
    """The first ``agents`` agents of ``scen`` (all by default), checked against the map."""
    from fleet.envs.scenarios import check_scen, read_scen

    found = read_scen(scen)
    check_scen(found, warehouse, scen)
    if agents is not None:
        if agents < 1 or agents > len(found):
            raise FleetError(f"--agents {agents}: {scen} has {len(found)} agents")
        found = found[:agents]
    for what in ("start", "goal"):  # a mistake in the file, not a plan that cannot exist
        first: dict = {}
        for ag in found:
            cell = getattr(ag, what)
            if cell in first:
                raise FleetError(f"{scen}: line {ag.line}: {what} {cell} is also the {what} of the agent on line "
                                 f"{first[cell].line}: two robots cannot share one")
            first[cell] = ag
    return found


def scenario_map(scen: str | Path) -> str:
    """The map ``scen`` names (its first agent's map field): the file of that
    name beside the scenario, or else a built-in map of that name (``seed``
    for ``seed.map``). ``FleetError`` when it is neither."""
    from fleet.envs.maps import BUILTIN_MAPS
    from fleet.envs.scenarios import read_scen

    first = read_scen(scen)[0]
    beside = Path(scen).parent / first.map_name
    if beside.is_file():
        return str(beside)
    if Path(first.map_name).stem in BUILTIN_MAPS and Path(first.map_name).name == first.map_name:
        return Path(first.map_name).stem
    raise FleetError(f"{scen}: line {first.line}: the map it names, {first.map_name!r}, is not beside it "
                     f"(no {beside}); give the map with --map")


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
