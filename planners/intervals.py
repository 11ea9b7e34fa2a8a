"""Occupied intervals per cell, the reservation structure of SIPP (Phillips and Likhachev 2011).

A one-shot plan holds each cell over runs of consecutive time steps: a robot
that enters a cell at ``a`` and leaves it after ``b`` holds ``[a, b]``, and a
robot parked at its goal holds ``[a, FOREVER]``. Safe interval path planning
searches over the *gaps* between those runs, so the table keeps, for every
cell, its occupied intervals sorted by start, in flat arrays:

* one pool of records ``lo``, ``hi``, ``robot``;
* per cell ``off`` (where its records start in the pool), ``cnt`` and ``cap``.
  A cell whose records outgrow their place moves to the pool's free end with
  twice the room; the owner compacts the pool when it fills up.

Edges are not stored: a robot that leaves ``v`` after ``t`` and enters ``u``
at ``t + 1`` is exactly the one a move ``u -> v`` at ``t`` would swap with.

Compiled code reaches the table only through this module's accessors
(``first_safe``, ``free_from``, ``swap_free``, ``occupant``, ``path_free``, ``add``,
``remove``, ``reserve_path``, ``release_path``), each taking the table's
``view``, so the search never sees the layout. ``IntervalTable`` owns the
arrays, grows them between kernel calls and offers the accessors to Python.

>>> table = IntervalTable(n_cells=6)
>>> table.reserve_path(0, [3, 4, 4, 5], park=True)  # 3 at t=0, 4 at t=1..2, 5 from t=3 on
>>> table.intervals(4)
[(1, 2, 0)]
>>> table.first_safe(4, 1), table.first_safe(5, 0), table.free_from(5)
((3, 1073741824), (0, 2), 1073741825)
>>> table.swap_free(3, 4, 1), table.swap_free(5, 4, 2)  # the second meets robot 0 head-on
(True, False)
>>> table.occupant(4, 2), table.occupant(4, 3)
(0, -1)
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from fleet.planners import kernel_cache

__all__ = [
    "FOREVER",
    "IntervalTable",
    "add",
    "first_safe",
    "free_from",
    "occupant",
    "path_free",
    "release_path",
    "remove",
    "reserve_path",
    "swap_free",
]

#: The end of an interval held for ever (a robot parked at its goal), and of the last safe interval.
FOREVER = 1 << 30


# ------------------------------------------------------------- the accessors
# ``view`` = (off, cnt, cap, lo, hi, robot, meta), meta = [pool used, pool size].
@numba.njit(cache=True)
def _after(view, c, t):
    """How many of ``c``'s intervals start at or before ``t`` (binary search)."""
    off, cnt, lo = view[0][c], view[1][c], view[3]
    a, b = 0, cnt
    while a < b:
        m = (a + b) >> 1
        if lo[off + m] <= t:
            a = m + 1
        else:
            b = m
    return a


@numba.njit(cache=True)
def first_safe(view, c, t):
    """The first safe interval ``(lo, hi)`` of cell ``c`` that ends at or after
    ``t`` (it contains ``t`` when ``lo <= t``); ``lo > hi`` when there is none
    (a robot parks there for ever). ``lo`` names the interval: no two safe
    intervals of one cell start together."""
    off, cnt, hi = view[0][c], view[1][c], view[4]
    lo = view[3]
    k = _after(view, c, t)
    s = hi[off + k - 1] + 1 if k > 0 else 0
    while k < cnt and lo[off + k] <= s:  # intervals of two robots back to back: no gap between them
        s = hi[off + k] + 1
        k += 1
    e = lo[off + k] - 1 if k < cnt else FOREVER
    return s, e


@numba.njit(cache=True)
def free_from(view, c):
    """The time step from which ``c`` is free for ever (``FOREVER + 1``: never)."""
    cnt = view[1][c]
    return view[4][view[0][c] + cnt - 1] + 1 if cnt > 0 else 0


@numba.njit(cache=True)
def occupant(view, c, t):
    """The robot holding ``c`` at ``t``, or -1."""
    k = _after(view, c, t) - 1
    if k >= 0 and view[4][view[0][c] + k] >= t:
        return view[5][view[0][c] + k]
    return -1


@numba.njit(cache=True)
def swap_free(view, u, v, t):
    """True unless the move ``u -> v`` between ``t`` and ``t + 1`` meets a robot
    coming the other way: one that leaves ``v`` after ``t`` and enters ``u`` at ``t + 1``."""
    k = _after(view, v, t) - 1
    if k < 0 or view[4][view[0][v] + k] != t:
        return True
    j = view[5][view[0][v] + k]
    k2 = _after(view, u, t + 1) - 1
    return not (k2 >= 0 and view[3][view[0][u] + k2] == t + 1 and view[5][view[0][u] + k2] == j)


@numba.njit(cache=True)
def path_free(view, path):
    """True if ``path`` (cell ids from time 0, parked at its last cell for
    ever) meets nobody in the table: no cell held when it is there from
    time 1 on, no swap, and its last cell free for ever from its arrival."""
    end = path.shape[0] - 1
    for t in range(end):
        if occupant(view, path[t + 1], t + 1) >= 0:
            return False
        if path[t] != path[t + 1] and not swap_free(view, path[t], path[t + 1], t):
            return False
    return free_from(view, path[end]) <= end


@numba.njit(cache=True)
def add(view, c, a, b, robot):
    """Hold ``c`` over ``[a, b]`` for ``robot`` (free there: the caller plans so);
    False, with nothing changed, when the pool has no room left."""
    off, cnt, cap, lo, hi, who, meta = view
    n = cnt[c]
    if n == cap[c]:  # move the cell's records to the free end, with twice the room
        room = max(4, 2 * cap[c])
        if meta[0] + room > meta[1]:
            return False
        o, p = off[c], meta[0]
        for k in range(n):
            lo[p + k], hi[p + k], who[p + k] = lo[o + k], hi[o + k], who[o + k]
        off[c], cap[c] = p, room
        meta[0] += room
    o = off[c]
    k = _after(view, c, a)
    for m in range(n, k, -1):
        lo[o + m], hi[o + m], who[o + m] = lo[o + m - 1], hi[o + m - 1], who[o + m - 1]
    lo[o + k], hi[o + k], who[o + k] = a, b, robot
    cnt[c] = n + 1
    return True


@numba.njit(cache=True)
def remove(view, c, a, robot):
    """Drop ``robot``'s interval of ``c`` that starts at ``a``; True if there was one."""
    off, cnt, lo, who = view[0], view[1], view[3], view[5]
    hi = view[4]
    k = _after(view, c, a) - 1
    o, n = off[c], cnt[c]
    if k < 0 or lo[o + k] != a or who[o + k] != robot:
        return False
    for m in range(k, n - 1):
        lo[o + m], hi[o + m], who[o + m] = lo[o + m + 1], hi[o + m + 1], who[o + m + 1]
    cnt[c] = n - 1
    return True


@numba.njit(cache=True)
def _run_end(path, k):
    """The last index of the run of one cell that starts at ``path[k]``."""
    e = k
    while e + 1 < path.shape[0] and path[e + 1] == path[k]:
        e += 1
    return e


@numba.njit(cache=True)
def reserve_path(view, path, t0, robot, park, skip):
    """Hold every run of one cell in ``path`` (cell ids from ``t0``), the last
    run for ever with ``park``, skipping the first ``skip`` runs (done by an
    earlier call). Returns the runs held in all, fewer than the path's when
    the pool ran out of room (grow it and call again with that ``skip``)."""
    runs = 0
    k = 0
    n = path.shape[0]
    while k < n:
        e = _run_end(path, k)
        if runs >= skip:
            b = FOREVER if park and e == n - 1 else t0 + e
            if not add(view, path[k], t0 + k, b, robot):
                return runs
        runs += 1
        k = e + 1
    return runs


@numba.njit(cache=True)
def release_path(view, path, t0, robot):
    """Drop the intervals that ``reserve_path`` held for ``path``."""
    k = 0
    n = path.shape[0]
    while k < n:
        e = _run_end(path, k)
        remove(view, path[k], t0 + k, robot)
        k = e + 1


@numba.njit(cache=True)
def _compact(view, off2, cap2, lo2, hi2, who2):
    """Copy every cell's records into the new pool, each with room to grow; returns the pool used."""
    off, cnt, lo, hi, who = view[0], view[1], view[3], view[4], view[5]
    p = 0
    for c in range(cnt.shape[0]):
        n = cnt[c]
        room = max(4, 2 * n)
        off2[c], cap2[c] = p, room
        for k in range(n):
            lo2[p + k], hi2[p + k], who2[p + k] = lo[off[c] + k], hi[off[c] + k], who[off[c] + k]
        p += room
    return p


# ------------------------------------------------------------------ owner
class IntervalTable:
    """Occupied intervals of every cell (see the module docstring).

    Args:
        n_cells: number of cell ids (ids run from 0 to ``n_cells - 1``).
        capacity: records the pool starts with (it grows by itself).
    """

    def __init__(self, n_cells: int, capacity: int = 1 << 16) -> None:
        if n_cells < 1:
            raise ValueError(f"n_cells must be positive, got {n_cells}")
        self.n_cells = int(n_cells)
        self._off = np.zeros(n_cells, dtype=np.int64)
        self._cnt = np.zeros(n_cells, dtype=np.int64)
        self._cap = np.zeros(n_cells, dtype=np.int64)
        size = max(int(capacity), 8 * n_cells)
        self._lo = np.zeros(size, dtype=np.int32)
        self._hi = np.zeros(size, dtype=np.int32)
        self._who = np.zeros(size, dtype=np.int32)
        self._meta = np.array([0, size], dtype=np.int64)

    @property
    def view(self) -> tuple:
        """The arrays as the accessors take them (valid until the pool grows)."""
        return (self._off, self._cnt, self._cap, self._lo, self._hi, self._who, self._meta)

    def __len__(self) -> int:
        """Intervals held."""
        return int(self._cnt.sum())

    def _grow(self) -> None:
        """Compact the pool into one with room for twice the records held."""
        size = max(int(self._meta[1]), 2 * int(np.maximum(4, 2 * self._cnt).sum()))
        off, cap = np.zeros_like(self._off), np.zeros_like(self._cap)
        lo, hi, who = (np.zeros(size, dtype=np.int32) for _ in range(3))
        used = _compact(self.view, off, cap, lo, hi, who)
        self._off, self._cap, self._lo, self._hi, self._who = off, cap, lo, hi, who
        self._meta[:] = (used, size)

    # --------------------------------------------------- Python accessors
    def reserve_path(self, robot: int, path: Sequence[int] | np.ndarray, t0: int = 0, park: bool = False) -> None:
        """Hold ``path`` (cell ids from ``t0``) for ``robot``, its last cell for ever with ``park``."""
        path = np.ascontiguousarray(path, dtype=np.int32)
        done = 0
        while True:
            done2 = reserve_path(self.view, path, t0, robot, park, done)
            runs = 1 + int(np.count_nonzero(path[1:] != path[:-1])) if path.size else 0
            if done2 == runs:
                return
            done = done2
            self._grow()

    def release_path(self, robot: int, path: Sequence[int] | np.ndarray, t0: int = 0) -> None:
        release_path(self.view, np.ascontiguousarray(path, dtype=np.int32), t0, robot)

    def first_safe(self, c: int, t: int) -> tuple[int, int]:
        lo, hi = first_safe(self.view, c, t)
        return int(lo), int(hi)

    def free_from(self, c: int) -> int:
        return int(free_from(self.view, c))

    def swap_free(self, u: int, v: int, t: int) -> bool:
        return bool(swap_free(self.view, u, v, t))

    def occupant(self, c: int, t: int) -> int:
        return int(occupant(self.view, c, t))

    def intervals(self, c: int) -> list[tuple[int, int, int]]:
        """``(lo, hi, robot)`` of every interval of ``c``, in order (for tests and logs)."""
        o, n = int(self._off[c]), int(self._cnt[c])
        return list(zip(self._lo[o:o + n].tolist(), self._hi[o:o + n].tolist(), self._who[o:o + n].tolist(),
                        strict=True))

kernel_cache.refresh(__name__, globals(), [])
