"""The fleet's windowed plans: robots planned in priority order against the reservations.

The kernels of ``fleet.planners.lifelong.LifelongScheduler``, compiled with
numba. A robot's plan is a path of cells from its step ``t0`` (``path``,
``t0``, ``length``), of a kind (``NONE``, ``PATH``, ``REST``, ``WORK``),
reserved in the flat reservation table (``fleet.planners.flat_reservations``)
and counted, move by move, in the flow counts the searches' contraflow cost
reads. ``plan_robots`` is prioritised planning over the robots that need a
plan (RHCR, Li et al. 2021): each by windowed A* (``fleet.planners.astar``)
through the reservations of robots after it in priority order, those whose
reservations its new path overrides planned again at once, after it.
"""

from __future__ import annotations

import numba
import numpy as np

from fleet.planners import astar, flat_reservations, heap, kernel_cache
from fleet.planners.astar import windowed_astar
from fleet.planners.flat_reservations import (
    EMPTY,
    has_priorities,
    hold,
    priority,
    release,
    reserve,
    step_holder,
    unhold,
)

__all__ = ["NONE", "PATH", "REST", "WORK", "advance_flow", "hold_cells", "next_moves", "plan_robots"]

#: What a robot's plan is: none, a path, resting where it stands, at work there.
NONE, PATH, REST, WORK = 0, 1, 2, 3


@numba.njit(cache=True)
def _count_flow(flow, nbr, path, start, length, sign):
    """Add (``sign`` 1) or remove (-1) the moves of ``path[start:length]`` to
    the counts of planned moves by (cell, action)."""
    for k in range(start, length - 1):
        u, v = path[k], path[k + 1]
        if u != v:
            for a in range(4):
                if nbr[u, a] == v:
                    flow[u * 4 + a] += sign
                    break


@numba.njit(cache=True)
def _release(i, t, view, nbr, flow, path, t0, length, kind, hold_steps, reserved):
    """Drop robot ``i``'s reservations (if ``reserved``: they are still in the
    table), and its moves still to come from the flow."""
    p = path[i]
    if reserved:
        if kind[i] == WORK:
            unhold(view, p[0], i)
        elif length[i] > 0:
            for k in range(length[i]):
                release(view, p[k], t0[i] + k, i)
            last = t0[i] + length[i] - 1
            for e in range(1, hold_steps[i] + 1):
                release(view, p[length[i] - 1], last + e, i)
    if kind[i] == PATH:
        _count_flow(flow, nbr, p, max(0, t - t0[i]), length[i], -1)
    kind[i] = NONE
    length[i] = 0
    hold_steps[i] = 0


@numba.njit(cache=True)
def _stand(i, cell, t, kind_now, view, path, t0, length, kind):
    """Robot ``i`` holds its cell at ``t`` only (idle, or no path found)."""
    reserve(view, cell, t, i)
    path[i, 0] = cell
    t0[i] = t
    length[i] = 1
    kind[i] = kind_now


@numba.njit(cache=True)
def _bump(j, i, view, pending, to_plan, size, t, nbr, flow, plans, counts):
    """Robot ``j``'s reservation is in the way of robot ``i``'s new path: if
    ``j`` comes after ``i``, drop ``j``'s plan and queue it to be planned
    again (``to_plan``: the heap of ranks to plan and its keys); returns the heap's size."""
    if j == EMPTY or j == i or priority(view, j) <= priority(view, i):
        return size
    path, t0, length, kind, hold_steps, _ = plans
    _release(j, t, view, nbr, flow, path, t0, length, kind, hold_steps, True)
    if not pending[j]:
        pending[j] = True
        size = heap.push(to_plan[0], size, priority(view, j), to_plan[1])
        counts[2] += 1
    return size


@numba.njit(cache=True)
def plan_robots(todo, must, budget, keep, order, cells, goals, busy, rows, pool, big, view, nbr, flow, weight, t,
                 window, hold_for, max_expansions, tie, plans, work, replanned, counts, bump_held, headings, tpool,
                 trows, lanes):
    """Plan the robots of ``todo`` in priority order; returns how many got a
    plan (their ids in ``replanned``). ``counts`` += [searches, no path, bumped].

    ``order`` lists every robot by rank (``order[r]`` is the robot of rank
    ``r``). With ranks set on the table, a robot plans through the
    reservations of robots after it, and those whose reservations its path
    overrides are planned again after it (in this call, in rank order):
    prioritised planning over the robots that need it, not over everybody.

    At most ``budget`` searches: past it, a robot whose plan is still good
    (not in ``must``, not overridden) keeps it, and the others hold their cell
    at ``t`` for now (PIBT moves them; they are planned at a later step).

    ``keep``: a robot at work already held to the end of its work stays as it
    is. Without it (planning from scratch, the table emptied but for every
    robot's cell at ``t``) only the old plans' moves still to come are dropped
    as each robot is planned: until then they still steer the contraflow cost.

    ``lanes``: guidance, the extra cost of a move by ``cell * 4 + direction``
    (``fleet.planners.guidance``), or None.
    """
    path, t0, length, kind, hold_steps, work_until = plans
    soft = has_priorities(view)
    n = cells.shape[0]
    out = np.empty(window + 1, dtype=np.int32)
    pending = np.zeros(n, dtype=np.bool_)
    # the robots to plan, as a heap of their ranks (the least plans next); a rank's key is itself
    ranks, rank_key = np.empty(n, dtype=np.int64), np.arange(n, dtype=np.float64).reshape(n, 1)
    to_plan = (ranks, rank_key)
    size = 0
    for i in todo:
        if not pending[i]:
            pending[i] = True
            size = heap.push(ranks, size, priority(view, i), rank_key)
    queue = todo.copy()  # without ranks: ``todo`` is taken as it is
    head = 0
    m = 0
    searches = 0
    while (size > 0) if soft else (head < queue.shape[0]):
        if soft:
            i = order[heap.pop(ranks, size, rank_key)]
            size -= 1
        else:
            i = queue[head]
            head += 1
        pending[i] = False
        cell = cells[i]
        if not keep:
            release(view, cell, t, i)
        if busy[i] > 0:
            if keep and kind[i] == WORK and work_until[i] >= t + busy[i] and path[i, 0] == cell:
                continue  # already held to the end of its work
            _release(i, t, view, nbr, flow, path, t0, length, kind, hold_steps, keep)
            # At work (or delayed, stopped): held where it stands to the end of it
            # (and ``hold`` steps past); robots after it planned through its cell
            # in that time are planned again now, round it.
            if soft and bump_held:
                for k in range(min(busy[i] + hold_for, window) + 1):
                    size = _bump(step_holder(view, cell, t + k), i, view, pending, to_plan, size, t, nbr, flow, plans,
                                 counts)
            hold(view, cell, t, t + busy[i] + hold_for, i)
            path[i, 0] = cell
            t0[i] = t
            work_until[i] = t + busy[i]
            kind[i] = WORK
            replanned[m] = i
            m += 1
            continue
        if goals[i] >= 0 and searches >= budget and kind[i] == PATH and not must[i]:
            continue  # over budget: a plan still good is kept
        _release(i, t, view, nbr, flow, path, t0, length, kind, hold_steps, keep)
        if goals[i] < 0:  # nothing to do: here for now, and PIBT may push it on
            _stand(i, cell, t, REST, view, path, t0, length, kind)
            continue
        if searches >= budget:  # over budget: planned at a later step
            _stand(i, cell, t, NONE, view, path, t0, length, kind)
            continue
        searches += 1
        counts[0] += 1
        if headings.shape[0] > 0:  # the turn model: over (cell, heading), by the turn table's costs
            n_out = windowed_astar(view, nbr, tpool[trows[i]], big, cell, goals[i], t, window, i, flow, weight, tie,
                                   max_expansions, work, out, headings[i], lanes)
        else:
            n_out = windowed_astar(view, nbr, pool[rows[i]], big, cell, goals[i], t, window, i, flow, weight, tie,
                                   max_expansions, work, out, -1, lanes)
        if n_out < 0:
            counts[1] += 1
            _stand(i, cell, t, NONE, view, path, t0, length, kind)
            continue
        # The last cell is held ``hold_for`` steps past the path's end: at a goal
        # the robot has its next task by then, and a window's end comes after
        # its next planning (replan <= window). Holding window ends for longer
        # walls off lanes that others then detour.
        last = out[n_out - 1]
        if soft:  # robots after this one whose reservations are in the way: planned again
            for k in range(n_out):
                size = _bump(step_holder(view, out[k], t + k), i, view, pending, to_plan, size, t, nbr, flow, plans,
                             counts)
                if k + 1 < n_out and out[k + 1] != out[k]:
                    j = step_holder(view, out[k + 1], t + k)  # coming the other way
                    if j != EMPTY and step_holder(view, out[k], t + k + 1) == j:
                        size = _bump(j, i, view, pending, to_plan, size, t, nbr, flow, plans, counts)
            for e in range(1, hold_for + 1):
                size = _bump(step_holder(view, last, t + n_out - 1 + e), i, view, pending, to_plan, size, t, nbr, flow,
                             plans, counts)
        for k in range(n_out):
            path[i, k] = out[k]
            reserve(view, out[k], t + k, i)
        for e in range(1, hold_for + 1):
            reserve(view, last, t + n_out - 1 + e, i)
        t0[i] = t
        length[i] = n_out
        kind[i] = PATH
        hold_steps[i] = hold_for
        _count_flow(flow, nbr, path[i], 0, n_out, 1)
        replanned[m] = i
        m += 1
    return m


@numba.njit(cache=True)
def hold_cells(view, cells, t):
    """Every robot holds its cell at ``t``."""
    for i in range(cells.shape[0]):
        reserve(view, cells[i], t, i)


@numba.njit(cache=True)
def next_moves(path, t0, length, kind, cells, t):
    """Each robot's next cell other than its own in its plan from step ``t`` on (-1: none)."""
    n = cells.shape[0]
    out = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        if kind[i] != PATH:
            continue
        for k in range(max(0, t - t0[i]), length[i]):
            if path[i, k] != cells[i]:
                out[i] = path[i, k]
                break
    return out


@numba.njit(cache=True)
def advance_flow(flow, nbr, path, t0, length, kind, t):
    """This step's planned moves are done: no longer to come."""
    for i in range(path.shape[0]):
        if kind[i] == PATH:
            k = t - t0[i]
            if 0 <= k < length[i] - 1:
                _count_flow(flow, nbr, path[i], k, k + 2, -1)


# The kernels above carry compiled copies of the search, the table's accessors and the heap (numba issue 6845).
kernel_cache.refresh(__name__, globals(), [astar, flat_reservations, heap])
