"""A space-time reservation table (cooperative A*, Silver 2005).

Three kinds of reservation, all keyed by integer cell ids and time steps:

* a cell held at a time step (``t``, ``cell``);
* an edge held at a time step: the move ``cell -> to`` between ``t`` and
  ``t + 1``, so that nobody moves ``to -> cell`` at the same time (a swap;
  a prioritised planner that reserves only cells lets two robots swap);
* a cell held from a time step onward: a robot parked at its goal, or at the
  end of its planning window, so that it can always stay there.

``release(robot)`` removes a robot's reservations when it replans. Lookups are
dictionary hits on one integer key. ``records()`` lists reservations as
readable frozen dataclasses for tests and logs.

>>> table = ReservationTable(n_cells=10)
>>> table.reserve_path(0, [3, 4, 4], t0=0, park=True)
>>> table.cell_free(4, 5, robot=1)  # parked there from t=2 on
False
>>> table.move_free(5, 3, 0, robot=1), table.move_free(4, 3, 0, robot=1)  # the second is a swap
(True, False)
>>> table.records(cell_of=lambda i: (0, i))[1]
EdgeReservation(t=0, cell=(0, 3), to=(0, 4), robot=0)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

__all__ = ["EdgeReservation", "Parking", "Reservation", "ReservationTable"]

_FOREVER = 1 << 60


@dataclass(frozen=True)
class Reservation:
    """A cell held by a robot at one time step."""

    t: int
    cell: tuple[int, int]
    robot: int


@dataclass(frozen=True)
class EdgeReservation:
    """The move ``cell -> to`` held by a robot between ``t`` and ``t + 1``."""

    t: int
    cell: tuple[int, int]
    to: tuple[int, int]
    robot: int


@dataclass(frozen=True)
class Parking:
    """A cell held by a robot from time step ``t`` onward (to ``until``, if not None)."""

    t: int
    cell: tuple[int, int]
    robot: int
    until: int | None = None


class ReservationTable:
    """Cells, edges and parked cells reserved by robots over time.

    Args:
        n_cells: number of cell ids (ids run from 0 to ``n_cells - 1``).
    """

    def __init__(self, n_cells: int) -> None:
        self.n = n_cells
        self._cells: dict[int, int] = {}  # t * n + cell -> robot
        self._edges: dict[int, int] = {}  # (t * n + cell) * n + to -> robot
        self._parked: dict[int, list[tuple[int, int, int]]] = {}  # cell -> [(t from, robot, t until)]
        self._last: dict[int, dict[int, int]] = {}  # cell -> {robot: last t it holds the cell}
        self._keys: dict[int, list[tuple[int, int]]] = {}  # robot -> [(kind, key)]

    # ------------------------------------------------------------ writes
    def reserve_cell(self, robot: int, cell: int, t: int) -> None:
        key = t * self.n + cell
        self._cells[key] = robot
        self._keys.setdefault(robot, []).append((0, key))
        last = self._last.setdefault(cell, {})
        if last.get(robot, -1) < t:
            last[robot] = t

    def reserve_edge(self, robot: int, cell: int, to: int, t: int) -> None:
        key = (t * self.n + cell) * self.n + to
        self._edges[key] = robot
        self._keys.setdefault(robot, []).append((1, key))

    def park(self, robot: int, cell: int, t: int, until: int | None = None) -> None:
        """Hold ``cell`` for ``robot`` from ``t`` onward (up to and including
        ``until``, if given: a lifelong robot's window ends, it does not park for ever)."""
        self._parked.setdefault(cell, []).append((t, robot, _FOREVER if until is None else until))
        self._keys.setdefault(robot, []).append((2, cell))

    def reserve_path(
        self, robot: int, path: Sequence[int], t0: int = 0, park: bool = False, until: int | None = None
    ) -> None:
        """Reserve every cell and move of ``path`` (cell ids from time ``t0``),
        and with ``park`` its last cell from the last time step onward (up to
        ``until``, if given)."""
        prev = None
        for k, cell in enumerate(path):
            t = t0 + k
            self.reserve_cell(robot, cell, t)
            if prev is not None and prev != cell:
                self.reserve_edge(robot, prev, cell, t - 1)
            prev = cell
        if park and path:
            self.park(robot, path[-1], t0 + len(path) - 1, until)

    def release(self, robot: int) -> None:
        """Remove every reservation of ``robot``."""
        for kind, key in self._keys.pop(robot, ()):
            if kind == 0:
                if self._cells.get(key) == robot:
                    del self._cells[key]
                    last = self._last.get(key % self.n)
                    if last is not None:
                        last.pop(robot, None)
            elif kind == 1:
                if self._edges.get(key) == robot:
                    del self._edges[key]
            else:
                parks = [p for p in self._parked.get(key, ()) if p[1] != robot]
                if parks:
                    self._parked[key] = parks
                else:
                    self._parked.pop(key, None)

    def clear(self) -> None:
        self.__init__(self.n)

    # ------------------------------------------------------------- reads
    def holder(self, cell: int, t: int) -> int | None:
        """The robot holding ``cell`` at ``t`` (at that step, or parked), or None."""
        r = self._cells.get(t * self.n + cell)
        if r is not None:
            return r
        for t_from, who, until in self._parked.get(cell, ()):
            if t_from <= t <= until:
                return who
        return None

    def cell_free(self, cell: int, t: int, robot: int = -1) -> bool:
        """True when nobody but ``robot`` holds ``cell`` at ``t``."""
        h = self.holder(cell, t)
        return h is None or h == robot

    def move_free(self, cell: int, to: int, t: int, robot: int = -1) -> bool:
        """True when the move ``cell -> to`` between ``t`` and ``t + 1`` meets
        nobody else: ``to`` is free at ``t + 1`` and nobody moves ``to -> cell``."""
        if not self.cell_free(to, t + 1, robot):
            return False
        if cell == to:
            return True
        other = self._edges.get((t * self.n + to) * self.n + cell)
        return other is None or other == robot

    def last_held(self, cell: int, robot: int = -1) -> int:
        """The last time step at which anybody but ``robot`` holds ``cell`` (``-1``
        if never); a cell parked for ever is held up to a very large number."""
        held = max((until for _, who, until in self._parked.get(cell, ()) if who != robot), default=-1)
        last = self._last.get(cell)
        if last:
            held = max(held, max((t for r, t in last.items() if r != robot), default=-1))
        return held

    def parked_at(self, cell: int, t: int | None = None) -> int | None:
        """The robot parked on ``cell`` (at time ``t``, if given), or None."""
        for t_from, who, until in self._parked.get(cell, ()):
            if t is None or t_from <= t <= until:
                return who
        return None

    # ------------------------------------------------------------ display
    def records(self, cell_of: Callable[[int], tuple[int, int]]) -> list:
        """Every reservation as a readable value, sorted by time, then cell."""
        n = self.n
        out: list = []
        for key, robot in self._cells.items():
            out.append(Reservation(t=key // n, cell=cell_of(key % n), robot=robot))
        for key, robot in self._edges.items():
            tc, to = divmod(key, n)
            t, cell = divmod(tc, n)
            out.append(EdgeReservation(t=t, cell=cell_of(cell), to=cell_of(to), robot=robot))
        for cell, parks in self._parked.items():
            for t, robot, until in parks:
                out.append(Parking(t=t, cell=cell_of(cell), robot=robot, until=None if until == _FOREVER else until))
        order = {Reservation: 0, EdgeReservation: 1, Parking: 2}
        return sorted(out, key=lambda r: (r.t, r.cell, order[type(r)]))
