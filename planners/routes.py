"""Learned routes on demand: the shared Q-table, one goal's slice at a time.

One table serves the whole fleet, as in ``fleet.planners.qlearning``, but a goal's
slice is learned the first time a robot is sent there, kept compactly, and
evicted least-recently-used under a memory cap. This is what lets fleet run
warehouses with tens of thousands of pick locations: the dense
``Q[goal, cell, action]`` table grows as goals x cells (3.5 GiB of float32
for the 10,356 endpoints of ``warehouse-20-40-10-2-1``), while a fleet only
ever needs the goals its robots are heading for.

The learning is Q-learning on the world's own transitions
(``fleet.planners.qtable.transitions``, from ``fleet.envs.dynamics.move``), in the
undiscounted step-cost form that ``fleet.planners.congestion`` learns by: every
step earns -1, the goal is terminal and worth 0, a move into a shelf is never
worth taking. Undiscounted values stay exact integers at any route length,
so no discount or float precision limits the map's size (the tutorial's
discounted rewards cannot tell the best action from the second best past a
few hundred steps; see ``fleet.planners.qlearning``).

The updates are ordered by prioritised sweeping (Moore and Atkeson 1993): a
state is backed up when the value of a state it leads to has changed, the
largest change first. The values start pessimistic ("no route known"), so the
first change at a state one step closer to the goal is always the largest
one queued, and the priority queue reduces to a first-in first-out queue (a
bucket queue with one bucket per route length). With a learning rate of 1
every temporal-difference update

    ``Q(s, a) <- r + max_b Q(s', b)``, with ``s'`` the cell action ``a`` leads to,

then lands on its final value at once, and each (cell, action) transition is
backed up once: one goal costs about one pass over the map's transitions,
not one pass per step of the longest route as synchronous sweeps do.

Compact storage. For deterministic moves ``Q(s, a) = -1 + V(s')``, so a goal's
slice is kept as the route length ``-V`` of every cell, one ``uint16`` per
cell (``uint32`` on maps of 65,535 cells or more), and ``Q`` is recovered from
it exactly (``q``). The lengths kept are those of the greedy routes, checked
by the BFS-free certificate of ``fleet.planners.qlearning``: following the greedy
actions gives each cell's route length ``L``; if ``L(goal) = 0`` and
``L(s) <= 1 + L(n)`` for every cell ``n`` with a route that a cell ``s`` with
a route can move to, and no cell without a route can move to a cell with one,
then ``L`` is the true distance and every other cell truly cannot reach the
goal. Cells in another part of the map (a closed-off pocket), or cut off by
closed cells (``set_closed``: moves into them are waits, so moves become
one-way), hold ``unreachable``. BFS is never used here; the tests check every learned
route against networkx.

>>> from fleet.envs.maps import load_map
>>> routes = RouteTable(load_map("seed"))
>>> routes.route_to((3, 9), (0, 5))
[(3, 9), (2, 9), (1, 9), (1, 8), (1, 7), (1, 6), (1, 5), (0, 5)]
>>> pool, rows = routes.rows([routes.warehouse.cell_id((0, 5))])
>>> int(pool[rows[0], routes.warehouse.cell_id((3, 9))])
7
"""

from __future__ import annotations

import json
import re
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from fleet.envs.dynamics import HEADINGS
from fleet.envs.errors import FleetError
from fleet.envs.maps import Cell, Warehouse
from fleet.planners.qtable import QTable, QTableError, RouteError, read_table_file, transitions
from fleet.planners.sweeping import greedy_next, learn_batch, predecessors, sweep, turn_transitions

__all__ = ["DEFAULT_MEMORY", "RouteMemoryError", "RouteTable", "load_table", "parse_memory", "turn_transitions"]

#: Default memory cap of a route table, bytes: about 13,900 goals of the
#: 38,586-cell LoRR ``warehouse_large``, or 23,700 of ``warehouse-20-40-10-2-1``.
DEFAULT_MEMORY = 1 << 30
#: the default cap for turning robots (``motion="turn"``): a goal's routes over
#: (cell, heading) take four times a grid goal's, and 8,000 LoRR robots ask
#: for about 4,000 goals at once (1.2 GiB of them)
TURN_MEMORY = 2 << 30
_BATCH = 64  # goals learned per compiled call (amortises the call's overhead)


class RouteMemoryError(FleetError):
    """More goals needed at once than the route memory cap holds."""


def parse_memory(text: str | int) -> int:
    """A memory size in bytes from ``"512M"``, ``"2G"``, ``"1.5GB"``, ``"800000"``.

    >>> parse_memory("512M"), parse_memory("2G"), parse_memory(4096)
    (536870912, 2147483648, 4096)
    """
    if isinstance(text, (int, np.integer)) and not isinstance(text, bool):
        value = int(text)
    else:
        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*([kKmMgGtT]?)(i?[bB])?\s*", str(text))
        if m is None:
            raise FleetError(f"--route-memory: expected a size such as 512M or 2G, got {text!r}")
        scale = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}[m.group(2).lower()]
        value = int(float(m.group(1)) * scale)
    if value <= 0:
        raise FleetError(f"--route-memory must be positive, got {text!r}")
    return value


# --------------------------------------------------------------- table
class RouteTable:
    """The fleet's shared route table, learned a goal at a time.

    Args:
        warehouse: the map.
        memory: cap on the memory the learned slices take, bytes (an int or
            ``"512M"``, ``"2G"``; default ``DEFAULT_MEMORY``, 1 GiB). When a
            new goal does not fit, the least recently used goal is evicted
            (and learned again if it is needed again).
        goals: the goal cells declared for this table (``fleet train`` learns
            them ahead; ``goals`` lists them); any passable cell can still be
            asked for.
        motion: ``grid`` (the default: states are cells, actions the four
            moves) or ``turn`` (the League of Robot Runners' model, as
            ``fleet.envs.dynamics.turn_move``: states are ``cell * 4 + heading``,
            actions forward, clockwise, counter-clockwise, and a goal cell is
            reached under any heading). Slices, rows and costs are then per
            state, ``4 * n_cells`` of them.

    Attributes:
        warehouse: the map.
        dtype: the storage type of route lengths (``uint16``, or ``uint32`` on
            maps of 65,535 cells or more).
        unreachable: the length stored for a cell with no route to the goal.
        stats: ``learned`` (slices learned), ``evicted``, ``hits`` (slices
            asked for and already held), ``seconds`` (learning time),
            ``optimal`` (always True: a slice that fails the certificate is
            never kept, it raises ``RouteError``).
    """

    def __init__(self, warehouse: Warehouse, memory: int | str = DEFAULT_MEMORY,
                 goals: Sequence[Cell] | np.ndarray | None = None, motion: str = "grid") -> None:
        self.warehouse = w = warehouse
        self.memory = parse_memory(memory)
        if motion not in ("grid", "turn"):
            raise FleetError(f"motion must be 'grid' or 'turn', got {motion!r}")
        self.motion = motion
        self.group = 4 if motion == "turn" else 1  # states per cell
        n = self.n_states = w.n_cells * self.group
        if w.n_cells < 2:
            raise FleetError(f"{w.name}: a map needs at least two passable cells to learn routes")
        # uint16 while no route can be 65,535 steps long: a grid route has fewer
        # steps than the map has cells; a turn-model one at most about twice
        # that, and far fewer on real maps (checked as each slice is learned)
        self.dtype = np.dtype(np.uint16 if w.n_cells < 65535 else np.uint32)
        self.unreachable = int(np.iinfo(self.dtype).max)
        self.row_bytes = n * self.dtype.itemsize
        self.max_slots = self.memory // self.row_bytes
        if self.max_slots < 1:
            raise RouteMemoryError(
                f"--route-memory {self.memory} bytes cannot hold one goal's routes on {w.name} "
                f"({self.row_bytes} bytes); raise it"
            )
        self._open_nxt = np.ascontiguousarray(transitions(w) if motion == "grid" else turn_transitions(w),
                                              dtype=np.int32)
        self._nxt = self._open_nxt
        self._indptr, self._pred = predecessors(self._nxt)
        self.closed = np.zeros(0, dtype=np.int64)  # cell ids nobody may enter now (set_closed)
        # The whole cap at once: np.empty only reserves address space, pages are
        # committed as slices are written, so resident memory still grows with
        # the goals held, and no step ever copies the pool to grow it (doubling
        # hundreds of megabytes stalls a step of a large fleet).
        try:
            self._pool = np.empty((self.max_slots, n), dtype=self.dtype)
        except MemoryError:  # an address-space limit below the cap: grow as needed
            self._pool = np.empty((min(self.max_slots, 16), n), dtype=self.dtype)
        self._lru: OrderedDict[int, int] = OrderedDict()  # goal id -> slot, least recently used first
        self._slot_of = np.full(w.n_cells, -1, dtype=np.int64)  # the same, as an array (-1: not held)
        self._free: list[int] = []  # slots given back (evicted, dropped)
        self._fresh = 0  # slots from here on were never used
        self._declared = None if goals is None else self._ids(goals)
        # "optimal": every slice held passed the certificate (one that fails raises instead).
        self.stats = {"learned": 0, "evicted": 0, "hits": 0, "seconds": 0.0, "optimal": True}

    def __repr__(self) -> str:
        return (f"RouteTable(map={self.warehouse.name!r}, held={len(self._lru)}, max_goals={self.max_slots}, "
                f"learned={self.stats['learned']}, evicted={self.stats['evicted']})")

    def _ids(self, goals) -> np.ndarray:
        w = self.warehouse
        if isinstance(goals, np.ndarray) and goals.ndim == 1:
            ids = goals.astype(np.int32)
            if ids.size and (ids.min() < 0 or ids.max() >= w.n_cells):
                raise FleetError(f"goal id {int(ids[(ids < 0) | (ids >= w.n_cells)][0])} is not a cell of {w.name}")
            return ids
        return np.array([w.cell_id(tuple(g), what="goal") for g in goals], dtype=np.int32)

    # ------------------------------------------------------------ closures
    def set_closed(self, cell_ids: Sequence[int] | np.ndarray) -> bool:
        """Close these cells (and open every other): a move into a closed cell
        is a wait, as in the world (``fleet.envs.faults``). Every slice held is
        dropped and learned again, on the new transitions, when next asked
        for; a cell cut off from a goal by the closures holds
        ``unreachable``. True if the closed cells changed."""
        ids = np.unique(np.asarray(cell_ids, dtype=np.int64))
        if ids.size and (ids[0] < 0 or ids[-1] >= self.warehouse.n_cells):
            raise FleetError(f"closed cell id {int(ids[0] if ids[0] < 0 else ids[-1])} is not a passable cell")
        if np.array_equal(ids, self.closed):
            return False
        nxt = self._open_nxt.copy()
        if ids.size:  # a move from another cell into a closed one is a wait (turning inside it is not)
            here = np.broadcast_to(np.arange(nxt.shape[0], dtype=np.int32)[:, None], nxt.shape)
            into = nxt // self.group
            shut = np.isin(into, ids) & (into != here // self.group)
            nxt[shut] = here[shut]
        self._nxt = nxt
        self._indptr, self._pred = predecessors(nxt)
        self.closed = ids
        self._free.extend(self._lru.values())
        self.stats["dropped"] = self.stats.get("dropped", 0) + len(self._lru)
        self._lru.clear()
        self._slot_of[:] = -1
        return True

    # ------------------------------------------------------------ learning
    @property
    def goal_ids(self) -> np.ndarray:
        """The declared goals, or else the goals held now (least recent first)."""
        if self._declared is not None:
            return self._declared
        return np.fromiter(self._lru, dtype=np.int32, count=len(self._lru))

    @property
    def goals(self) -> tuple[Cell, ...]:
        return self.warehouse.cells_of(self.goal_ids)

    @property
    def held(self) -> int:
        """Goals whose slices are held now."""
        return len(self._lru)

    @property
    def nbytes(self) -> int:
        """Bytes of the slices held now."""
        return len(self._lru) * self.row_bytes

    def _slot(self, keep: set[int]) -> int:
        """A free slot: a new one while the cap allows, else the least recently
        used goal's (never one of ``keep``)."""
        if not self._free:
            have = self._pool.shape[0]
            if self._fresh < have:
                self._fresh += 1
                return self._fresh - 1
            if have < self.max_slots:
                grown = np.empty((min(self.max_slots, 2 * have), self._pool.shape[1]), dtype=self.dtype)
                grown[:have] = self._pool
                self._pool = grown
                self._fresh += 1
                return self._fresh - 1
            else:
                for goal in self._lru:
                    if goal not in keep:
                        break
                else:  # pragma: no cover - rows() checks the batch fits first
                    raise RouteMemoryError("every held goal is in use")
                self._free.append(self._lru.pop(goal))
                self._slot_of[goal] = -1
                self.stats["evicted"] += 1
        return self._free.pop()

    def _learn(self, goal_ids: Sequence[int], keep: set[int], progress: Callable[[int, int], None] | None = None,
               total: int = 0, done: int = 0) -> None:
        """Learn the slices of ``goal_ids`` (none of them held) into free slots."""
        t0 = time.perf_counter()
        big = self.unreachable
        for start in range(0, len(goal_ids), _BATCH):
            batch = np.asarray(goal_ids[start:start + _BATCH], dtype=np.int32)
            out = np.empty((len(batch), self.n_states), dtype=self.dtype)
            bad = learn_batch(self._nxt, self._indptr, self._pred, batch, out, big, self.group)
            if bad >= 0:  # pragma: no cover - exact sweeps always pass; the check is the guarantee
                raise RouteError(f"the learned routes to {self.warehouse.cell(int(batch[bad]))} fail the "
                                 "optimality certificate")
            if bad < -1:  # pragma: no cover - a turn-model route of 65,535 steps or more
                raise RouteError(f"a route to {self.warehouse.cell(int(batch[-2 - bad]))} is {big} steps or longer, "
                                 f"more than this table's {self.dtype} lengths hold")
            for k, g in enumerate(batch.tolist()):
                slot = self._slot(keep)
                self._pool[slot] = out[k]
                self._lru[g] = slot
                self._slot_of[g] = slot
            self.stats["learned"] += len(batch)
            if progress is not None:
                progress(done + start + len(batch), total)
        self.stats["seconds"] += time.perf_counter() - t0

    def rows(self, goal_ids: Sequence[int] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Route lengths for these goal ids, learning the ones not held:
        ``(pool, rows)``, ``pool[rows[k], c]`` the steps of the learned route
        from cell ``c`` to ``goal_ids[k]`` (``unreachable`` where there is none).

        The rows stay valid until the next call (which may evict or move
        them); call once per planning step for the goals in use.

        Raises:
            RouteMemoryError: the distinct goals do not fit in the memory cap.
        """
        ids = np.asarray(goal_ids, dtype=np.int64)
        if ids.size and (ids.min() < 0 or ids.max() >= self.warehouse.n_cells):
            bad = int(ids[(ids < 0) | (ids >= self.warehouse.n_cells)][0])
            raise FleetError(f"goal id {bad} is not a passable cell of {self.warehouse.name}")
        wanted = list(dict.fromkeys(ids.tolist()))
        if len(wanted) > self.max_slots:
            raise RouteMemoryError(
                f"routes to {len(wanted)} goals are needed at once, but the route memory "
                f"({self.memory / 2**20:.0f} MiB) holds {self.max_slots} on {self.warehouse.name} "
                f"({self.row_bytes / 1024:.0f} KiB each): raise --route-memory"
            )
        lru = self._lru
        missing = []
        for g in wanted:
            if g in lru:
                lru.move_to_end(g)
                self.stats["hits"] += 1
            else:
                missing.append(g)
        if missing:
            self._learn(missing, set(wanted))
        slots = np.fromiter((lru[g] for g in ids.tolist()), dtype=np.int32, count=ids.size)
        return self._pool, slots

    def held_slots(self, goal_ids: Sequence[int] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(pool, slots)`` as ``rows`` gives them, for the goals held now, and
        ``-1`` for the others: nothing is learned and no goal is moved up the
        recency order (a look, as the task assigner takes one each step)."""
        return self._pool, self._slot_of[np.asarray(goal_ids, dtype=np.int64)]

    def cost(self, goal_id: int) -> np.ndarray:
        """``(n_states,)`` route lengths to one goal id, from each cell (or, in
        the turn model, each ``cell * 4 + heading``); read-only, valid until
        the next call."""
        pool, rows = self.rows([goal_id])
        view = pool[rows[0]]
        view.setflags(write=False)
        return view

    def learn(self, goal_ids: Sequence[int] | np.ndarray | None = None,
              progress: Callable[[int, int], None] | None = None) -> None:
        """Learn these goal ids ahead of time (default: the declared goals),
        the ones beyond the cap evicting the least recently used."""
        ids = self.goal_ids if goal_ids is None else np.asarray(goal_ids, dtype=np.int64)
        todo = [g for g in dict.fromkeys(ids.tolist()) if g not in self._lru]
        self._learn(todo, set(), progress, total=len(todo))

    def is_optimal(self) -> bool:
        """True: every slice is learned until it passes the BFS-free certificate
        (``fleet.planners.qlearning``), so every greedy route is a shortest one."""
        return True

    def next_cells(self, goal_id: int) -> np.ndarray:
        """``(n_states,)`` the state (a cell in the grid model) each greedy
        action leads to on the way to ``goal_id`` (``warehouse.shelf``, or in
        the turn model ``n_states``, where there is no route)."""
        shelf = self.warehouse.shelf if self.group == 1 else self.n_states
        return greedy_next(self._nxt, self.cost(goal_id), self.unreachable, shelf)

    def q(self, goal_id: int) -> np.ndarray:
        """``(n_cells, 4)`` the slice's action values, recovered exactly:
        ``Q(s, a) = -1 - L(s')`` (0 at the goal itself, ``-inf`` into a shelf
        or towards no route)."""
        cost = self.cost(goal_id).astype(np.float64)
        cost[cost == self.unreachable] = np.inf
        cost = np.append(cost, np.inf)  # the shelf sentinel
        q = -1.0 - cost[self._nxt]
        q[goal_id * self.group:(goal_id + 1) * self.group] = 0.0
        return q

    # -------------------------------------------------------- routes by cell
    def _state(self, cell: Cell, heading: str | int | None) -> int:
        """The state of a robot on ``cell`` facing ``heading`` (the turn model; default east)."""
        cid = self.warehouse.cell_id(cell, what="start")
        if self.group == 1:
            return cid
        h = 1 if heading is None else heading
        if isinstance(h, str):
            if h not in HEADINGS:
                raise FleetError(f"heading must be one of {', '.join(HEADINGS)}, got {h!r}")
            h = HEADINGS.index(h)
        return cid * 4 + int(h) % 4

    def _pair(self, cell: Cell, goal: Cell, heading: str | int | None = None) -> tuple[int, int, np.ndarray]:
        w = self.warehouse
        cid, gid = self._state(cell, heading), w.cell_id(goal, what="goal")
        cost = self.cost(gid)
        if int(cost[cid]) == self.unreachable:
            raise RouteError(f"{tuple(cell)} cannot reach the goal {tuple(goal)}: they are in separate parts "
                             f"of {w.name}")
        return cid, gid, cost

    def cost_to_go(self, cell: Cell, goal: Cell, heading: str | int | None = None) -> int:
        """Steps of the learned route from ``cell`` (facing ``heading`` in the turn model) to ``goal``."""
        cid, _, cost = self._pair(cell, goal, heading)
        return int(cost[cid])

    def route_to(self, cell: Cell, goal: Cell | None = None, heading: str | int | None = None) -> list:
        """The learned route from ``cell`` to ``goal`` (default: the nearest
        declared goal), both ends included: cells, or in the turn model
        ``(row, col, heading)`` from ``heading`` (default ``E``)."""
        if goal is None:
            goal = self.nearest_goal(cell)
        cid, gid, cost = self._pair(cell, goal, heading)
        nxt = self.next_cells(gid)
        path = [cid]
        while cost[path[-1]] != 0:
            path.append(int(nxt[path[-1]]))
        if self.group == 1:
            return [self.warehouse.cell(i) for i in path]
        return [(*self.warehouse.cell(s // 4), HEADINGS[s % 4]) for s in path]

    def route_from(self, goal: Cell, cell: Cell) -> list[Cell]:
        """The trip out: the reversed route from ``cell`` to ``goal``."""
        return self.route_to(cell, goal)[::-1]

    def nearest_goal(self, cell: Cell) -> Cell:
        """The declared (or held) goal whose route from ``cell`` is shortest."""
        goals = self.goal_ids
        if goals.size == 0:
            raise RouteError("the route table has no goals yet: name one")
        cid = self.warehouse.cell_id(cell, what="start") * self.group
        best = None
        for k in range(0, len(goals), max(1, self.max_slots // 2)):
            chunk = goals[k:k + max(1, self.max_slots // 2)]
            pool, rows = self.rows(chunk)
            d = pool[rows, cid:cid + self.group].astype(np.int64).min(axis=1)  # any heading
            j = int(np.argmin(d))
            if best is None or d[j] < best[0]:
                best = (int(d[j]), int(chunk[j]))
        if best[0] == self.unreachable:
            raise RouteError(f"{tuple(cell)} cannot reach any of the table's goals")
        return self.warehouse.cell(best[1])

    # ---------------------------------------------------------------- files
    def save(self, path: str | Path) -> None:
        """Save the held slices (compact: route lengths) as ``.npz`` with the
        map's content hash; ``load_table`` reads it back."""
        w = self.warehouse
        goals = self.goal_ids
        pool, rows = self.rows(goals) if len(goals) <= self.max_slots else (None, None)
        if pool is None:
            raise RouteMemoryError(f"{len(goals)} goals do not fit in the route memory at once: raise --route-memory")
        with open(path, "wb") as fp:  # exactly ``path``: numpy would add ``.npz`` to a name without it
            np.savez_compressed(
                fp, kind=np.array("routes"), lengths=pool[rows], goals=w.cells[goals],
                map_hash=np.array(w.content_hash), map_name=np.array(w.name), stats=np.array(json.dumps(self.stats)),
                motion=np.array(self.motion),
            )

    @classmethod
    def _from_file(cls, data: dict, warehouse: Warehouse, path, memory) -> RouteTable:
        goals = [warehouse.cell_id(tuple(g), what="table goal") for g in data["goals"]]
        lengths = data["lengths"]
        motion = str(data["motion"]) if "motion" in data else "grid"
        states = warehouse.n_cells * (4 if motion == "turn" else 1)
        if lengths.shape != (len(goals), states):
            raise QTableError(f"{path}: the route lengths have shape {lengths.shape}, expected "
                              f"({len(goals)}, {states})")
        memory = max(parse_memory(memory), len(goals) * states * lengths.dtype.itemsize)
        table = cls(warehouse, memory=memory, goals=np.array(goals, dtype=np.int32), motion=motion)
        if lengths.dtype != table.dtype:
            raise QTableError(f"{path}: route lengths of type {lengths.dtype}, expected {table.dtype}")
        for k, g in enumerate(goals):
            slot = table._slot(set())
            table._pool[slot] = lengths[k]
            table._lru[g] = slot
            table._slot_of[g] = slot
        return table


def load_table(path: str | Path, warehouse: Warehouse, memory: int | str = DEFAULT_MEMORY) -> QTable | RouteTable:
    """A table saved by ``fleet train``: a dense ``QTable`` (tutorial, walkers
    and sweep modes) or a compact ``RouteTable``; a ``QTableError`` if it
    belongs to another map or is not a table file."""
    data = read_table_file(path)
    if "kind" not in data or str(data["kind"]) != "routes":
        return QTable._from_data(data, warehouse, path)
    missing = {"lengths", "goals", "map_hash"} - data.keys()
    if missing:
        raise QTableError(f"{path}: not a route table file (missing {', '.join(sorted(missing))})")
    if str(data["map_hash"]) != warehouse.content_hash:
        raise QTableError(f"{path}: the table was trained on another map ({data.get('map_name', '?')!s}), "
                          f"not on {warehouse.name}; retrain it with fleet train")
    return RouteTable._from_file(data, warehouse, path, memory)


#: The sweep under the name the command line looks for to say it is compiling (``fleet.cli``).
_sweep = sweep
