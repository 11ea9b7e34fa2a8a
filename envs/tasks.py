"""Task sources: where each robot goes next.

A task source hands each robot a goal cell and a phase name, first at reset and
then every time the robot reaches its goal; returning ``None`` ends the
robot's work (it is terminated, as the tutorial's episode ends at the
packaging area). Sources draw only from the generator they are handed (the
environment's own seeded one), so a seed fixes every task of a run.

=============== =============================================================
source          goals
=============== =============================================================
``single``      one trip to the nearest packaging station, then done (the
                tutorial's episode)
``pickpack``    lifelong: a uniformly random pick endpoint (``to_pick``), then
                the station nearest to it (``to_station``), then the next order
``endpoints``   lifelong: uniformly random pick endpoints one after another
                (the RHCR "KIVA" protocol, Li et al. 2021)
=============== =============================================================

Any object with the ``TaskSource`` methods can be passed instead.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from envs.errors import EnvError
from envs.maps import Warehouse

__all__ = [
    "PHASES",
    "EndpointTasks",
    "PickPackTasks",
    "SingleTrip",
    "TaskSource",
    "make_tasks",
    "nearest_station",
]

#: Phase names, in the order of their codes in ``WarehouseEnv`` arrays.
PHASES = ("to_pick", "to_station", "done", "crashed", "collided")
TO_PICK, TO_STATION = 0, 1


@runtime_checkable
class TaskSource(Protocol):
    """What the environment asks of a task source."""

    #: True when robots keep getting goals for ever (the episode only truncates).
    lifelong: bool

    def reset(self, warehouse: Warehouse, n_robots: int, rng: np.random.Generator) -> None:
        """Prepare for a new episode on this map."""

    def assign(self, robot: int, cell: int, rng: np.random.Generator) -> tuple[int, int] | None:
        """The next ``(goal cell id, phase code)`` of a robot standing on ``cell``
        (at reset, or just arrived at its goal), or ``None`` when it is done."""


def nearest_station(warehouse: Warehouse) -> np.ndarray:
    """``(n_cells,)`` id of the packaging station nearest to every cell (BFS
    distance; ties go to the lower id); a ``MapError`` if the map has none."""
    stations = warehouse.require_stations()
    depth = np.stack([warehouse.reach([int(s)]) for s in stations]).astype(np.int64)
    depth[depth < 0] = np.iinfo(np.int64).max
    return stations[depth.argmin(axis=0)]


def _other_endpoint(endpoints: np.ndarray, cell: int, rng: np.random.Generator) -> int:
    """A uniformly random endpoint other than ``cell`` (if it is one)."""
    if len(endpoints) == 1:
        return int(endpoints[0])
    while True:
        goal = int(endpoints[rng.integers(len(endpoints))])
        if goal != cell:
            return goal


def _endpoints_of(warehouse: Warehouse) -> np.ndarray:
    ep = warehouse.endpoint_ids
    if ep.size == 0:
        raise EnvError(f"{warehouse.name}: the map has no pick endpoints for these tasks")
    return ep


class SingleTrip:
    """One trip to the nearest packaging station, then done."""

    lifelong = False

    def reset(self, warehouse: Warehouse, n_robots: int, rng: np.random.Generator) -> None:
        self._nearest = nearest_station(warehouse)
        self._given = np.zeros(n_robots, dtype=bool)

    def assign(self, robot: int, cell: int, rng: np.random.Generator) -> tuple[int, int] | None:
        if self._given[robot]:
            return None
        self._given[robot] = True
        return int(self._nearest[cell]), TO_STATION


class PickPackTasks:
    """Lifelong orders: a random pick endpoint, then the station nearest to it."""

    lifelong = True

    def reset(self, warehouse: Warehouse, n_robots: int, rng: np.random.Generator) -> None:
        self._endpoints = _endpoints_of(warehouse)
        self._nearest = nearest_station(warehouse)
        self._phase = np.full(n_robots, -1, dtype=np.int64)

    def assign(self, robot: int, cell: int, rng: np.random.Generator) -> tuple[int, int] | None:
        if self._phase[robot] == TO_PICK:
            self._phase[robot] = TO_STATION
            return int(self._nearest[cell]), TO_STATION
        self._phase[robot] = TO_PICK
        return _other_endpoint(self._endpoints, cell, rng), TO_PICK


class EndpointTasks:
    """Lifelong: uniformly random pick endpoints one after another (RHCR's KIVA)."""

    lifelong = True

    def reset(self, warehouse: Warehouse, n_robots: int, rng: np.random.Generator) -> None:
        self._endpoints = _endpoints_of(warehouse)

    def assign(self, robot: int, cell: int, rng: np.random.Generator) -> tuple[int, int] | None:
        return _other_endpoint(self._endpoints, cell, rng), TO_PICK


_SOURCES = {"single": SingleTrip, "pickpack": PickPackTasks, "endpoints": EndpointTasks}


def make_tasks(tasks: str | TaskSource) -> TaskSource:
    """A task source from its name (``single``, ``pickpack``, ``endpoints``) or
    an object with the ``TaskSource`` methods."""
    if isinstance(tasks, str):
        if tasks not in _SOURCES:
            raise EnvError(f"tasks must be one of {', '.join(_SOURCES)} or a task source, got {tasks!r}")
        return _SOURCES[tasks]()
    if not isinstance(tasks, TaskSource):
        raise EnvError(f"tasks must be one of {', '.join(_SOURCES)} or a task source, got {tasks!r}")
    return tasks
