"""Grid dynamics: the one transition function of the world.

Q-learning trains on ``move`` and the environment steps robots with it, so the
learned routes and the simulated robots obey the same rules. The rules are the
tutorial's: a move off the map's edge keeps the robot where it is; a move into
a shelf is a crash (terminal, reward ``CRASH_REWARD``) or, with
``shelves="block"``, a blocked move that keeps the robot in place; every other
step costs ``STEP_REWARD`` and reaching the goal earns ``GOAL_REWARD``.
"""

from __future__ import annotations

import numpy as np

from fleet.envs.maps import Warehouse

__all__ = [
    "CLOCKWISE",
    "COUNTER",
    "CRASH_REWARD",
    "FORWARD",
    "GOAL_REWARD",
    "HEADINGS",
    "STEP_REWARD",
    "TURN_WAIT",
    "WAIT",
    "move",
    "resolve",
    "resolve_targets",
    "resolve_ticks",
    "reward",
    "turn_move",
]

#: The tutorial's rewards table: -1 per aisle cell, +100 at the goal, -100 in a shelf.
STEP_REWARD = -1.0
GOAL_REWARD = 100.0
CRASH_REWARD = -100.0

#: The wait action (the tutorial's four moves are 0..3).
WAIT = 4

#: The turn model's actions (the League of Robot Runners' "MAPF_T"): drive one
#: cell forward, turn clockwise or counter-clockwise in place, wait.
FORWARD, CLOCKWISE, COUNTER, TURN_WAIT = 0, 1, 2, 3
#: Headings, in the order of the grid moves (``fleet.envs.maps.OFFSETS``: up, right,
#: down, left): heading ``h`` drives the way grid action ``h`` moves.
HEADINGS = ("N", "E", "S", "W")


def move(
    warehouse: Warehouse, cells: np.ndarray, actions: np.ndarray, shelves: str = "crash"
) -> tuple[np.ndarray, np.ndarray]:
    """Apply actions to cells, one robot each, ignoring other robots.

    Args:
        warehouse: the map.
        cells: int array of passable cell ids.
        actions: int array of the same shape, 0 up, 1 right, 2 down, 3 left, 4 wait.
        shelves: ``"crash"`` (the tutorial: the result is ``warehouse.shelf``)
            or ``"block"`` (the robot stays where it was).

    Returns:
        ``(next_cells, hit_shelf)``: the resulting ids and a bool mask of the
        moves that ran into a shelf.
    """
    cells = np.asarray(cells)
    actions = np.asarray(actions)
    nxt = np.where(actions == WAIT, cells, warehouse.neighbors[cells, np.minimum(actions, 3)])
    hit = nxt == warehouse.shelf
    if shelves == "block":
        nxt = np.where(hit, cells, nxt)
    elif shelves != "crash":
        raise ValueError(f"shelves must be 'crash' or 'block', got {shelves!r}")
    return nxt, hit


def turn_move(
    warehouse: Warehouse, cells: np.ndarray, headings: np.ndarray, actions: np.ndarray, shelves: str = "crash"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The turn model's ``move``: robots with headings (0 north, 1 east, 2
    south, 3 west) drive forward or turn in place, ignoring other robots.

    Args:
        warehouse: the map.
        cells, headings: int arrays, one entry per robot.
        actions: ``FORWARD``, ``CLOCKWISE``, ``COUNTER`` or ``TURN_WAIT`` each.
        shelves: as for ``move`` (a forward drive into a shelf).

    Returns:
        ``(next_cells, next_headings, hit_shelf)``.

    >>> from fleet.envs.maps import parse_map
    >>> w = parse_map("...\\n.@.\\n")
    >>> turn_move(w, np.array([0, 0]), np.array([1, 2]), np.array([FORWARD, CLOCKWISE]))
    (array([1, 0]), array([1, 3]), array([False, False]))
    """
    cells = np.asarray(cells)
    headings = np.asarray(headings)
    actions = np.asarray(actions)
    forward = actions == FORWARD
    nxt = np.where(forward, warehouse.neighbors[cells, headings], cells)
    hit = forward & (nxt == warehouse.shelf)
    if shelves == "block":
        nxt = np.where(hit, cells, nxt)
    elif shelves != "crash":
        raise ValueError(f"shelves must be 'crash' or 'block', got {shelves!r}")
    turned = np.where(actions == CLOCKWISE, (headings + 1) % 4, headings)
    turned = np.where(actions == COUNTER, (headings + 3) % 4, turned)
    return nxt, turned, hit


def reward(warehouse: Warehouse, next_cells: np.ndarray, goal: np.ndarray | int) -> np.ndarray:
    """The tutorial's reward for entering ``next_cells`` while heading for ``goal``
    (broadcasts: a column of goals against a row of cells gives a table)."""
    next_cells = np.asarray(next_cells)
    out = np.where(next_cells == warehouse.shelf, CRASH_REWARD, STEP_REWARD)
    return np.where(next_cells == np.asarray(goal), GOAL_REWARD, out)


def resolve(
    warehouse: Warehouse, cells: np.ndarray, actions: np.ndarray, shelves: str = "crash"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Move many robots at once, resolving conflicts between them.

    Every robot proposes the cell its action leads to (``move``). A proposal
    fails, and the robot stays where it was, when it would put two robots in
    one cell (a vertex conflict: two robots entering one cell, or one entering
    a cell whose robot stays) or make two robots exchange cells (a swap). A
    failure can make another proposal fail (the robot behind now runs into a
    robot that stays), so the check repeats until no proposal fails: blocking
    propagates along a chain of followers. Following a robot into the cell it
    leaves is allowed, and so is a rotation of three or more robots around a
    cycle. A robot that drives into a shelf under ``shelves="crash"`` leaves
    its cell and takes part in no conflict.

    Args:
        warehouse: the map.
        cells: ``(n,)`` cell ids of the robots, all distinct.
        actions: ``(n,)`` actions, 0 up, 1 right, 2 down, 3 left, 4 wait.
        shelves: ``"crash"`` or ``"block"`` (see ``move``).

    Returns:
        ``(next_cells, collided, crashed)``: where each robot is after the
        step (a crashed robot's entry is ``warehouse.shelf``), which robots'
        moves failed on a conflict, and which crashed into a shelf.

    >>> from fleet.envs.maps import parse_map
    >>> w = parse_map("....")
    >>> resolve(w, np.array([0, 1]), np.array([1, 3]))[1].tolist()  # a head-on swap
    [True, True]
    >>> resolve(w, np.array([0, 1]), np.array([1, 1]))[0].tolist()  # following
    [1, 2]
    """
    cells = np.asarray(cells, dtype=np.intp)
    target, hit = move(warehouse, cells, actions, shelves=shelves)
    crashed = hit if shelves == "crash" else np.zeros(len(cells), dtype=bool)
    return resolve_targets(warehouse, cells, target, crashed)


def resolve_targets(
    warehouse: Warehouse, cells: np.ndarray, target: np.ndarray, crashed: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``resolve`` from proposed cells: ``target[i]`` where robot ``i`` would
    be after the step (its own cell if it stays or turns), ``crashed`` the
    robots that drove into a shelf (out of every conflict). The same
    conflict rules for the grid moves and the turn model."""
    cells = np.asarray(cells, dtype=np.intp)
    n = len(cells)
    target = np.asarray(target).astype(np.intp)
    crashed = np.asarray(crashed, dtype=bool)
    active = ~crashed
    collided = np.zeros(n, dtype=bool)
    if n < 2:
        return target, collided, crashed
    robots = np.arange(n)
    occupant = np.full(warehouse.n_cells + 1, -1, dtype=np.intp)
    occupant[cells[active]] = robots[active]
    live_target = target[active]
    while True:
        counts = np.bincount(live_target, minlength=warehouse.n_cells + 1)
        moving = active & (target != cells)
        safe_target = np.where(active, target, cells)
        clash = moving & (counts[safe_target] > 1)
        other = occupant[safe_target]
        swap = moving & (other >= 0) & (other != robots) & (target[other] == cells)
        bad = clash | swap
        if not bad.any():
            return target, collided, crashed
        collided |= bad
        target[bad] = cells[bad]
        live_target = target[active]


def resolve_ticks(
    warehouse: Warehouse, cells: np.ndarray, headings: np.ndarray, count: np.ndarray, forward: np.ndarray,
    ticks: int, moving: np.ndarray, closed: np.ndarray | None = None,
) -> np.ndarray:
    """One execution tick of forward drives that take ``ticks`` ticks (LoRR 2026's ``agentCounter``).

    A robot driving forward is a unit square between its cell and the next
    one, ``count / ticks`` of the way; its cell changes on the tick that
    completes the drive. Which drives may advance this tick, so that no two
    squares overlap (the Start-Kit's swept-square model with ``agentSize``
    1, which touching squares pass):

    - the next cell must be passable (and not ``closed``), and no other robot
      may be driving into it: a drive under way keeps the cell (even while
      its robot is paused), and of those starting this tick the lowest index
      gets it;
    - a robot standing in the next cell must be driving out of it the same
      way, and stay at least as far along as the robot behind it (a follower
      never closes the gap below one cell); a robot that waits, turns, or
      drives out any other way blocks the cell until it has left. A refusal
      propagates down a chain of followers.

    Args:
        warehouse: the map.
        cells, headings: ``(n,)`` each robot's cell id and heading (0 N, 1 E, 2 S, 3 W).
        count: ``(n,)`` ticks already done of each robot's drive (0: none under way).
        forward: ``(n,)`` bool, the robots whose action is a forward drive (under way or starting).
        ticks: ticks per drive (at least 1).
        moving: ``(n,)`` bool, the drives that ask to advance this tick (a
            paused one, say a delayed robot, does not).
        closed: optional ``(n_cells,)`` bool, cells nobody may enter.

    Returns:
        ``(n,)`` bool: the drives that advance.

    >>> from fleet.envs.maps import parse_map
    >>> w = parse_map("....")
    >>> go = np.array([True, True])
    >>> resolve_ticks(w, np.array([0, 1]), np.array([1, 1]), np.array([0, 0]), go, 3, go).tolist()  # following
    [True, True]
    >>> resolve_ticks(w, np.array([0, 1]), np.array([1, 1]), np.array([0, 0]), go, 3,
    ...               np.array([True, False])).tolist()  # the one in front is paused
    [False, False]
    >>> resolve_ticks(w, np.array([0, 1]), np.array([1, 1]), np.array([0, 1]), go, 3,
    ...               np.array([True, False])).tolist()  # ... a third of the way on: the gap may close to a cell
    [True, False]
    """
    cells = np.asarray(cells, dtype=np.intp)
    n = len(cells)
    headings = np.asarray(headings, dtype=np.intp)
    count = np.asarray(count, dtype=np.int64)
    forward = np.asarray(forward, dtype=bool)
    target = warehouse.neighbors[cells, headings]
    ok = np.asarray(moving, dtype=bool) & forward & (target != warehouse.shelf) & (target != cells)
    if closed is not None:
        ok &= ~np.asarray(closed, dtype=bool)[np.minimum(target, warehouse.n_cells - 1)] | (target == warehouse.shelf)
    if n == 0 or not ok.any():
        return ok
    robots = np.arange(n)
    # who may drive into each cell: a drive under way first, then the lowest index
    claim = forward & (target != warehouse.shelf) & ((count > 0) | ok)
    who = robots[claim]
    key = np.where(count[who] > 0, -1, who)
    order = np.lexsort((key, target[who]))
    first = np.ones(len(order), dtype=bool)
    first[1:] = target[who][order][1:] != target[who][order][:-1]
    owner = np.full(warehouse.n_cells + 1, -1, dtype=np.intp)
    owner[target[who][order][first]] = who[order][first]
    ok &= owner[np.where(ok, target, warehouse.shelf)] == robots
    occupant = np.full(warehouse.n_cells + 1, -1, dtype=np.intp)
    occupant[cells] = robots
    while True:
        after = count + ok  # how far along each robot is after this tick
        o = occupant[np.where(ok, target, warehouse.shelf)]
        has = ok & (o >= 0)
        oo = np.where(has, o, 0)
        bad = has & ~(forward[oo] & (headings[oo] == headings) & (after[oo] >= after))
        if not bad.any():
            return ok
        ok &= ~bad
