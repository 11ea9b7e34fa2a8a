"""Windowed space-time A* against a reservation table (WHCA*, Silver 2005).

One robot's path from ``start`` at ``t0`` for up to ``window`` steps, against
the reservations of the others, compiled with numba. The search knows the
table only through ``fleet.planners.flat_reservations``' accessors (``move_free``,
``cell_free``), the map only through its neighbour table, and the goal only
through a cost-to-go row (the shared route table's steps to the goal).

* A state is ``(t, cell)``; a step moves to a 4-neighbour or waits, and costs
  one time step plus ``weight`` for every planned move of another robot still
  to come over the same edge the other way (``flow``): robots keep to lanes
  that flow their way, as traffic flow optimisation does (Chen et al. 2024),
  plus, with guidance (``lanes``), the fixed cost of the move's direction
  there (``fleet.planners.guidance``).
* The search ends at the goal, if the robot can be there for the step after
  (a lifelong robot only touches its goal and gets its next task), provided
  the goal is within ``window`` steps of the route table; else at the
  window's end, wherever ``g + cost-to-go`` is least.
* Ties between equal ``f`` go to the later state (deeper first), then to a
  random number drawn once per cell (``tie``), which spreads traffic over
  equally short routes instead of sending everybody the same way.

* With a ``heading`` (robots of the turn model, ``fleet.envs.dynamics.turn_move``)
  a state is ``(t, cell, heading)``, and a step drives one cell the way the
  robot faces, turns it a quarter in place or waits, each one time step: the
  path comes back as cells (a turn stays in its cell), and the cost-to-go of
  the grid moves is an admissible heuristic for it.

The frontier is a binary heap (``fleet.planners.heap``) over an append-only list of entries (each
entry's sort key in one row), and the visited states live in dense
``n_cells x (window + 1)`` arrays stamped with a search number, so nothing is
cleared between searches (``SearchSpace``).
"""

from __future__ import annotations

import numba
import numpy as np

from fleet.planners import flat_reservations, heap, kernel_cache
from fleet.planners.flat_reservations import cell_free, move_free

__all__ = ["NO_ROUTE", "SearchSpace", "windowed_astar"]

#: Cost-to-go of a cell with no route to the goal, as the search reads it.
NO_ROUTE = 1 << 30


class SearchSpace:
    """Scratch arrays of the search for one map and window, reused by every
    search (``work`` is what the kernel takes).

    Args:
        n_cells: cells of the map.
        window: the longest search, steps.
        max_expansions: states expanded before a search gives up.
        headings: 4 for robots with headings (the turn model), else 1.
    """

    def __init__(self, n_cells: int, window: int, max_expansions: int, headings: int = 1) -> None:
        states = (window + 1) * n_cells * headings
        entries = 5 * max_expansions + 6  # every expansion pushes at most 5 states
        self.window, self.max_expansions = window, max_expansions
        self.work = (
            np.zeros((states, 2), dtype=np.int32),  # per state: the search that saw it last, its parent state
            np.zeros(states, dtype=np.float64),  # per state: best g
            np.zeros((entries, 5), dtype=np.float64),  # per entry: f, -t, tie, g, state (its key in the heap)
            np.zeros(entries, dtype=np.int32),  # per entry: cell
            np.zeros(entries, dtype=np.int32),  # heap of entries
            np.zeros(3, dtype=np.int64),  # the last search number, states expanded, of them in failed searches
        )

    @property
    def expanded(self) -> int:
        """States expanded by the searches so far."""
        return int(self.work[-1][1])

    @property
    def expanded_in_failures(self) -> int:
        """Of them, by searches that found no path."""
        return int(self.work[-1][2])


@numba.njit(cache=True)
def windowed_astar(view, nbr, cost, big, start, goal, t0, window, robot, flow, weight, tie, max_expansions,
                   work, out, heading=-1, lanes=None):
    """The path of ``robot`` from ``start`` at ``t0``, written to ``out[0:L]``
    (``out[k]`` its cell at ``t0 + k``); returns ``L``, or -1 when no path fits
    the reservations within ``max_expansions`` expanded states.

    Args:
        view: the reservation table (``FlatReservations.view``).
        nbr: ``(n_cells, 4)`` the cell each action leads to (``n_cells`` into
            a shelf, the cell itself off the map's edge).
        cost: ``(n_cells,)`` cost-to-go to ``goal``; ``big`` where there is no
            route. With a heading it may be ``(4 * n_cells,)``, per ``(cell,
            heading)`` state (``RouteTable(motion="turn")``), which counts the turns.
        flow: ``(n_cells * 4,)`` planned moves still to come, by (cell, action).
        weight: cost per planned move the other way over an edge.
        tie: ``(n_cells,)`` random tie-breaking numbers in [0, 1).
        work: ``SearchSpace.work`` for this map, with at least this window
            (and ``headings=4`` for a search with a heading).
        heading: the robot's heading at ``t0`` (0 N, 1 E, 2 S, 3 W) in the
            turn model; -1 (the default) for grid moves.
        lanes: guidance (``fleet.planners.guidance``), ``(n_cells * 4,)`` the extra
            cost of a move from cell ``c`` in direction ``d`` at ``c * 4 + d``;
            None (the default) for none. It is never negative, so the route
            table's cost-to-go stays a lower bound.
    """
    seen, best, entry, ecell, frontier, counter = work
    n = nbr.shape[0]
    counter[0] += 1
    if counter[0] >= 1 << 30:  # stamps about to wrap: start afresh
        seen[:, 0] = 0
        counter[0] = 1
    sid = counter[0]
    h0 = np.int64(cost[start])
    # The goal counts only if the route table says it is within the window.
    goal_free_after = -1 if h0 <= window else 1 << 60
    end = t0 + window
    span = window + 1  # a state's times lie side by side: state * span + (t - t0)
    turn = heading >= 0
    H = 4 if turn else 1  # states per cell; a state is cell * H + heading
    by_state = turn and cost.shape[0] == 4 * n  # a cost-to-go per (cell, heading): the turn model's table
    if by_state:
        h0 = np.int64(cost[start * 4 + heading])
        goal_free_after = -1 if h0 <= window else 1 << 60
    k0 = (start * H + (heading if turn else 0)) * span
    seen[k0, 0] = sid
    seen[k0, 1] = -1
    best[k0] = 0.0
    entry[0, 0], entry[0, 1], entry[0, 2], entry[0, 3] = float(h0 if h0 < big else NO_ROUTE), -t0, tie[start], 0.0
    ecell[0] = start * H + (heading if turn else 0)
    entry[0, 4] = ecell[0]
    size = heap.push(frontier, 0, 0, entry)
    used = 1
    expansions = 0
    while size > 0:
        e = heap.pop(frontier, size, entry)
        size -= 1
        t, state, g_here = -np.int64(entry[e, 1]), ecell[e], entry[e, 3]
        cell, h = state // H, state % H
        key = state * span + (t - t0)
        if g_here > best[key]:
            continue  # a stale entry: the state was reached more cheaply since
        if (cell == goal and t > goal_free_after and cell_free(view, goal, t + 1, robot)) or t == end:
            counter[1] += expansions
            length = t - t0 + 1
            k = key
            for i in range(length - 1, -1, -1):
                out[i] = (k // span) // H
                k = seen[k, 1]
            return length
        expansions += 1
        if expansions > max_expansions:
            counter[1] += expansions
            counter[2] += expansions
            return -1
        nt = t + 1
        for a in range(4 if turn else 5):
            # the direction of a move (-1: the robot stays), and the heading after it
            nh = h
            way = a if a < 4 else -1
            if turn:  # 0 forward, 1 clockwise, 2 counter-clockwise, 3 wait
                way = h if a == 0 else -1
                if a == 1:
                    nh = (h + 1) % 4
                elif a == 2:
                    nh = (h + 3) % 4
            if way >= 0:
                v = nbr[cell, way]
                if v == n or v == cell:
                    continue
                g = g_here + 1.0 + weight * flow[v * 4 + (way + 2) % 4]
                if lanes is not None:
                    g += lanes[cell * 4 + way]
            else:
                v = cell
                g = g_here + 1.0
            nkey = (v * H + nh) * span + (nt - t0)
            if seen[nkey, 0] == sid and g >= best[nkey]:
                continue
            if not move_free(view, cell, v, t, robot):
                continue
            seen[nkey, 0] = sid
            seen[nkey, 1] = key
            best[nkey] = g
            hv = np.int64(cost[v * 4 + nh]) if by_state else np.int64(cost[v])
            entry[used, 0] = g + float(hv if hv < big else NO_ROUTE)
            entry[used, 1] = -nt
            entry[used, 2] = tie[v]
            entry[used, 3] = g
            ecell[used] = v * H + nh
            entry[used, 4] = ecell[used]
            size = heap.push(frontier, size, used, entry)
            used += 1
    counter[1] += expansions
    counter[2] += expansions
    return -1


kernel_cache.refresh(__name__, globals(), [flat_reservations, heap])
