"""The step engines of a ``World``: how one step moves the robots.

``step_moves`` is a step of one move each, grid or turn model, all resolved
at once (``fleet.envs.dynamics.resolve``); ``step_ticks`` is a step of
``agent_counter`` execution ticks (the League of Robot Runners 2026 model,
``fleet.envs.dynamics.resolve_ticks``). A ``World`` picks one when it is built.
Each works on the world's ``RobotState`` and calls back the world for the task
bookkeeping (``work``, ``arrive``, ``tick_tasks``), and returns the step's
``(rewards, terminated, collided)`` of the live robots.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from fleet.envs.dynamics import (
    CLOCKWISE,
    COUNTER,
    CRASH_REWARD,
    FORWARD,
    STEP_REWARD,
    TURN_WAIT,
    WAIT,
    resolve,
    resolve_targets,
    resolve_ticks,
    turn_move,
)
from fleet.envs.maps import OFFSETS
from fleet.envs.tasks import PHASES

if TYPE_CHECKING:
    from fleet.envs.world import RobotState, World

__all__ = ["step_moves", "step_ticks"]

CRASHED, COLLIDED = PHASES.index("crashed"), PHASES.index("collided")
_OFFSETS = np.array(OFFSETS, dtype=np.int32)
Outcome = tuple[np.ndarray, np.ndarray, np.ndarray]  # rewards, terminated, collided of the live robots


def step_moves(world: World, s: RobotState, live: np.ndarray, act: np.ndarray, held: np.ndarray) -> Outcome:
    """A step of one move each (grid or turn model), proposals resolved all at once.

    ``act``: ``(n,)`` every robot's action (a held robot's already a wait; this
    engine overwrites the actions of frozen robots and of drives into closed
    cells with waits); ``held``: ``(len(live),)`` the live robots at work.
    """
    w, rules, f, wait = world.warehouse, world.rules, world.faults, world.wait
    turn = world.motion == "turn"
    if f is not None:
        act[live[f.frozen[live]]] = wait  # delayed or stopped: does not move
        way = s.heading[live] if turn else np.minimum(act[live], 3)
        into = w.neighbors[s.pos[live], way]
        moving = act[live] == FORWARD if turn else act[live] != WAIT
        shut = moving & (into != w.shelf) & f.closed[np.minimum(into, w.n_cells - 1)]
        act[live[shut]] = wait  # nobody enters a closed cell
    if turn:
        target, heads, hit = turn_move(w, s.pos[live], s.heading[live], act[live], shelves=rules.shelves)
        crashed = hit if rules.shelves == "crash" else np.zeros(len(live), dtype=bool)
        nxt, collided, crashed = resolve_targets(w, s.pos[live], target, crashed)
        s.heading[live] = heads  # turns never collide; a blocked drive keeps its heading anyway
    else:
        nxt, collided, crashed = resolve(w, s.pos[live], act[live], shelves=rules.shelves)
    s.t += 1
    s.ticks += 1
    world.tick_tasks(s.t)
    s.collided[:] = False
    s.collided[live] = collided
    reward = np.full(len(live), STEP_REWARD)
    reward[collided] += rules.collision_reward
    terminated = np.zeros(len(live), dtype=bool)
    if crashed.any():
        hit = live[crashed]
        s.rc[hit] += _OFFSETS[s.heading[hit] if turn else act[hit]]  # the shelf cell it drove into
        reward[crashed] = CRASH_REWARD
        terminated |= crashed
        s.phase[hit] = CRASHED
        s.goal[hit] = -1
    moved = ~crashed
    s.pos[live[moved]] = nxt[moved]
    s.rc[live[moved]] = w.cells[nxt[moved]]
    if rules.collisions == "terminate" and collided.any():
        terminated |= collided
        s.phase[live[collided]] = COLLIDED
        s.goal[live[collided]] = -1
    arrived = moved & (nxt == s.goal[live]) & ~terminated & ~held
    world.work(live, held, terminated)
    world.arrive(live, arrived, collided, reward, terminated)
    return reward, terminated, collided


def step_ticks(world: World, s: RobotState, live: np.ndarray, act: np.ndarray, held: np.ndarray) -> Outcome:
    """A step of ``agent_counter`` execution ticks (the LoRR 2026 model).

    Each robot's command (``act``) begins at the first tick it can (not
    while delayed or stopped, not while an earlier action is still under
    way) and takes ``agent_counter`` ticks; the robot's cell or heading
    changes on the last. A delayed or stopped robot pauses, its action's
    progress kept, and goes on when it can: so a robot may be part way
    through an action when a step ends, and it then goes on with it
    whatever it is told next. Drives advance tick by tick as
    ``fleet.envs.dynamics.resolve_ticks`` allows; a refused drive waits and
    tries again next tick, and one that has not begun when the step ends
    is dropped. A drive refused for a reason other than a delayed or
    stopped robot in the way (one that would have been refused with
    nobody paused) is a collision. Goals are checked after every tick.
    """
    k_ticks, f, max_ticks = world.agent_counter, world.faults, world.rules.max_ticks
    n_live = len(live)
    s.started[live] = False
    cmd = act[live]
    done = np.full((k_ticks, world.n_robots), TURN_WAIT, dtype=np.int8)
    asked = done.copy()
    collided = np.zeros(n_live, dtype=bool)
    terminated = np.zeros(n_live, dtype=bool)
    reward = np.full(n_live, STEP_REWARD)
    s.t += 1
    world.work(live, held, terminated)
    events: list[tuple[str, int, int]] = []
    ran = 0
    for k in range(k_ticks):
        if max_ticks is not None and s.ticks >= max_ticks:
            break
        s.ticks += 1
        ran += 1
        collided |= _tick(world, s, live, cmd, terminated, done[k], asked[k])
        world.tick_tasks(s.ticks)
        arrived = (s.pos[live] == s.goal[live]) & ~terminated & (s.busy[live] == 0)
        world.arrive(live, arrived, np.zeros(n_live, dtype=bool), reward, terminated)
        if f is not None:  # the faults of the next tick
            events += f.advance(s.ticks + 1, live[~terminated])
    waiting = (s.doing[live] >= 0) & (s.count[live] == 0)  # never began: dropped
    s.doing[live[waiting]] = -1
    s.tick_actions, s.tick_commands = done[:ran], asked[:ran]
    s.collided[:] = False
    s.collided[live] = collided
    reward[collided] += world.rules.collision_reward
    if f is not None:
        world.fault_events = events
    return reward, terminated, collided


def _tick(world: World, s: RobotState, live: np.ndarray, cmd: np.ndarray, terminated: np.ndarray,
          done: np.ndarray, asked: np.ndarray) -> np.ndarray:
    """One execution tick: commands begin, drives and turns advance, the ones
    completed move or turn their robots. Writes what each robot did and tried
    into ``done`` and ``asked`` (``(n,)`` this tick's rows); returns which live
    robots' drives were refused on a collision."""
    w, k_ticks, f = world.warehouse, world.agent_counter, world.faults
    cnt, doing, started = s.count, s.doing, s.started
    frozen = f.frozen[live] if f is not None else np.zeros(len(live), dtype=bool)
    begin = (doing[live] < 0) & ~started[live] & (cmd != TURN_WAIT) & ~frozen & ~terminated
    doing[live[begin]] = cmd[begin]
    started[live[begin]] = True
    d = doing[live]
    fw = d == FORWARD
    pos, head, c = s.pos[live], s.heading[live], cnt[live]
    closed = f.closed if f is not None and f.closed.any() else None
    go = resolve_ticks(w, pos, head, c, fw, k_ticks, fw & ~frozen, closed)
    would = resolve_ticks(w, pos, head, c, fw, k_ticks, fw, closed) if frozen.any() else go
    into = w.neighbors[pos, head]
    open_ = (into != w.shelf) & (into != pos)
    if closed is not None:
        open_ &= ~closed[np.minimum(into, w.n_cells - 1)]
    turning = ((d == CLOCKWISE) | (d == COUNTER)) & ~frozen
    adv = go | turning
    cnt[live[adv]] += 1
    done[live[adv]] = d[adv]
    tried = (d >= 0) & ~frozen & ~(fw & ~go & would)  # what it tried: held back by a fault, a wait
    asked[live[tried]] = d[tried]
    end = adv & (cnt[live] >= k_ticks)
    moved = end & fw
    s.pos[live[moved]] = into[moved]
    s.rc[live[moved]] = w.cells[into[moved]]
    turned = end & turning
    s.heading[live[turned]] = (head[turned] + np.where(d[turned] == CLOCKWISE, 1, 3)) % 4
    cnt[live[end]] = 0
    doing[live[end]] = -1
    return fw & ~frozen & ~would & open_
