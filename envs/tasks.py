"""Task sources: where each robot goes next.

A task source hands each robot a goal cell and a phase name, first at reset and
then every time the robot is free again; returning ``None`` ends the robot's
work (it is terminated, as the tutorial's episode ends at the packaging area).
Sources draw only from the generator they are handed (the environment's own
seeded one), so a seed fixes every task of a run.

=============== =============================================================
source          goals
=============== =============================================================
``single``      one trip to the nearest packaging station, then done (the
                tutorial's episode)
``pickpack``    lifelong orders: an order names a pick endpoint
                (``to_pick``); after the pick time there, the robot takes it
                to a packaging station (``to_station``) and after the drop
                time there takes the next order. Orders come from a backlog
                or a Poisson stream (``PickPackTasks``)
``endpoints``   lifelong: uniformly random pick endpoints one after another
                (the RHCR "KIVA" protocol, Li et al. 2021)
=============== =============================================================

Any object with the ``TaskSource`` methods can be passed instead. A source
may also have the optional methods of ``OrderSource``: ``dwell`` (steps a
robot stays at a goal it reached: picking or dropping), ``tick`` (called once
per step, before any robot is assigned: orders arrive), and it may answer
``assign`` with ``(-1, IDLE)``, "nothing to do now": the environment then
asks again every step or, if the source has ``dispatch``, hands it all the
idle robots at once, once per step, to match them with waiting work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from fleet.envs.errors import EnvError
from fleet.envs.maps import Warehouse

__all__ = [
    "IDLE",
    "PHASES",
    "EndpointTasks",
    "Order",
    "OrderSource",
    "PickPackTasks",
    "SingleTrip",
    "TaskSource",
    "make_tasks",
    "nearest_station",
    "station_depth",
]

#: Phase names, in the order of their codes in ``WarehouseEnv`` arrays:
#: heading for a pick or a station, finished, out of the run, then at work on
#: a pick or a drop (held in place), and free with nothing to do.
PHASES = ("to_pick", "to_station", "done", "crashed", "collided", "picking", "dropping", "idle")
TO_PICK, TO_STATION, PICKING, DROPPING, IDLE = 0, 1, 5, 6, 7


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


@runtime_checkable
class OrderSource(TaskSource, Protocol):
    """A task source with work times and an order stream (all optional)."""

    def dwell(self, robot: int, phase: int) -> int:
        """Steps ``robot`` stays on the goal it just reached in ``phase``
        (``TO_PICK``: picking, ``TO_STATION``: dropping); 0 for none."""

    def tick(self, t: int, rng: np.random.Generator) -> None:
        """Step ``t`` has begun: orders due now arrive."""

    def dispatch(self, robots: list[int], cells: list[int], rng: np.random.Generator) -> dict[int, tuple[int, int]]:
        """Work for some of the idle ``robots`` (standing on ``cells``):
        robot -> ``(goal cell id, phase code)``; the others stay idle."""


def station_depth(warehouse: Warehouse) -> np.ndarray:
    """``(stations, n_cells)`` BFS distance from each packaging station (in
    ``warehouse.station_ids`` order) to every cell, int64, with unreachable
    cells as a huge number; a ``MapError`` if the map has none."""
    stations = warehouse.require_stations()
    depth = np.stack([warehouse.reach([int(s)]) for s in stations]).astype(np.int64)
    depth[depth < 0] = 1 << 40
    return depth


def nearest_station(warehouse: Warehouse) -> np.ndarray:
    """``(n_cells,)`` id of the packaging station nearest to every cell (BFS
    distance; ties go to the lower id); a ``MapError`` if the map has none."""
    return warehouse.require_stations()[station_depth(warehouse).argmin(axis=0)]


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


@dataclass
class Order:
    """One order's life, in steps: ``arrived`` in the backlog, ``assigned`` to
    ``robot``, ``picked`` (pick time done at ``pick``), ``delivered`` (drop
    time done at ``station``). Cells are ids; ``-1`` is "not yet"."""

    id: int
    pick: int
    arrived: int
    robot: int = -1
    assigned: int = -1
    picked: int = -1
    station: int = -1
    delivered: int = -1

    @property
    def cycle_time(self) -> int | None:
        """Steps from arrival to delivery (``None`` while undelivered)."""
        return self.delivered - self.arrived if self.delivered >= 0 else None


class PickPackTasks:
    """Lifelong pick-and-pack orders, the tutorial's story at fleet scale.

    An order names a pick endpoint, drawn uniformly. The robot that takes it
    drives there, stays ``pick_steps`` steps (``picking``), drives to a
    packaging station and stays ``drop_steps`` steps (``dropping``): the order
    is delivered when the drop is done, and the robot takes the next order.
    A station cell holds one robot, so a station serves one robot at a time
    and the others queue in the aisle. Of the stations, the robot heads for
    the one with the least distance plus ``drop_steps`` for every robot
    already bound there (the nearest, when drops take no time).

    Orders: with neither ``order_rate`` nor ``backlog`` every free robot takes
    a new order at once (an endless backlog; the order's cycle time then runs
    from that moment). ``backlog`` orders wait at step 0; ``order_rate``
    orders per hour arrive as a Poisson stream (``step_seconds`` per step).
    A free robot with no order waiting is ``idle`` until one comes. Once per
    step the waiting orders go, oldest first, each to the idle robot nearest
    its pick (BFS distance; ties to the lower index), as a warehouse's order
    dispatcher would; with the endless backlog a free robot simply takes a
    new order.

    >>> from fleet.envs.maps import load_map
    >>> w = load_map("seed")
    >>> src = PickPackTasks(pick_steps=2, backlog=1)
    >>> rng = np.random.default_rng(0)
    >>> src.reset(w, 2, rng)
    >>> [PHASES[p] for _, p in (src.assign(0, 0, rng), src.assign(1, 1, rng))]
    ['idle', 'idle']
    >>> task = src.dispatch([0, 1], [0, 1], rng)  # the one order, to the robot nearer its pick
    >>> len(task), PHASES[next(iter(task.values()))[1]], src.waiting
    (1, 'to_pick', 0)
    >>> src.dwell(0, TO_PICK)
    2
    """

    lifelong = True

    def __init__(
        self,
        pick_steps: int = 0,
        drop_steps: int = 0,
        order_rate: float | None = None,
        backlog: int | None = None,
        step_seconds: float = 1.0,
        assigner=None,
    ) -> None:
        #: anything with ``pairs(robot_rc, task_rc, chain)`` (``fleet.planners.assignment``): it chooses which
        #: idle robot takes which waiting order; None: the oldest order first, to the idle robot nearest its pick
        self.assigner = assigner
        for name, v in (("pick_steps", pick_steps), ("drop_steps", drop_steps)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise EnvError(f"{name} must be an integer >= 0, got {v!r}")
        if order_rate is not None and not (isinstance(order_rate, (int, float)) and math.isfinite(order_rate)
                                           and order_rate > 0):
            raise EnvError(f"order_rate must be a number of orders per hour > 0, got {order_rate!r}")
        if backlog is not None and (isinstance(backlog, bool) or not isinstance(backlog, (int, np.integer))
                                    or backlog < 0):
            raise EnvError(f"backlog must be an integer >= 0, got {backlog!r}")
        if not (isinstance(step_seconds, (int, float)) and step_seconds > 0):
            raise EnvError(f"step_seconds must be > 0, got {step_seconds!r}")
        self.pick_steps, self.drop_steps = int(pick_steps), int(drop_steps)
        self.order_rate, self.backlog, self.step_seconds = order_rate, backlog, float(step_seconds)
        #: True when free robots get a new order at once, for ever
        self.endless = order_rate is None and backlog is None

    def reset(self, warehouse: Warehouse, n_robots: int, rng: np.random.Generator) -> None:
        self._endpoints = _endpoints_of(warehouse)
        self._stations = warehouse.require_stations()
        self._station_k = {int(s): k for k, s in enumerate(self._stations)}
        self._depth = station_depth(warehouse)
        self._phase = np.full(n_robots, -1, dtype=np.int64)
        self._order = np.full(n_robots, -1, dtype=np.int64)
        self._bound = np.zeros(len(self._stations), dtype=np.int64)  # robots bound for each station
        self._t = 0
        self._warehouse = warehouse
        #: every order of the run so far, by id
        self.orders: list[Order] = []
        self._waiting: list[int] = []  # ids, oldest first
        self._next_waiting = 0
        for _ in range(self.backlog or 0):
            self._new_order(int(self._endpoints[rng.integers(len(self._endpoints))]))

    def _new_order(self, pick: int) -> Order:
        order = Order(len(self.orders), pick, self._t)
        self.orders.append(order)
        self._waiting.append(order.id)
        return order

    @property
    def waiting(self) -> int:
        """Orders arrived and not yet taken by a robot."""
        return len(self._waiting) - self._next_waiting

    def order_of(self, robot: int) -> Order | None:
        """The order ``robot`` is working on, if any."""
        k = int(self._order[robot])
        return self.orders[k] if k >= 0 else None

    def tick(self, t: int, rng: np.random.Generator) -> None:
        self._t = t
        if self.order_rate is not None:
            for _ in range(int(rng.poisson(self.order_rate * self.step_seconds / 3600.0))):
                self._new_order(int(self._endpoints[rng.integers(len(self._endpoints))]))

    def dwell(self, robot: int, phase: int) -> int:
        return self.pick_steps if phase == TO_PICK else self.drop_steps if phase == TO_STATION else 0

    def assign(self, robot: int, cell: int, rng: np.random.Generator) -> tuple[int, int] | None:
        t, phase = self._t, self._phase[robot]
        order = self.order_of(robot)
        if phase == TO_PICK:  # picked: to the station with the shortest expected wait
            k = int(np.argmin(self._depth[:, cell] + self.drop_steps * self._bound))
            self._bound[k] += 1
            order.picked, order.station = t, int(self._stations[k])
            self._phase[robot] = TO_STATION
            return order.station, TO_STATION
        if phase == TO_STATION:  # delivered
            order.delivered = t
            self._bound[self._station_k[order.station]] -= 1
            self._order[robot] = -1
        if self.endless:
            self._new_order(_other_endpoint(self._endpoints, cell, rng))
            return self._give(robot, self.orders[self._waiting[self._next_waiting]])
        self._phase[robot] = IDLE  # waiting orders are matched with idle robots by ``dispatch``
        return -1, IDLE

    def _give(self, robot: int, order: Order) -> tuple[int, int]:
        self._next_waiting += 1
        order.robot, order.assigned = robot, self._t
        self._order[robot] = order.id
        self._phase[robot] = TO_PICK
        return order.pick, TO_PICK

    def dispatch(self, robots: list[int], cells: list[int], rng: np.random.Generator) -> dict[int, tuple[int, int]]:
        out: dict[int, tuple[int, int]] = {}
        free = [(r, c) for r, c in zip(robots, cells, strict=True) if self._phase[r] == IDLE]
        if self.assigner is not None:
            return self._assigned(free) if free and self._next_waiting < len(self._waiting) else out
        while free and self._next_waiting < len(self._waiting):
            order = self.orders[self._waiting[self._next_waiting]]
            depth = self._warehouse.reach([order.pick])  # BFS distance from the pick to every cell
            far = np.iinfo(np.int64).max
            k = min(range(len(free)), key=lambda j: (int(depth[free[j][1]]) if depth[free[j][1]] >= 0 else far,
                                                     free[j][0]))
            robot, _ = free.pop(k)
            out[robot] = self._give(robot, order)
        return out

    def _assigned(self, free: list[tuple[int, int]]) -> dict[int, tuple[int, int]]:
        """The assigner's pairs of idle robots and waiting orders: a pair's cost is
        the drive to the pick plus the pick's distance to its nearest station."""
        cells = self._warehouse.cells
        pending = self._waiting[self._next_waiting:]
        picks = np.array([self.orders[i].pick for i in pending], dtype=np.int64)
        robot_rc = cells[np.array([c for _, c in free], dtype=np.int64)].astype(np.int64)
        chain = self._depth[:, picks].min(axis=0).astype(np.int64)
        taken = self.assigner.pairs(robot_rc, cells[picks].astype(np.int64), chain)
        chosen = [t for _, t in taken]
        gone = set(chosen)
        rest = [i for j, i in enumerate(pending) if j not in gone]
        self._waiting[self._next_waiting:] = [pending[t] for t in chosen] + rest  # taken first, in their order
        return {free[r][0]: self._give(free[r][0], self.orders[pending[t]]) for r, t in taken}


class EndpointTasks:
    """Lifelong: uniformly random pick endpoints one after another (RHCR's KIVA),
    each drawn from the part of the map the robot stands in (a map may have
    closed-off pockets; a robot in a part with no endpoint is an error)."""

    lifelong = True

    def reset(self, warehouse: Warehouse, n_robots: int, rng: np.random.Generator) -> None:
        self._endpoints = _endpoints_of(warehouse)
        self._labels = warehouse.components()
        if self._labels.max() == 0:
            self._by_part = None
            return
        part = self._labels[self._endpoints]
        self._by_part = {int(k): self._endpoints[part == k] for k in np.unique(part)}
        self._warehouse = warehouse

    def assign(self, robot: int, cell: int, rng: np.random.Generator) -> tuple[int, int] | None:
        if self._by_part is None:
            return _other_endpoint(self._endpoints, cell, rng), TO_PICK
        ours = self._by_part.get(int(self._labels[cell]))
        if ours is None:
            w = self._warehouse
            raise EnvError(f"robot_{robot} at {w.cell(cell)} stands in a part of {w.name} with no pick endpoint "
                           "(closed off from the rest of the map)")
        return _other_endpoint(ours, cell, rng), TO_PICK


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
