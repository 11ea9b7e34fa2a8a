"""A flat space-time reservation table for compiled planners (cooperative A*, Silver 2005).

The lifelong scheduler's table: the same rules as ``fleet.planners.reservations``,
laid out in flat numpy arrays so that numba kernels can read and write it.

* A cell held at a time step lives in a ring of ``depth`` time steps per
  cell, one robot id each: ``cell * depth + (t mod depth)``. The ring covers
  the steps ``now .. now + depth - 1``; ``advance(now)`` empties the steps
  that fall behind, so a planner that never looks further ahead than
  ``depth`` steps needs no hashing, no probing and no clean-up of old plans
  (one array read per question). A cell's steps lie side by side, so a
  search asking about one cell at several steps stays in one cache line.
* A cell held over a span of time steps, however long (a robot at work where
  it stands), lives in three arrays indexed by cell: from, until, robot (one
  span per cell).

Edges are not stored: a reserved path holds one cell at every time step, so
the move ``u -> v`` between ``t`` and ``t + 1`` meets a robot coming the
other way exactly when the robot holding ``v`` at ``t`` holds ``u`` at
``t + 1``.

Priorities (optional, ``set_priorities``): a robot's rank, 0 the highest.
Where ranks are set, a cell held at a step by a robot of lower priority (a
larger rank) does not block a robot: prioritised planning, in which a robot
plans against those before it only, and the planner replans the robots
whose reservations it overrides. A span always blocks (a robot at work
cannot step aside). Without ranks every reservation blocks everybody.

Compiled code reaches the table only through the accessor functions of this
module (``step_holder``, ``holder``, ``blocks``, ``priority``, ``cell_free``,
``move_free``, ``reserve``, ``release``, ``hold``, ``unhold``), each taking
the table's ``view`` (a tuple of its arrays), so the layout can change
without touching the search. The ``FlatReservations`` object owns the arrays
and offers the same accessors to Python.

>>> table = FlatReservations(n_cells=10, depth=8)
>>> for t, cell in enumerate([3, 4, 4]):
...     _ = table.reserve(cell, t, robot=0)
>>> table.cell_free(4, 2, robot=1), table.cell_free(4, 2, robot=0)
(False, True)
>>> table.move_free(5, 3, 0, robot=1), table.move_free(4, 3, 0, robot=1)  # the second meets robot 0 head-on
(True, False)
>>> table.hold(7, 5, 20, robot=2)
>>> table.holder(7, 20), table.holder(7, 21)
(2, -1)
>>> table.set_priorities([1, 0, 2])  # robot 1 first: robot 0's cells do not block it
>>> table.cell_free(4, 2, robot=1), table.cell_free(4, 2, robot=2)
(True, False)
>>> table.advance(2); table.holder(3, 0), table.holder(4, 2)  # steps 0 and 1 are gone
(-1, 0)
"""

from __future__ import annotations

import numba
import numpy as np

from fleet.planners import kernel_cache

__all__ = [
    "EMPTY",
    "FlatReservations",
    "blocks",
    "cell_free",
    "has_priorities",
    "hold",
    "holder",
    "move_free",
    "priority",
    "release",
    "reserve",
    "step_holder",
    "unhold",
]

#: The robot of a free cell.
EMPTY = -1
# meta = [now, depth, n_cells, entries]
_NOW, _DEPTH, _CELLS, _ENTRIES = 0, 1, 2, 3


# ------------------------------------------------------------- the accessors
# ``view`` = (ring, meta, hold_from, hold_until, hold_robot, rank), rank empty
# when no priorities are set. Planners use these functions only.
@numba.njit(cache=True)
def _slot(meta, cell, t):
    """Index of ``(t, cell)`` in the ring, or -1 for a step outside it."""
    if t < meta[_NOW] or t >= meta[_NOW] + meta[_DEPTH]:
        return -1
    return cell * meta[_DEPTH] + t % meta[_DEPTH]


@numba.njit(cache=True)
def step_holder(view, cell, t):
    """The robot holding ``cell`` at step ``t`` in the ring (not a span), or ``EMPTY``."""
    i = _slot(view[1], cell, t)
    return view[0][i] if i >= 0 else EMPTY


@numba.njit(cache=True)
def holder(view, cell, t):
    """The robot holding ``cell`` at time ``t`` (a span counts), or ``EMPTY``."""
    r = step_holder(view, cell, t)
    if r != EMPTY:
        return r
    hold_from, hold_until, hold_robot = view[2], view[3], view[4]
    r = hold_robot[cell]
    if r != EMPTY and hold_from[cell] <= t <= hold_until[cell]:
        return r
    return EMPTY


@numba.njit(cache=True)
def has_priorities(view):
    """True when ranks are set (``FlatReservations.set_priorities``)."""
    return view[5].shape[0] > 0


@numba.njit(cache=True)
def priority(view, robot):
    """``robot``'s rank, 0 the highest (0 for everybody when no ranks are set)."""
    rank = view[5]
    return rank[robot] if rank.shape[0] > 0 else 0


@numba.njit(cache=True)
def blocks(view, other, robot):
    """True when a step reservation of ``other`` blocks ``robot``: it is
    somebody else's, and not of lower priority."""
    if other == EMPTY or other == robot:
        return False
    rank = view[5]
    return rank.shape[0] == 0 or robot < 0 or rank[other] <= rank[robot]


@numba.njit(cache=True)
def cell_free(view, cell, t, robot):
    """True when nothing that blocks ``robot`` holds ``cell`` at ``t``."""
    if blocks(view, step_holder(view, cell, t), robot):
        return False
    hold_from, hold_until, hold_robot = view[2], view[3], view[4]
    r = hold_robot[cell]
    return r == EMPTY or r == robot or not (hold_from[cell] <= t <= hold_until[cell])


@numba.njit(cache=True)
def move_free(view, u, v, t, robot):
    """True when ``robot`` may move ``u -> v`` between ``t`` and ``t + 1`` (or
    wait, ``u == v``): ``v`` is free for it at ``t + 1``, and a robot that
    blocks it, holding ``v`` at ``t``, does not hold ``u`` at ``t + 1`` (a swap;
    spans never move, so only step reservations can make one)."""
    if not cell_free(view, v, t + 1, robot):
        return False
    if u == v:
        return True
    j = step_holder(view, v, t)
    return not blocks(view, j, robot) or step_holder(view, u, t + 1) != j


@numba.njit(cache=True)
def reserve(view, cell, t, robot):
    """Hold ``cell`` at ``t`` for ``robot``; False (and nothing changes) when
    another robot holds that step already, or the step is outside the ring."""
    ring, meta = view[0], view[1]
    i = _slot(meta, cell, t)
    if i < 0:
        return False
    if ring[i] == EMPTY:
        ring[i] = robot
        meta[_ENTRIES] += 1
        return True
    return ring[i] == robot


@numba.njit(cache=True)
def release(view, cell, t, robot):
    """Free ``cell`` at ``t`` if ``robot`` holds it (a step reservation); True if it did."""
    ring, meta = view[0], view[1]
    i = _slot(meta, cell, t)
    if i < 0 or ring[i] != robot:
        return False
    ring[i] = EMPTY
    meta[_ENTRIES] -= 1
    return True


@numba.njit(cache=True)
def hold(view, cell, t_from, t_until, robot):
    """Hold ``cell`` for ``robot`` at every step from ``t_from`` to ``t_until``
    (one span per cell: it replaces the cell's previous span)."""
    hold_from, hold_until, hold_robot = view[2], view[3], view[4]
    hold_from[cell] = t_from
    hold_until[cell] = t_until
    hold_robot[cell] = robot


@numba.njit(cache=True)
def unhold(view, cell, robot):
    """Drop the span on ``cell`` if it is ``robot``'s."""
    hold_until, hold_robot = view[3], view[4]
    if hold_robot[cell] == robot:
        hold_robot[cell] = EMPTY
        hold_until[cell] = -1


@numba.njit(cache=True)
def _advance(ring, meta, now):
    """Empty the layers of the steps before ``now``, which the ring then reuses."""
    depth, n = meta[_DEPTH], meta[_CELLS]
    for t in range(meta[_NOW], min(now, meta[_NOW] + depth)):
        for c in range(t % depth, n * depth, depth):
            if ring[c] != EMPTY:
                ring[c] = EMPTY
                meta[_ENTRIES] -= 1
    meta[_NOW] = now


# ------------------------------------------------------------------ owner
class FlatReservations:
    """Cells reserved by robots over time, in flat arrays (see the module docstring).

    Args:
        n_cells: number of cell ids (ids run from 0 to ``n_cells - 1``).
        depth: time steps the ring holds, from ``now`` on (a planner that
            looks ``w`` steps ahead and holds a plan's end ``h`` steps more
            needs ``w + h + 2``: its last reservation and the step after it).
        now: the first step held.
    """

    def __init__(self, n_cells: int, depth: int, now: int = 0) -> None:
        if n_cells < 1 or depth < 1:
            raise ValueError(f"n_cells and depth must be positive, got {n_cells} and {depth}")
        self.n_cells, self.depth = int(n_cells), int(depth)
        self._ring = np.full(self.depth * self.n_cells, EMPTY, dtype=np.int32)
        self._meta = np.array([now, self.depth, self.n_cells, 0], dtype=np.int64)
        self._hold_from = np.zeros(self.n_cells, dtype=np.int64)
        self._hold_until = np.full(self.n_cells, -1, dtype=np.int64)
        self._hold_robot = np.full(self.n_cells, EMPTY, dtype=np.int32)
        self._rank = np.zeros(0, dtype=np.int64)

    @property
    def view(self) -> tuple:
        """The arrays as the accessor functions take them."""
        return (self._ring, self._meta, self._hold_from, self._hold_until, self._hold_robot, self._rank)

    @property
    def now(self) -> int:
        return int(self._meta[_NOW])

    def __len__(self) -> int:
        """Cell-time steps held in the ring (spans not counted)."""
        return int(self._meta[_ENTRIES])

    def advance(self, now: int) -> None:
        """Forget the steps before ``now`` (which must not go back)."""
        if now < self.now:
            raise ValueError(f"the table is at step {self.now}; it cannot go back to {now}")
        _advance(self._ring, self._meta, int(now))

    def set_priorities(self, rank: np.ndarray | list[int] | None) -> None:
        """Each robot's rank (0 the highest priority), or ``None``: every
        reservation blocks everybody (see the module docstring)."""
        self._rank = np.zeros(0, dtype=np.int64) if rank is None else np.ascontiguousarray(rank, dtype=np.int64)

    def clear(self) -> None:
        """Drop every reservation."""
        self._ring[:] = EMPTY
        self._meta[_ENTRIES] = 0
        self._hold_robot[:] = EMPTY
        self._hold_until[:] = -1

    # --------------------------------------------------- Python accessors
    def _check(self, t: int) -> None:
        if not self.now <= t < self.now + self.depth:
            raise ValueError(f"step {t} is outside the table's steps {self.now}..{self.now + self.depth - 1}")

    def holder(self, cell: int, t: int) -> int:
        return int(holder(self.view, cell, t))

    def blocks(self, other: int, robot: int) -> bool:
        return bool(blocks(self.view, other, robot))

    def cell_free(self, cell: int, t: int, robot: int = EMPTY) -> bool:
        return bool(cell_free(self.view, cell, t, robot))

    def move_free(self, u: int, v: int, t: int, robot: int = EMPTY) -> bool:
        return bool(move_free(self.view, u, v, t, robot))

    def reserve(self, cell: int, t: int, robot: int) -> bool:
        """Hold ``cell`` at ``t``; False when another robot holds it (a
        ``ValueError`` for a step outside the ring)."""
        self._check(t)
        return bool(reserve(self.view, cell, t, robot))

    def release(self, cell: int, t: int, robot: int) -> bool:
        return bool(release(self.view, cell, t, robot))

    def hold(self, cell: int, t_from: int, t_until: int, robot: int) -> None:
        hold(self.view, cell, t_from, t_until, robot)

    def unhold(self, cell: int, robot: int) -> None:
        unhold(self.view, cell, robot)

    def items(self) -> list[tuple[int, int, int]]:
        """Every ``(t, cell, robot)`` held in the ring, sorted (for tests and logs)."""
        slots = np.flatnonzero(self._ring != EMPTY)
        cell, layer = np.divmod(slots, self.depth)
        t = self.now + (layer - self.now) % self.depth
        return sorted(zip(t.tolist(), cell.tolist(), self._ring[slots].tolist(), strict=True))

kernel_cache.refresh(__name__, globals(), [])
