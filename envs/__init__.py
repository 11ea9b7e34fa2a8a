"""The world: warehouse maps, grid dynamics, scenarios (and, later, tasks and the PettingZoo env)."""

from envs.errors import FleetError, MapError, ScenarioError
from envs.maps import ACTIONS, BUILTIN_MAPS, OFFSETS, Cell, Kind, Warehouse, load_map, parse_cells, parse_map, read_map

__all__ = [
    "ACTIONS",
    "BUILTIN_MAPS",
    "Cell",
    "FleetError",
    "Kind",
    "MapError",
    "OFFSETS",
    "ScenarioError",
    "Warehouse",
    "load_map",
    "parse_cells",
    "parse_map",
    "read_map",
]
