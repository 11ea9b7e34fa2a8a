"""EPIBT: PIBT over short operations (Yukhnevich and Andreychuk 2025).

PIBT (Okumura et al. 2022) chooses one action per robot per step. Where
robots turn (the League of Robot Runners' turn model), one action is too
short a view: a robot that must turn before it drives holds its cell for a
step or two, and PIBT pushing it "aside" only turns it. EPIBT ("Enhancing
PIBT via Multi-Action Operations") chooses among short *operations*
instead: every distinct sequence of ``depth`` actions (turn then go, go
twice, wait...), each a path of cells over the next ``depth`` steps.
Robots choose in priority order, each its cheapest operation that collides
with nobody chosen before it; an operation that drives through the cell of
a robot yet to choose makes that robot choose now, with the first's cells
reserved (priority inheritance). If it cannot get out of the way, every
choice made for that operation is taken back and the first robot tries its
next one (perhaps one that comes a step later and leaves the other time to
turn). Every choice avoids every choice kept, so the plan over the window is
collision-free (vertex and swap conflicts; following a robot that leaves is
allowed, as in the world's rules).

An operation's cost is the steps to the goal if the goal is reached inside
the window, else the window plus the route table's remaining distance from
where the operation ends (over headings: turns count), plus a quarter step
a turn, a step more for an operation that turns straight back after last
step's turn (turning back is what a dense floor wastes most;
``bench/churn.py`` counts it), and, for a robot with a windowed plan
(``fleet.planners.operations.OperationScheduler`` keeps
``LifelongScheduler``'s), a penalty if it leaves that plan's next cells,
and the guidance of every move (``fleet.planners.guidance``). Their sum
over the fleet is the windowed objective, which the windowed LNS
(``fleet.planners.lns``) lowers.

The kernels work on flat arrays (cells as ids, ``Warehouse.neighbors``,
cost-to-go rows of a route table, states ``cell * headings + heading``).
"""

from __future__ import annotations

import itertools

import numba
import numpy as np

from fleet.envs.dynamics import CLOCKWISE, COUNTER, FORWARD, TURN_WAIT, WAIT
from fleet.planners import kernel_cache

__all__ = ["BIG", "CALLS", "FLIP_COST", "TURN_COST", "candidates", "continuations", "epibt", "free", "lift", "op_cost",
           "operation_table", "place", "trace"]

#: Choices EPIBT may make for one robot at the top of a chain of asking: a
#: robot asked to move and failing may be asked again for its asker's next
#: operation, and past this many choices robots in the way are no longer asked.
CALLS = 4096
#: What a turn costs beyond its step: a turn that does not pay loses to a wait (no turning to and fro).
TURN_COST = 0.25
#: What turning straight back costs (undoing the last step's turn): a robot that turned commits to its new heading.
FLIP_COST = 1.0
BIG = 1 << 30  # the cost of an operation that leads where the goal cannot be reached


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


# ------------------------------------------------------------------ kernels
@numba.njit(cache=True)
def trace(i, o, cells, heads, nbr, dirs, opheads, out):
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
def op_cost(i, o, path, goals, rows, pool, big, n_heads, heads, opheads, dirs, free_cost, guide, penalty):
    """The windowed cost of robot ``i``'s operation ``o`` along ``path``: the
    step the goal is reached, else the window plus the route's remaining
    length; ``penalty`` more if it leaves the robot's guide path (its
    windowed plan's next cells; ``guide[i, 1] < 0``: none); a quarter step a
    turn, and ``FLIP_COST`` more if its first action turns the robot back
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
            extra += FLIP_COST
        for k in range(depth):
            if opheads[heads[i], o, k] != h:
                extra += TURN_COST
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
        return float(BIG)
    return float(depth + h)


@numba.njit(cache=True)
def free(i, path, occ, decided):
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
def candidates(i, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count, free_cost, guide,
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
        if not trace(i, o, cells, heads, nbr, dirs, opheads, path):
            continue
        c = op_cost(i, o, path, goals, rows, pool, big, n_heads, heads, opheads, dirs, free_cost, guide, penalty)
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
def place(i, path, occ):
    for k in range(1, path.shape[0]):
        occ[k, path[k]] = i


@numba.njit(cache=True)
def lift(i, path, occ):
    for k in range(1, path.shape[0]):
        if occ[k, path[k]] == i:
            occ[k, path[k]] = -1


@numba.njit(cache=True)
def _undo(mark, n_log, log, plan, occ, decided):
    """Take back the choices ``log[mark:n_log]``; returns ``mark``."""
    for q in range(mark, n_log):
        j = log[q]
        lift(j, plan[j], occ)
        decided[j] = False
    return mark


@numba.njit(cache=True)
def _choose(i0, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count, wait, free_cost, guide,
            penalty, tie, prefer, occ, decided, op_of, plan, cost_of, stats, max_calls, frames):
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

    The recursion of the paper runs on an explicit stack (``frames``: each
    frame's robot, its candidates, the one it is on and how far along that
    one's path it has asked)."""
    per_frame, log, failed_by, f_ops, f_costs, f_paths = frames
    f_robot, f_m, f_q = per_frame[0], per_frame[1], per_frame[2]
    f_k, f_mark, f_need = per_frame[3], per_frame[4], per_frame[5]
    depth = dirs.shape[2]
    sp = 0
    f_need[0] = 0
    f_robot[0] = i0
    f_m[0] = candidates(i0, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count, free_cost,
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
            lift(i, f_paths[sp, f_q[sp]], occ)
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
                    f_m[sp] = candidates(j, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads,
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
                lift(i, path, occ)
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
        while q < f_m[sp] and not free(i, f_paths[sp, q], occ, decided):
            q += 1
        if q < f_m[sp]:
            f_q[sp] = q
            place(i, f_paths[sp, q], occ)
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
            trace(i, o, cells, heads, nbr, dirs, opheads, path)
            place(i, path, occ)
            decided[i] = True
            op_of[i] = o
            plan[i] = path
            cost_of[i] = op_cost(i, o, path, goals, rows, pool, big, n_heads, heads, opheads, dirs, free_cost, guide,
                                  penalty)
        sp -= 1
        mode = 3


@numba.njit(cache=True)
def epibt(cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count, wait, free_cost, guide, penalty,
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
    # _choose's stack: per frame its robot, candidates (count, the one it is on,
    # how far along its path it asked, the log mark, the step it was asked to
    # leave by), the log of choices, the step each robot asked could not leave
    # by, and the candidates' operations, costs and paths
    frames = (np.empty((6, n), dtype=np.int64), np.empty(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
              np.empty((n, m_max), dtype=np.int64), np.empty((n, m_max), dtype=np.float64),
              np.empty((n, m_max, depth + 1), dtype=np.int64))
    path = np.empty(depth + 1, dtype=np.int64)
    for i in range(n):
        if fixed[i]:
            o = wait[heads[i]]
            trace(i, o, cells, heads, nbr, dirs, opheads, path)
            place(i, path, occ)
            decided[i] = True
            op_of[i] = o
            plan[i] = path
            cost_of[i] = 0.0
    for i in order:
        if not decided[i]:
            stats[0] += 1
            _choose(i, cells, heads, goals, rows, pool, big, n_heads, nbr, dirs, opheads, count, wait, free_cost,
                    guide, penalty, tie, prefer, occ, decided, op_of, plan, cost_of, stats, max_calls, frames)


kernel_cache.refresh(__name__, globals(), [])
