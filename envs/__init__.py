"""The world: warehouse maps, grid dynamics, scenarios, tasks and orders, League
of Robot Runners problems, the ``World`` that steps robots by those rules, and
the PettingZoo environment over it (``fleet.envs.warehouse_v0``, imported on its own)."""

from fleet.envs.errors import EnvError, FleetError, MapError, ScenarioError
from fleet.envs.lorr import LoRRTasks, Problem, read_problem
from fleet.envs.maps import (
    ACTIONS,
    BUILTIN_MAPS,
    OFFSETS,
    Cell,
    Kind,
    Warehouse,
    load_map,
    parse_cells,
    parse_map,
    read_map,
)
from fleet.envs.tasks import EndpointTasks, Order, PickPackTasks, SingleTrip, TaskSource
from fleet.envs.world import Rules, StepResult, World

__all__ = [
    "ACTIONS",
    "BUILTIN_MAPS",
    "Cell",
    "EndpointTasks",
    "EnvError",
    "FleetError",
    "Kind",
    "LoRRTasks",
    "MapError",
    "OFFSETS",
    "Order",
    "PickPackTasks",
    "Problem",
    "Rules",
    "ScenarioError",
    "SingleTrip",
    "StepResult",
    "TaskSource",
    "Warehouse",
    "World",
    "load_map",
    "parse_cells",
    "parse_map",
    "read_map",
    "read_problem",
]
