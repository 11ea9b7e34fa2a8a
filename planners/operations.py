"""Anytime lifelong planning over operations: EPIBT, then windowed LNS.

PIBT (Okumura et al. 2022) chooses one action per robot per step. Where
robots turn (the League of Robot Runners' turn model), one action is too
short a view: a robot that must turn before it drives holds its cell for a
step or two, and PIBT pushing it "aside" only turns it. EPIBT (Yukhnevich
and Andreychuk 2025, "Enhancing PIBT via Multi-Action Operations") chooses
among short *operations* instead: every distinct sequence of ``depth``
actions (turn then go, go twice, wait...), each a path of cells over the next
``depth`` steps. Robots choose in priority order, each its cheapest operation
that collides with nobody chosen before it; an operation that drives through
the cell of a robot yet to choose makes that robot choose now, with the
first's cells reserved (priority inheritance). If it cannot get out of the
way, every choice made for that operation is taken back and the first robot
tries its next one (perhaps one that comes a step later and leaves the other
time to turn). Every choice avoids every choice kept, so the plan over the
window is collision-free (vertex and swap conflicts; following a robot that
leaves is allowed, as in the world's rules).

An operation's cost is the steps to the goal if the goal is reached inside
the window, else the window plus the route table's remaining distance from
where the operation ends (over headings: turns count), plus a quarter step
a turn, a step more for an operation that turns straight back after last
step's turn, and, for a robot with a windowed plan (``OperationScheduler``
keeps ``LifelongScheduler``'s), a penalty if it leaves that plan's next
cells. Their sum over the fleet is the windowed objective. (Turning back is
what a dense floor wastes most: at 600 robots on random-32-32-20, 100 steps,
``bench/churn.py``, 40 % of robot-steps were turns and 9.5 % undid the last
step's turn; the flip cost brings those to 5.9 %, and 400 robots finished
4.92 tasks a step against 4.59 without it, 300 steps at 0.25 s.)

On a dense floor (robots on ``fleet.planners.guidance.DENSE`` of the free cells or
more, by default) the searches and the operations' costs also price each
move by its direction: crisscross lanes, every row and column one way,
alternately, a move against its lane a step more (``fleet.planners.guidance``,
which has the figures), so that robots meet head on less often.

Under a budget in seconds the windowed searches that make the plans stop by
60 % of it (by what a search has cost so far), so a dense floor, where
searches fail slowly, stays inside the step. The plans matter more there
than the LNS: at 600 robots, 300 steps, a share of 0.4 finished 1.17 tasks a
step, 0.6 1.70 and 0.8 1.87 (but over the budget), one run each.

Then, for as long as the step's budget lasts (a wall-clock budget, or a
count of neighbourhoods for reproducible runs), windowed LNS improves the
plan (MAPF-LNS, Li et al. 2021, in the windowed form of WPPL, Jiang et al.
2024): take a neighbourhood of robots (a robot behind its best operation and
the robots round it), drop their operations, choose again for them one at a
time in a random order against everybody else (prioritised planning over the
window, exact for each robot: every operation is tried), and keep the change
if the fleet's windowed cost went down. The LNS works in two bands of rows
at once, a thread each (numba's ``prange``), the bands ``depth`` rows clear
of the line between them, so no thread reads what the other writes and the
plan does not depend on their timing: 1.42 to 1.89 times the neighbourhoods
a second of one thread (``python bench/anytime.py --lns-rate``, 400 and 600
robots on random-32-32-20, six runs). Only each robot's first action is
executed; the next step plans again, each robot's last plan first among its
candidates where it still holds.

The kernels work on flat arrays (cells as ids, ``Warehouse.neighbors``,
cost-to-go rows of a route table, states ``cell * headings + heading``).
"""

from __future__ import annotations

import itertools
import time

import numba
import numpy as np

from fleet.envs.dynamics import CLOCKWISE, COUNTER, FORWARD, TURN_WAIT, WAIT
from fleet.envs.maps import Warehouse
from fleet.planners import kernel_cache
from fleet.planners.errors import SchedulerError
from fleet.planners.guidance import DENSE, LANE_COST, crisscross
from fleet.planners.lifelong import LifelongScheduler
from fleet.planners.tables import RouteSource

__all__ = ["OperationScheduler", "operation_table"]

_MASK = (1 << 63) - 1  # generator states stay int64
#: Choices EPIBT may make for one robot at the top of a chain of asking: a
#: robot asked to move and failing may be asked again for its asker's next
#: operation, and past this many choices robots in the way are no longer asked.
_CALLS = 4096
#: What a turn costs beyond its step: a turn that does not pay loses to a wait (no turning to and fro).
_TURN_COST = 0.25
#: What turning straight back costs (undoing the last step's turn): a robot that turned commits to its new heading.
_FLIP_COST = 1.0
#: The share of a step's budget in seconds the windowed searches (the guide's plans) may take.
_SEARCH_SHARE = 0.6
_BIG = 1 << 30  # the cost of an operation that leads where the goal cannot be reached


def operation_table(motion: str, depth: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every distinct operation of ``depth`` actions from each heading.

    Two sequences are the same operation when they visit the same cells at
    every step and end facing the same way (``CLOCKWISE, COUNTER`` is a wait
    twice over); of those the one with the fewest turns is kept, and of
    those the first in the order forward, clockwise, counter-clockwise,
    wait, so that a robot turns as early as it can.
    The grid model has one "heading" and the five grid actions.

    Returns:
        ``(dirs, heads, first, count, wait)``: ``dirs[h, o, k]`` the direction
        (0 N, 1 E, 2 S, 3 W) operation ``o`` from heading ``h`` drives at its
        step ``k``, -1 for none; ``heads[h, o, k]`` its heading after that step;
        ``first[h, o]`` its first action (the world's action code);
        ``count[h]`` the operations from heading ``h``; ``wait[h]`` the index
        of the operation that waits throughout.

    >>> dirs, heads, first, count, wait = operation_table("turn", 2)
    >>> count.tolist()  # forward twice, forward and wait, turn and go, ...
    [11, 11, 11, 11]
    >>> dirs[0, wait[0]].tolist(), dirs[1, 0].tolist()
    ([-1, -1], [1, 1])
    """
    if motion not in ("grid", "turn") or depth < 1:
        raise ValueError(f"need motion 'grid' or 'turn' and depth >= 1, got {motion!r}, {depth!r}")
    actions = (FORWARD, CLOCKWISE, COUNTER, TURN_WAIT) if motion == "turn" else (0, 1, 2, 3, WAIT)
    n_heads = 4 if motion == "turn" else 1
    tables = []
    for h0 in range(n_heads):
        seen: dict = {}
        for seq in itertools.product(actions, repeat=depth):
            h, r, c, cells, ds, hs = h0, 0, 0, [], [], []
            for a in seq:
                d = -1
                if motion == "turn":
                    if a == FORWARD:
                        d = h
                    elif a == CLOCKWISE:
                        h = (h + 1) % 4
                    elif a == COUNTER:
                        h = (h + 3) % 4
                elif a != WAIT:
                    d = a
                if d >= 0:
                    r, c = r + (-1, 0, 1, 0)[d], c + (0, 1, 0, -1)[d]
                cells.append((r, c))
                ds.append(d)
                hs.append(h)
            key = (tuple(cells), h)
            turns = sum(a in (CLOCKWISE, COUNTER) for a in seq) if motion == "turn" else 0
            if key not in seen or turns < seen[key][3]:
                seen[key] = (ds, hs, seq[0], turns)
        tables.append(list(seen.values()))
    m = max(len(t) for t in tables)
    dirs = np.full((n_heads, m, depth), -1, dtype=np.int64)
    heads = np.zeros((n_heads, m, depth), dtype=np.int64)
    first = np.zeros((n_heads, m), dtype=np.int64)
    count = np.zeros(n_heads, dtype=np.int64)
    wait = np.zeros(n_heads, dtype=np.int64)
    for h0, ops in enumerate(tables):
        count[h0] = len(ops)
        for o, (ds, hs, a, _) in enumerate(ops):
            dirs[h0, o] = ds
            heads[h0, o] = hs
            first[h0, o] = a
            if all(d < 0 for d in ds) and all(x == h0 for x in hs):
                wait[h0] = o
    return dirs, heads, first, count, wait


# ------------------------------------------------------------------ kernels
@numba.njit(cache=True)
def _trace(i, o, cells, heads, nbr, dirs, opheads, out):
    """Robot ``i``'s cells under operation ``o`` into ``out[0..depth]``
    (``out[0]`` its cell now); False if it drives into a shelf or off the map."""
    n_cells = nbr.shape[0]
    h = heads[i]
    c = cells[i]
    out[0] = c
    for k in range(dirs.shape[2]):
        d = dirs[h, o, k]
        if d >= 0:
            v = nbr[c, d]
            if v == n_cells or v == c:
                return False
            c = v
        out[k + 1] = c
    return True


@numba.njit(cache=True)
def _op_cost(i, o, path, goals, rows, pool, big, n_heads, heads, opheads, dirs, free_cost, guide, penalty):
    """The windowed cost of robot ``i``'s operation ``o`` along ``path``: the
    step the goal is reached, else the window plus the route's remaining
    length; ``penalty`` more if it leaves the robot's guide path (its
    windowed plan's next cells; ``guide[i, 1] < 0``: none); a quarter step a
    turn, and ``_FLIP_COST`` more if its first action turns the robot back
    to ``guide[i, depth + 1]``, the heading it turned from last step; and
    the guidance of every move it makes.

    ``free_cost`` is ``(5 * n_cells,)``: first, by cell, what ending there
    costs a robot with no goal; then, at ``n_cells + cell * 4 + direction``,
    the guidance, what a move from that cell that way costs more
    (``fleet.planners.guidance``; zeros for none)."""
    depth = path.shape[0] - 1
    extra = 0.0
    nc = free_cost.shape[0] // 5
    for k in range(depth):
        d = dirs[heads[i], o, k]
        if d >= 0:
            extra += free_cost[nc + path[k] * 4 + d]
    if guide[i, 1] >= 0:
        for k in range(1, depth + 1):
            if path[k] != guide[i, k]:
                extra = penalty
                break
    if n_heads > 1:  # a turn that does not pay is worse than a wait: no turning to and fro
        h = heads[i]
        if guide[i, depth + 1] >= 0 and opheads[h, o, 0] == guide[i, depth + 1]:
            extra += _FLIP_COST
        for k in range(depth):
            if opheads[heads[i], o, k] != h:
                extra += _TURN_COST
            h = opheads[heads[i], o, k]
    return extra + _plain_cost(i, o, path, goals, rows, pool, big, n_heads, heads, opheads, free_cost)


@numba.njit(cache=True)
def _plain_cost(i, o, path, goals, rows, pool, big, n_heads, heads, opheads, free_cost):
    depth = path.shape[0] - 1
    g = goals[i]
    if g < 0:  # no goal: anywhere will do, but off the cells others need
        return float(free_cost[path[depth]])
    for k in range(1, depth + 1):
        if path[k] == g:
            return float(k)
    end_head = opheads[heads[i], o, depth - 1] if n_heads > 1 else 0
    h = np.int64(pool[rows[i], path[depth] * n_heads + end_head])
    if h >= big:
        return float(_BIG)
    return float(depth + h)


@numba.njit(cache=True)
def _free(i, path, occ, decided):
    """Whether ``path`` collides with nobody chosen (``occ``): no cell held at
    its time by another robot, no swap with a robot chosen to come the other way."""
    depth = path.shape[0] - 1
    for k in range(1, depth + 1):
        v = path[k]
        b = occ[k, v]
        if b >= 0 and b != i:
            return False
        u = path[k - 1]
        if u != v:
            b = occ[k - 1, v]
            if b >= 0 and b != i and decided[b] and occ[k, u] == b:
                return False
    return True


@numba.njit(cache=True)
def _candidates(i, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count, free_cost, guide,
                penalty, tie, prefer, ops, costs, paths):
    """Robot ``i``'s valid operations, cheapest first, into ``ops``, ``costs``
    (their windowed costs) and ``paths``; returns how many. Equal costs go
    by ``tie`` (half a step at most, by the cell an operation ends on), and
    ``prefer[i]``, its last plan's operation gone on with, first."""
    h = heads[i]
    m = 0
    depth = dirs.shape[2]
    path = np.empty(depth + 1, dtype=np.int64)
    keys = np.empty(count[h], dtype=np.float64)
    for o in range(count[h]):
        if not _trace(i, o, cells, heads, nbr, dirs, opheads, path):
            continue
        c = _op_cost(i, o, path, goals, rows, pool, big, n_heads, heads, opheads, dirs, free_cost, guide, penalty)
        key = c + (0.5 * tie[path[depth]] if o != prefer[i] else 0.0)
        j = m  # insertion sort
        while j > 0 and keys[j - 1] > key:
            keys[j] = keys[j - 1]
            costs[j] = costs[j - 1]
            ops[j] = ops[j - 1]
            paths[j] = paths[j - 1]
            j -= 1
        keys[j] = key
        costs[j] = c
        ops[j] = o
        paths[j] = path
        m += 1
    return m


@numba.njit(cache=True)
def _place(i, path, occ):
    for k in range(1, path.shape[0]):
        occ[k, path[k]] = i


@numba.njit(cache=True)
def _lift(i, path, occ):
    for k in range(1, path.shape[0]):
        if occ[k, path[k]] == i:
            occ[k, path[k]] = -1


@numba.njit(cache=True)
def _undo(mark, n_log, log, plan, occ, decided):
    """Take back the choices ``log[mark:n_log]``; returns ``mark``."""
    for q in range(mark, n_log):
        j = log[q]
        _lift(j, plan[j], occ)
        decided[j] = False
    return mark


@numba.njit(cache=True)
def _choose(i0, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count, wait, free_cost, guide,
            penalty, tie, prefer, occ, decided, op_of, plan, cost_of, stats, max_calls, f_robot, f_m, f_q, f_k,
            f_mark, f_ops, f_costs, f_paths, log, f_need, failed_by):
    """EPIBT for robot ``i0`` (not yet chosen): its cheapest free operation,
    each robot yet to choose in its way choosing next, with its cells
    reserved (priority inheritance). A robot asked to choose that finds no
    free operation is left to choose later, and the one who asked tries its
    next operation, perhaps one that comes later and gives it time to turn
    and go; ``i0`` itself waits if it finds none.

    An operation that fails takes back every choice made for it (the
    choices of the robots it asked, and theirs: they may have planned into
    cells it would have left), so a robot that has not chosen always has its
    own cell to wait in: nobody plans into it without asking it. A robot
    that could not get out of the way by step ``k`` of the window is not
    asked again this step to be out of it by then or sooner
    (``failed_by``), and past ``max_calls`` choices for ``i0``, robots in
    the way are no longer asked.

    The recursion of the paper runs on an explicit stack (``f_*``: each
    frame's robot, its candidates, the one it is on and how far along that
    one's path it has asked)."""
    depth = dirs.shape[2]
    sp = 0
    f_need[0] = 0
    f_robot[0] = i0
    f_m[0] = _candidates(i0, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count, free_cost,
                         guide, penalty, tie, prefer, f_ops[0], f_costs[0], f_paths[0])
    f_q[0] = -1
    n_log = 0
    stats[3] += 1
    calls = 1
    mode = 0  # 0: on to the next candidate; 1: ask the robots in the way; 2: the one asked found one; 3: it did not
    while sp >= 0:
        i = f_robot[sp]
        if mode == 2:
            mode = 1
        elif mode == 3:
            n_log = _undo(f_mark[sp], n_log, log, plan, occ, decided)
            _lift(i, f_paths[sp, f_q[sp]], occ)
            decided[i] = False
            mode = 0
        if mode == 1:
            path = f_paths[sp, f_q[sp]]
            k = f_k[sp]
            asked = False
            over = False
            while k <= depth:
                j = occ[0, path[k]]
                if j >= 0 and j != i and not decided[j]:
                    if calls >= max_calls or failed_by[j] >= k:  # it could not be out of the way even sooner
                        over = True
                        break
                    stats[1] += 1
                    stats[3] += 1
                    calls += 1
                    f_k[sp] = k + 1
                    sp += 1
                    f_need[sp] = k
                    f_robot[sp] = j
                    f_m[sp] = _candidates(j, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads,
                                          count, free_cost, guide, penalty, tie, prefer, f_ops[sp], f_costs[sp],
                                          f_paths[sp])
                    f_q[sp] = -1
                    asked = True
                    break
                k += 1
            if asked:
                mode = 0
                continue
            if over:
                n_log = _undo(f_mark[sp], n_log, log, plan, occ, decided)
                _lift(i, path, occ)
                decided[i] = False
                mode = 0
            else:  # everybody in the way is out of it: chosen
                q = f_q[sp]
                op_of[i] = f_ops[sp, q]
                plan[i] = path
                cost_of[i] = f_costs[sp, q]
                log[n_log] = i
                n_log += 1
                sp -= 1
                mode = 2
                continue
        # mode 0: the next free candidate
        q = f_q[sp] + 1
        while q < f_m[sp] and not _free(i, f_paths[sp, q], occ, decided):
            q += 1
        if q < f_m[sp]:
            f_q[sp] = q
            _place(i, f_paths[sp, q], occ)
            decided[i] = True
            f_k[sp] = 1
            f_mark[sp] = n_log
            mode = 1
            continue
        stats[2] += 1
        failed_by[i] = max(failed_by[i], f_need[sp])
        if sp == 0:
            # Nowhere to go: it waits (its cell is its own: nobody plans into
            # the cell of a robot yet to choose without asking it first).
            o = wait[heads[i]]
            path = f_paths[0, 0]
            _trace(i, o, cells, heads, nbr, dirs, opheads, path)
            _place(i, path, occ)
            decided[i] = True
            op_of[i] = o
            plan[i] = path
            cost_of[i] = _op_cost(i, o, path, goals, rows, pool, big, n_heads, heads, opheads, dirs, free_cost, guide,
                                  penalty)
        sp -= 1
        mode = 3


@numba.njit(cache=True)
def _epibt(cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count, wait, free_cost, guide, penalty,
           tie, prefer, order, fixed, occ, op_of, plan, cost_of, stats, max_calls):
    """One EPIBT step over the whole fleet: every robot's operation
    (``op_of``), its cells (``plan``) and windowed cost (``cost_of``).
    ``fixed`` robots (at work) wait throughout. ``stats`` += [robots,
    inherited choices, choices that found nothing, choices made]."""
    n = cells.shape[0]
    depth = dirs.shape[2]
    occ[:] = -1
    decided = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        occ[0, cells[i]] = i
    m_max = dirs.shape[1]
    f_robot = np.empty(n, dtype=np.int64)
    f_m = np.empty(n, dtype=np.int64)
    f_q = np.empty(n, dtype=np.int64)
    f_k = np.empty(n, dtype=np.int64)
    f_mark = np.empty(n, dtype=np.int64)
    log = np.empty(n, dtype=np.int64)
    f_need = np.empty(n, dtype=np.int64)
    failed_by = np.zeros(n, dtype=np.int64)  # a robot asked that could not be out of the way by this step
    f_ops = np.empty((n, m_max), dtype=np.int64)
    f_costs = np.empty((n, m_max), dtype=np.float64)
    f_paths = np.empty((n, m_max, depth + 1), dtype=np.int64)
    path = np.empty(depth + 1, dtype=np.int64)
    for i in range(n):
        if fixed[i]:
            o = wait[heads[i]]
            _trace(i, o, cells, heads, nbr, dirs, opheads, path)
            _place(i, path, occ)
            decided[i] = True
            op_of[i] = o
            plan[i] = path
            cost_of[i] = 0.0
    for i in order:
        if not decided[i]:
            stats[0] += 1
            _choose(i, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count, wait, free_cost,
                    guide, penalty, tie, prefer, occ, decided, op_of, plan, cost_of, stats, max_calls, f_robot, f_m,
                    f_q, f_k, f_mark, f_ops, f_costs, f_paths, log, f_need, failed_by)


@numba.njit(cache=True)
def _xorshift(s):
    """The next state of a 64-bit xorshift generator (its own, so that a
    run's draws do not depend on numba's generator or threads)."""
    s ^= (s << np.uint64(13)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    s ^= s >> np.uint64(7)
    s ^= (s << np.uint64(17)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    return s


@numba.njit(cache=True)
def _lns(iterations, seed, size, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count,
         free_cost, guide, penalty, fixed, occ, op_of, plan, cost_of, best_of, stats, lo, hi):
    """``iterations`` neighbourhoods of windowed LNS over the robots whose
    cell ids are in ``[lo, hi)`` (a band of rows: ids run row by row), each
    of at most ``size`` robots: a seed robot whose operation costs more than
    its best one (``best_of``) and the robots nearest to it. ``stats`` +=
    [neighbourhoods tried, kept, cost saved]. Returns the generator's state."""
    n = cells.shape[0]
    n_cells = nbr.shape[0]
    depth = dirs.shape[2]
    m_max = dirs.shape[1]
    s = np.uint64(seed) | np.uint64(1)
    members = np.empty(size, dtype=np.int64)
    old_ops = np.empty(size, dtype=np.int64)
    old_cost = np.empty(size, dtype=np.float64)
    old_plan = np.empty((size, depth + 1), dtype=np.int64)
    new_ops = np.empty(size, dtype=np.int64)
    new_cost = np.empty(size, dtype=np.float64)
    new_plan = np.empty((size, depth + 1), dtype=np.int64)
    decided = np.ones(n, dtype=np.bool_)
    ops = np.empty(m_max, dtype=np.int64)
    costs = np.empty(m_max, dtype=np.float64)
    paths = np.empty((m_max, depth + 1), dtype=np.int64)
    no_tie = np.zeros(n_cells + 1, dtype=np.float64)
    no_prefer = np.full(n, -1, dtype=np.int64)
    queue = np.empty(n_cells, dtype=np.int64)
    seen = np.zeros(n_cells, dtype=np.int64)  # BFS marks, by iteration
    for it in range(iterations):
        # A seed robot behind its best operation, in this band (an iteration
        # that draws none in 32 tries makes no neighbourhood).
        a = -1
        for _ in range(32):
            s = _xorshift(s)
            r = np.int64(s % np.uint64(n))
            if not fixed[r] and lo <= cells[r] < hi and cost_of[r] > best_of[r]:
                a = r
                break
        if a < 0:
            continue
        stats[0] += 1
        # The neighbourhood: robots nearest to it (a breadth-first search over
        # the map from its cell), up to ``size``, all in the band.
        m = 0
        head, tail = 0, 1
        queue[0] = cells[a]
        seen[cells[a]] = it + 1
        while head < tail and m < size and head < 8 * size:
            c = queue[head]
            head += 1
            j = occ[0, c]
            if j >= 0 and not fixed[j] and lo <= cells[j] < hi:
                members[m] = j
                m += 1
            for d in range(4):
                v = nbr[c, d]
                if v < n_cells and seen[v] != it + 1:
                    seen[v] = it + 1
                    queue[tail] = v
                    tail += 1
        before = 0.0
        for q in range(m):
            j = members[q]
            old_ops[q] = op_of[j]
            old_cost[q] = cost_of[j]
            old_plan[q] = plan[j]
            before += cost_of[j]
            _lift(j, plan[j], occ)
            decided[j] = False
        # Prioritised planning over the window, in a random order.
        for q in range(m - 1, 0, -1):
            s = _xorshift(s)
            r = np.int64(s % np.uint64(q + 1))
            members[q], members[r] = members[r], members[q]
            old_ops[q], old_ops[r] = old_ops[r], old_ops[q]
            old_cost[q], old_cost[r] = old_cost[r], old_cost[q]
            for k in range(depth + 1):
                old_plan[q, k], old_plan[r, k] = old_plan[r, k], old_plan[q, k]
        after = 0.0
        ok = True
        for q in range(m):
            j = members[q]
            k_ops = _candidates(j, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count,
                                free_cost, guide, penalty, no_tie, no_prefer, ops, costs, paths)
            got = -1
            for p in range(k_ops):
                if _free(j, paths[p], occ, decided):
                    got = p
                    break
            if got < 0:
                ok = False
                for p in range(q):
                    _lift(members[p], new_plan[p], occ)
                break
            new_ops[q] = ops[got]
            new_cost[q] = costs[got]
            new_plan[q] = paths[got]
            _place(j, paths[got], occ)
            decided[j] = True
            after += costs[got]
        if ok and after < before - 1e-9:
            stats[1] += 1
            stats[2] += before - after
            for q in range(m):
                j = members[q]
                op_of[j] = new_ops[q]
                cost_of[j] = new_cost[q]
                plan[j] = new_plan[q]
        else:
            if ok:
                for q in range(m):
                    _lift(members[q], new_plan[q], occ)
            for q in range(m):
                j = members[q]
                _place(j, old_plan[q], occ)
                op_of[j] = old_ops[q]
                cost_of[j] = old_cost[q]
                plan[j] = old_plan[q]
        for q in range(m):
            j = members[q]
            decided[j] = True
    return s


@numba.njit(cache=True, parallel=True)
def _lns_bands(iterations, seeds, size, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count,
               free_cost, guide, penalty, fixed, occ, op_of, plan, cost_of, best_of, stats, los, his):
    """``_lns`` in every band ``[los[b], his[b])`` at once, one thread a band,
    ``iterations`` neighbourhoods each, generator ``seeds[b]`` and
    ``stats[b]`` its own. The bands must be far enough apart that no
    operation of a robot in one reaches a cell an operation of a robot in
    another can (``OperationScheduler._bands``): then no thread reads what
    another writes, and the result does not depend on their timing."""
    for b in numba.prange(los.shape[0]):
        seeds[b] = _lns(iterations, seeds[b], size, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads,
                        count, free_cost, guide, penalty, fixed, occ, op_of, plan, cost_of, best_of, stats[b],
                        los[b], his[b])


@numba.njit(cache=True)
def _best_costs(cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count, free_cost, guide, penalty,
                fixed, out):
    """Each robot's cheapest operation's cost, as if it were alone."""
    depth = dirs.shape[2]
    path = np.empty(depth + 1, dtype=np.int64)
    for i in range(cells.shape[0]):
        best = float(_BIG)
        if not fixed[i]:
            for o in range(count[heads[i]]):
                if _trace(i, o, cells, heads, nbr, dirs, opheads, path):
                    best = min(best, _op_cost(i, o, path, goals, rows, pool, big, n_heads, heads, opheads, dirs,
                                              free_cost, guide, penalty))
        out[i] = best


def continuations(dirs: np.ndarray, heads: np.ndarray, count: np.ndarray) -> np.ndarray:
    """``cont[h, o]``: the operation that goes on with operation ``o`` from
    heading ``h`` once its first action is done (its remaining steps, then a
    wait where there is one such operation), -1 for none."""
    n_heads, m, depth = dirs.shape
    cont = np.full((n_heads, m), -1, dtype=np.int64)
    for h in range(n_heads):
        for o in range(count[h]):
            h1 = heads[h, o, 0]
            rest, rest_heads = dirs[h, o, 1:].tolist(), heads[h, o, 1:].tolist()
            for o1 in range(count[h1]):
                if dirs[h1, o1, :-1].tolist() == rest and heads[h1, o1, :-1].tolist() == rest_heads:
                    last_waits = dirs[h1, o1, -1] < 0 and heads[h1, o1, -1] == heads[h1, o1, -2] if depth > 1 else True
                    if cont[h, o] < 0 or last_waits:
                        cont[h, o] = o1
                    if last_waits:
                        break
    return cont


# ---------------------------------------------------------------- scheduler
class OperationScheduler(LifelongScheduler):
    """Lifelong planning whose plans are executed by EPIBT over operations,
    improved by windowed LNS.

    ``LifelongScheduler`` plans every robot ``window`` steps ahead (WHCA*
    over the reservations, in the turn model over headings); here those
    plans guide, and EPIBT decides: each robot's operations cost as the
    module's docstring says, ``penalty`` more for one that leaves the next
    ``depth`` cells of its plan, so a robot follows its plan where it can,
    and where it cannot (a robot in the way that must turn first, a plan
    broken by a delay) it chooses the best operation that is free, asking the
    robots in its way to choose theirs first. The windowed LNS then improves
    the operations with the step's budget. In the turn model the world's
    actions come out too (``actions``), so that a robot planned to turn turns.

    Args:
        warehouse, table, window, replan, stuck_window, seed, motion: as
            ``LifelongScheduler``'s.
        depth: actions per operation (default 3 turning, 2 grid).
        step_budget: seconds of planning a step may take, all told, counted
            from ``step``'s ``started`` (the LNS improves until then); None
            for none.
        step_iterations: LNS neighbourhoods a step (reproducible, unlike a
            budget in seconds); None for none. With neither, no LNS.
        neighbourhood: robots per LNS neighbourhood.
        penalty: the cost of leaving the plan's path, in steps.
        threads: bands of rows the LNS works on at once, a thread each
            (numba's; on a map of fewer than ``threads * (2 * depth + 2)``
            rows, one). The plan depends on it, not on the machine's cores:
            with fewer cores the bands take turns.
        lanes: guidance (``fleet.planners.guidance.crisscross``): what a move
            against its lane costs, in steps, in the windowed searches and
            the operations' costs; 0 for none. None (the default) lays lanes
            of ``LANE_COST`` where the fleet fills ``DENSE`` of the free
            cells (decided at ``reset``), none below; ``lane_cost`` says which.

    Attributes:
        actions: after each step, every robot's action in the world's codes
            (``fleet.envs.dynamics``: the turn model's ``FORWARD``, ``CLOCKWISE``,
            ``COUNTER``, ``TURN_WAIT``; the grid's moves 0-3 and ``WAIT``).
        stats: ``LifelongScheduler``'s and ``chosen`` (robots EPIBT chose for
            at the top of a chain), ``inherited`` (choices asked for by
            another robot: priority inheritance), ``no_operation`` (choices
            that found no free operation), ``choices``, ``lns_tried``,
            ``lns_kept`` (neighbourhoods tried and kept), ``lns_saved``
            (windowed cost saved), ``cost`` (the windowed cost, summed over
            the steps).

    >>> from fleet.envs.maps import load_map
    >>> from fleet.planners.routes import RouteTable
    >>> w = load_map("seed")
    >>> s = OperationScheduler(w, RouteTable(w), step_iterations=10, seed=0)
    >>> cells = [w.cell_id((5, 0)), w.cell_id((5, 10))]
    >>> goals = [w.cell_id((5, 9)), w.cell_id((5, 1))]
    >>> [w.cell(c) for c in s.step(cells, goals)]
    [(5, 1), (5, 9)]
    """

    #: ``step`` sets ``actions``, the world's actions, and counts its budget from ``started``
    plans_actions = True

    def __init__(self, warehouse: Warehouse, table: RouteSource, *, window: int = 32, replan: int = 16,
                 depth: int | None = None, step_budget: float | None = None, step_iterations: int | None = None,
                 neighbourhood: int = 8, penalty: float = 10.0, threads: int = 2, lanes: float | None = None,
                 stuck_window: int = 20, seed: int = 0, motion: str = "grid") -> None:
        if step_budget is not None and (isinstance(step_budget, bool) or not isinstance(step_budget, (int, float))
                                        or not 0 < step_budget < 1e6):
            raise SchedulerError(f"step_budget must be a number of seconds above 0, got {step_budget!r}")
        if step_iterations is not None and (isinstance(step_iterations, bool) or not isinstance(step_iterations, int)
                                            or step_iterations < 0):
            raise SchedulerError(f"step_iterations must be a whole number >= 0, got {step_iterations!r}")
        if step_budget is not None and step_iterations is not None:
            raise SchedulerError("give a step budget in seconds or in iterations, not both")
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise SchedulerError(f"threads must be a whole number >= 1, got {threads!r}")
        if lanes is not None and (isinstance(lanes, bool) or not isinstance(lanes, (int, float))
                                  or not 0 <= lanes < 1e6):
            raise SchedulerError(f"lanes must be a cost in steps >= 0 (0: none), got {lanes!r}")
        if not (isinstance(neighbourhood, int) and neighbourhood >= 2):
            raise SchedulerError(f"neighbourhood must be a whole number >= 2, got {neighbourhood!r}")
        d = 3 if depth is None and motion == "turn" else 2 if depth is None else depth
        if not (isinstance(d, int) and 1 <= d <= 5):
            raise SchedulerError(f"depth must be 1 to 5 actions, got {depth!r}")
        self.depth = d
        self.step_budget = None if step_budget is None else float(step_budget)
        self.step_iterations = step_iterations
        self.neighbourhood = neighbourhood
        self.penalty = float(penalty)
        self.threads = threads
        self.lanes = None if lanes is None else float(lanes)
        self._table = operation_table(motion, d)
        self._cont = continuations(self._table[0], self._table[1], self._table[3])
        self._chunk = 16  # LNS neighbourhoods per kernel call under a budget in seconds (adapted)
        self._per_iteration = 0.0
        super().__init__(warehouse, table, window=window, replan=replan, stuck_window=stuck_window, seed=seed,
                         motion=motion)
        rows_of = np.asarray(warehouse.cells)[:, 0]
        # the first cell id on row r or below (ids run row by row), r = 0 .. H
        self._row_start = np.searchsorted(rows_of, np.arange(warehouse.kinds.shape[0] + 1)).astype(np.int64)

    def reset(self, n_robots: int) -> None:
        super().reset(n_robots)
        n, depth = int(n_robots), self.depth
        self._op_of = np.full(n, -1, dtype=np.int64)
        self._ops_plan = np.zeros((n, depth + 1), dtype=np.int64)
        self._cost = np.zeros(n, dtype=np.float64)
        self._best_cost = np.zeros(n, dtype=np.float64)
        self._occ = np.full((depth + 1, self.n_cells), -1, dtype=np.int64)
        self._turned_from = np.full(n, -1, dtype=np.int64)  # the heading each robot turned from last step (-1: none)
        self._moved_at = np.zeros(n, dtype=np.int64)  # the last step each robot moved (or was at work or at rest)
        self._last_cells = np.full(n, -1, dtype=np.int64)
        self._per_search = None  # the seconds a windowed search takes (a running mean), None before the first
        cost = self.lanes if self.lanes is not None else LANE_COST if n >= DENSE * self.n_cells else 0.0
        self.lane_cost = float(cost)  # the lanes' cost in force (0: none)
        self._lanes = crisscross(self.w, cost) if cost > 0 else None
        #: the kernels' ``free_cost``: what ending on a cell costs a robot with no goal, then the guidance
        self._op_costs = np.concatenate([self._free_cost.astype(np.float64),
                                         np.zeros(4 * self.n_cells) if self._lanes is None else self._lanes])
        self._prefer = np.full(n, -1, dtype=np.int64)  # each robot's last operation gone on with (-1: none)
        self._lns_state = int(self.rng.integers(1, 1 << 62))
        self.actions = np.zeros(0, dtype=np.int64)
        self.stats.update({"chosen": 0, "inherited": 0, "no_operation": 0, "choices": 0, "lns_tried": 0,
                           "lns_kept": 0, "lns_saved": 0.0, "cost": 0.0})
        self.seconds["lns"] = 0.0

    def _deadlocked(self, t: int) -> bool:
        """A deadlock is broken only where the fleet stands still: more than
        half of it has not moved for half the stuck window. On a dense floor
        most robots that make no progress are still moving (at 600 robots on
        random-32-32-20, 81 to 102 of 600 had not moved for 10 steps when the
        default test fired), and breaking that churn, every priority drawn
        afresh, cost 5 to 11 % of the tasks (300 steps at 0.25 s, three
        instances: 374 / 493 / 512 tasks without the breaks, 351 / 443 / 488
        with them). Gridlock (800 robots: 623 of 800 still) is broken as before."""
        still = int(np.count_nonzero(t - self._moved_at >= max(1, self.stuck_window // 2)))
        return still * 2 > len(self._moved_at)

    def _plan(self, *args) -> None:
        """``LifelongScheduler``'s windowed searches, timed: what a search
        costs feeds ``_search_budget``."""
        before, t0 = int(self._counts[0]), time.perf_counter()
        super()._plan(*args)
        searched = int(self._counts[0]) - before
        if searched > 0:
            per = (time.perf_counter() - t0) / searched
            self._per_search = per if self._per_search is None else 0.8 * self._per_search + 0.2 * per

    def _search_budget(self, budget: int, started: float) -> int:
        """Under a budget in seconds, the windowed searches stop by
        ``_SEARCH_SHARE`` of it (by what a search has cost so far), so that
        EPIBT and the LNS have the rest: a dense floor, where searches fail
        slowly, no longer runs over the step's budget."""
        if self.step_budget is None or self._per_search is None:
            return budget
        left = _SEARCH_SHARE * self.step_budget - (time.perf_counter() - started)
        return max(1, min(budget, int(left / self._per_search)))

    def _guide(self, cells: np.ndarray, t: int) -> np.ndarray:
        """``(n, depth + 2)``: columns ``0 .. depth``, each robot's plan's cells
        from ``t`` on (its last cell past the plan's end), ``-1`` for a robot
        with no plan; column ``depth + 1``, the heading it turned from last
        step (``-1``: it did not turn), which ``_op_cost`` charges
        ``_FLIP_COST`` for turning back to. (One array, so the kernels that
        pass the guide on carry both.)"""
        n, depth = len(cells), self.depth
        k = (t - self._t0)[:, None] + np.arange(depth + 1)[None, :]
        length = self._len[:, None]
        at = self._path[np.arange(n)[:, None], np.clip(np.minimum(k, length - 1), 0, self.window)]
        guide = np.where(self._kind[:, None] == 1, at, -1)  # 1: _PATH
        guide[self._kind == 3] = cells[self._kind == 3, None]  # 3: _WORK, held where it stands
        guide[(guide[:, 0] != cells) & (guide[:, 0] >= 0)] = -1  # off its plan already
        return np.ascontiguousarray(np.column_stack([guide, self._turned_from]), dtype=np.int64)

    def _execute(self, cells, goals, working, order, preferred, tie, pool, rows, big, turn_rows, t,
                 started) -> np.ndarray:
        t_in = time.perf_counter() if started is None else float(started)
        self._moved_at[(cells != self._last_cells) | working | (goals < 0)] = t  # at work or at rest: not still
        self._last_cells = cells.copy()
        n = len(cells)
        turn = self.motion == "turn"
        heads = self._headings if turn else np.zeros(n, dtype=np.int64)
        cpool, crows, cbig = turn_rows if turn else (pool, rows, big)
        crows = np.where(goals < 0, -1, crows)
        dirs, opheads, first, count, wait = self._table
        # The last step's operation, gone on with, is first among equals where the robot did its first step.
        prefer = np.where(self._ops_plan[:, 1] == cells, self._prefer, -1)
        guide = self._guide(cells, t)
        stats = np.zeros(4, dtype=np.int64)
        args = (cells, heads, goals, crows, cpool, cbig, 4 if turn else 1, self._nbr, dirs, opheads, count)
        _epibt(*args, wait, self._op_costs, guide, self.penalty, tie, prefer, order, working, self._occ,
               self._op_of, self._ops_plan, self._cost, stats, _CALLS)
        for key, v in zip(("chosen", "inherited", "no_operation", "choices"), stats.tolist(), strict=True):
            self.stats[key] += v
        t_lns = time.perf_counter()
        self._improve(t_in, args, guide, working)
        self.seconds["lns"] += time.perf_counter() - t_lns
        self.stats["cost"] += float(self._cost[~working].sum())
        self._prefer = self._cont[heads, self._op_of]
        self.actions = first[heads, self._op_of]
        if turn:
            turning = (self.actions == CLOCKWISE) | (self.actions == COUNTER)
            self._turned_from = np.where(turning, heads, -1)
        return self._ops_plan[:, 1].copy()

    def _bands(self, state: int) -> tuple[np.ndarray, np.ndarray]:
        """The LNS's bands of cell ids for this call, one per thread: rows
        split at lines drawn from ``state`` (so that no row stays at a
        band's edge), each band ``depth`` rows short of a line on either
        side, so no robot's operation in one band reaches a cell an
        operation from another can (they are ``depth`` moves long)."""
        h, d, k = len(self._row_start) - 1, self.depth, self.threads
        if k == 1 or h < k * (2 * d + 2):
            return np.array([0], dtype=np.int64), np.array([self.n_cells], dtype=np.int64)
        span = h / k
        shift = ((state % 1024) / 1024.0 - 0.5) * span  # the lines move from call to call
        lines = [int(span * b + shift) for b in range(1, k)]
        lo = [0] + [self._row_start[min(h, r + d)] for r in lines]
        hi = [self._row_start[max(0, r - d)] for r in lines] + [self.n_cells]
        return np.array(lo, dtype=np.int64), np.array(hi, dtype=np.int64)

    def _lns_call(self, iterations: int, args, guide, working, stats) -> None:
        """One call of the LNS kernels: ``iterations`` neighbourhoods in all
        (one thread: ``_lns`` over the map; more: ``_lns_bands``, shared
        between the bands)."""
        more = (self._op_costs, guide, self.penalty, working, self._occ, self._op_of, self._ops_plan, self._cost,
                self._best_cost)
        lo, hi = self._bands(self._lns_state)
        if len(lo) == 1:
            self._lns_state = int(_lns(iterations, self._lns_state, self.neighbourhood, *args, *more, stats[0], 0,
                                       self.n_cells)) & _MASK
            return
        seeds = np.array([(self._lns_state * (2 * b + 1) + 0x9E3779B97F4A7C15 * b) & _MASK | 1
                          for b in range(len(lo))], dtype=np.int64)
        _lns_bands(-(-iterations // len(lo)), seeds, self.neighbourhood, *args, *more, stats, lo, hi)
        x = 0
        for v in seeds.tolist():
            x ^= v
        self._lns_state = x & _MASK | 1

    def _improve(self, t_in, args, guide, working) -> None:
        """Windowed LNS for ``step_iterations`` neighbourhoods, or until the
        step's budget is spent (less a reserve for the step's last work)."""
        if self.step_iterations is None and self.step_budget is None or self.step_iterations == 0:
            return
        _best_costs(*args, self._op_costs, guide, self.penalty, working, self._best_cost)
        stats = np.zeros((self.threads, 3), dtype=np.float64)
        if self.step_iterations is not None:
            self._lns_call(self.step_iterations, args, guide, working, stats)
        else:
            # The rest of the step (the flow counts, the actions, the caller's
            # own work) needs a little time: the LNS stops that much earlier.
            deadline = t_in + self.step_budget - min(0.004 + 1e-6 * len(working), 0.2 * self.step_budget)
            chunk = self._chunk
            while time.perf_counter() + self._per_iteration * chunk < deadline:
                now = time.perf_counter()
                self._lns_call(chunk, args, guide, working, stats)
                self._per_iteration = max((time.perf_counter() - now) / chunk, 1e-7)
                chunk = int(min(4096, max(1, 0.002 / self._per_iteration)))  # about 2 ms a call
            self._chunk = chunk
        stats = stats.sum(axis=0)
        self.stats["lns_tried"] += int(stats[0])
        self.stats["lns_kept"] += int(stats[1])
        self.stats["lns_saved"] += float(stats[2])

kernel_cache.refresh(__name__, globals(), [])
