"""What the schedulers ask of a route table: one interface, two tables.

The shared learned table comes in two forms. ``fleet.planners.qtable.QTable``
is the tutorial's dense ``Q[goal, cell, action]`` over goals declared up
front, which ``--learn-congestion`` learns again from where robots wait.
``fleet.planners.routes.RouteTable`` learns a goal's slice the first time a robot
is sent there, under a memory cap. Both meet ``RouteSource``, so the
schedulers, the loop and the command line use either one the same way.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from fleet.envs.maps import Cell, Warehouse

__all__ = ["RouteSource"]


@runtime_checkable
class RouteSource(Protocol):
    """A shared route table: the routes from every cell to its goals."""

    warehouse: Warehouse

    @property
    def goals(self) -> tuple[Cell, ...]:
        """The goals it holds routes to (or will, once asked)."""
        ...

    def learn(self, goal_ids: Sequence[int] | np.ndarray | None = None) -> None:
        """Have these goals' routes ready before the first step asks for them."""
        ...

    def rows(self, goal_ids: Sequence[int] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(pool, rows)``: ``pool[rows[k], cell]`` the steps from ``cell`` to ``goal_ids[k]``."""
        ...

    def next_cells(self, goal_id: int) -> np.ndarray:
        """The cell each cell's greedy action leads to on the way to ``goal_id``."""
        ...

    def is_optimal(self) -> bool:
        """Whether every greedy route is a shortest one."""
        ...

    def cost_to_go(self, cell: Cell, goal: Cell) -> int:
        """Steps from ``cell`` to ``goal`` along the learned route."""
        ...

    def route_to(self, cell: Cell, goal: Cell | None = None) -> list:
        """The learned route from ``cell`` to ``goal`` (the nearest goal if None)."""
        ...

    def route_from(self, goal: Cell, cell: Cell) -> list[Cell]:
        """The route to ``cell``, reversed: from ``goal`` out to ``cell``."""
        ...

    def nearest_goal(self, cell: Cell) -> Cell:
        """The goal the fewest steps from ``cell``."""
        ...

    def save(self, path: str | Path) -> None:
        """Write the table to ``path``."""
        ...
