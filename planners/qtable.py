"""The shared Q-table: ``Q[goal, cell, action]`` over one warehouse, its greedy routes and its file.

One table serves the whole fleet, with a goal axis so that the same table
routes any robot to any of its goals; routes follow the greedy action.
``fleet.planners.qlearning.train`` learns it. Its greedy route lengths come
from pointer doubling over the greedy successors (``greedy_steps``), and
``QTable.is_optimal`` certifies them without a BFS: if ``L(goal) = 0`` and
``L(s) <= 1 + L(n)`` for every neighbour ``n`` of every other cell ``s``
(the Bellman equation of shortest paths), then ``L`` is the true distance,
so every greedy route is shortest (``certify``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from fleet.envs.dynamics import move
from fleet.envs.errors import FleetError
from fleet.envs.maps import Cell, Warehouse

__all__ = ["Hyperparameters", "QTable", "QTableError", "RouteError", "argmax4", "certify", "goal_ids_of",
           "greedy_steps", "read_table_file", "steps_of", "transitions"]


class RouteError(FleetError):
    """A greedy route that loops or drives into a shelf."""


class QTableError(FleetError):
    """A Q-table file that cannot be loaded, or belongs to another map."""


@dataclass(frozen=True)
class Hyperparameters:
    """What a table was trained with (stored in its ``.npz``)."""

    mode: str = "tutorial"
    learning_rate: float = 0.9
    discount: float = 0.9
    epsilon: float = 0.9
    episodes: int = 1000
    sweeps: int = 0
    walkers: int = 64
    dtype: str = "float64"
    until_optimal: bool = False
    seed: int = 0


# ------------------------------------------------------------ greedy routes
def greedy_steps(successor: np.ndarray, goal_ids: np.ndarray, shelf: int, horizon: int | None = None) -> np.ndarray:
    """Steps from each cell to its goal following ``successor`` (``(G, S)``
    next cell per goal and cell; ``shelf`` for a crash), ``-1`` where the walk
    crashes, loops, or takes more than ``horizon`` steps (default: no limit
    but the number of cells). Pointer doubling: O(G S log horizon)."""
    g, s = successor.shape
    width = s + 1
    offset = (np.arange(g, dtype=np.intp) * width)[:, None]
    jump = np.empty((g, width), dtype=np.intp)
    jump[:, :s] = successor
    jump[:, s] = s  # a crash is absorbing
    jump[np.arange(g), goal_ids] = goal_ids  # so is the goal
    jump += offset  # flat indices into (G, S + 1)
    count = np.ones((g, width), dtype=np.int32)
    count[:, s] = 0
    count[np.arange(g), goal_ids] = 0
    limit = s if horizon is None else min(s, horizon)
    for _ in range(max(1, math.ceil(math.log2(limit + 1)))):
        count += count.ravel()[jump]
        jump = jump.ravel()[jump]
    arrived = jump == (goal_ids[:, None] + offset)
    return np.where(arrived & (count <= limit), count, -1)[:, :s]


def transitions(w: Warehouse) -> np.ndarray:
    """``(n_cells, 4)`` the cell each (cell, action) leads to, from the world's
    step function (``fleet.envs.dynamics.move``; ``w.shelf`` for a move into a shelf)."""
    n = w.n_cells
    nxt, _ = move(w, np.repeat(np.arange(n), 4), np.tile(np.arange(4), n))
    return nxt.reshape(n, 4)


def steps_of(w: Warehouse, goal_ids: np.ndarray, actions: np.ndarray, horizon: int | None = None) -> np.ndarray:
    """Greedy route lengths from ``(G, S)`` greedy actions."""
    succ = w.neighbors[np.arange(w.n_cells)[None, :], actions]
    return greedy_steps(succ, goal_ids, w.shelf, horizon)


def certify(steps: np.ndarray, neighbors: np.ndarray, shelf: int) -> bool:
    """True when the greedy route lengths satisfy the Bellman equation of
    shortest paths everywhere, hence equal the BFS distances."""
    if (steps < 0).any():
        return False
    big = np.iinfo(np.int32).max // 2
    padded = np.concatenate([steps, np.full((steps.shape[0], 1), big, dtype=steps.dtype)], axis=1)
    around = padded[:, neighbors]  # (G, S, 4); shelves read as far away
    return bool((around >= (steps - 1)[:, :, None]).all())


# ------------------------------------------------------------------- table
class QTable:
    """A trained table ``q[goal, cell, action]`` over one warehouse.

    Attributes:
        warehouse: the map it was trained on.
        goal_ids: ``(G,)`` cell ids of the goals, in table order.
        q: ``(G, n_cells, 4)`` array of action values (cell ids as in the map).
        hyper: the ``Hyperparameters`` it was trained with.
        stats: what training did: ``episodes``, ``sweeps``, ``steps``,
            ``seconds``, ``optimal`` (the BFS-free certificate).
    """

    def __init__(
        self,
        warehouse: Warehouse,
        goal_ids: Sequence[int],
        q: np.ndarray,
        hyper: Hyperparameters,
        stats: dict | None = None,
    ) -> None:
        self.warehouse = warehouse
        self.goal_ids = np.asarray(goal_ids, dtype=np.int32)
        self.q = q
        self.hyper = hyper
        self.stats = dict(stats or {})
        self._steps: np.ndarray | None = None
        self._cost: np.ndarray | None = None
        self._goal_index = {int(g): i for i, g in enumerate(self.goal_ids)}

    def __repr__(self) -> str:
        return (
            f"QTable(map={self.warehouse.name!r}, goals={len(self.goal_ids)}, "
            f"mode={self.hyper.mode!r}, discount={self.hyper.discount}, dtype={self.q.dtype.name})"
        )

    @property
    def goals(self) -> tuple[Cell, ...]:
        return self.warehouse.cells_of(self.goal_ids)

    def goal_index(self, goal: Cell) -> int:
        """Row of the table that leads to ``goal``."""
        gid = self.warehouse.cell_id(goal, what="goal")
        if gid not in self._goal_index:
            raise RouteError(
                f"goal {tuple(goal)} is not one of this table's {len(self.goal_ids)} goals "
                "(train with it as a goal, e.g. --goal R,C or --goals endpoints)"
            )
        return self._goal_index[gid]

    def greedy_actions(self) -> np.ndarray:
        """``(G, n_cells)`` greedy action of every cell for every goal (the first
        maximum, as ``np.argmax``)."""
        return argmax4([self.q[:, :, a] for a in range(4)])

    @property
    def steps(self) -> np.ndarray:
        """``(G, n_cells)`` int32 cost-to-go: steps taken by the greedy route from
        each cell to each goal, ``-1`` where it would crash or loop. This is the
        table's own cost-to-go (the scheduler's heuristic)."""
        if self._steps is None:
            self._steps = steps_of(self.warehouse, self.goal_ids, self.greedy_actions())
            self._steps.setflags(write=False)
        return self._steps

    def rows(self, goal_ids: Sequence[int] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cost-to-go rows for the planners: ``(pool, rows)``, ``pool`` a 2-D
        integer array and ``pool[rows[k], c]`` the steps of the greedy route
        from cell ``c`` to goal ``goal_ids[k]``, ``np.iinfo(pool.dtype).max``
        where it crashes or loops (the contract ``fleet.planners.routes.RouteTable``
        keeps too). A ``RouteError`` for a goal that is not in the table."""
        if self._cost is None:
            big = np.iinfo(np.int32).max
            self._cost = np.where(self.steps < 0, big, self.steps).astype(np.int32)
            self._cost.setflags(write=False)
        out = np.empty(len(goal_ids), dtype=np.int32)
        for k, g in enumerate(np.asarray(goal_ids, dtype=np.int64).tolist()):
            i = self._goal_index.get(int(g))
            if i is None:
                self.goal_index(self.warehouse.cell(int(g)))  # raises, naming the goal
            out[k] = i
        return self._cost, out

    def next_cells(self, goal_id: int) -> np.ndarray:
        """``(n_cells,)`` the cell each greedy action leads to, on the way to
        ``goal_id`` (``shelf`` where it would crash)."""
        i = self.goal_index(self.warehouse.cell(int(goal_id)))
        act = argmax4([self.q[i, :, a] for a in range(4)])
        return self.warehouse.neighbors[np.arange(self.warehouse.n_cells), act]

    def learn(self, goal_ids: Sequence[int] | np.ndarray | None = None) -> None:
        """Nothing to do: a dense table learned every goal up front (``rows``
        names any goal it does not hold)."""

    def is_optimal(self) -> bool:
        """True when every greedy route is shortest (BFS-free certificate)."""
        return certify(self.steps, self.warehouse.neighbors, self.warehouse.shelf)

    def nearest_goal(self, cell: Cell) -> Cell:
        """The goal whose greedy route from ``cell`` is shortest (ties: table order)."""
        cid = self.warehouse.cell_id(cell, what="start")
        col = self.steps[:, cid].astype(np.int64)
        if (col < 0).all():
            self.route_to(cell, self.goals[0])  # raises with the place it fails
        col = np.where(col < 0, np.iinfo(np.int64).max, col)
        return self.warehouse.cell(int(self.goal_ids[int(np.argmin(col))]))

    def cost_to_go(self, cell: Cell, goal: Cell | None = None) -> int:
        """Steps of the greedy route from ``cell`` to ``goal`` (default: the nearest)."""
        goal = self.nearest_goal(cell) if goal is None else goal
        cid = self.warehouse.cell_id(cell, what="start")
        n = int(self.steps[self.goal_index(goal), cid])
        if n < 0:
            self.route_to(cell, goal)  # raises with the place it fails
        return n

    def route_to(self, cell: Cell, goal: Cell | None = None) -> list[Cell]:
        """The greedy route from ``cell`` to ``goal`` (default: the nearest goal by
        the table's cost-to-go), both ends included.

        Raises:
            RouteError: where the route would drive into a shelf or loop.
        """
        w = self.warehouse
        cur = w.cell_id(cell, what="start")
        if goal is None:
            goal = self.nearest_goal(cell)
        gi = self.goal_index(goal)
        target = int(self.goal_ids[gi])
        qg = self.q[gi]
        path = [cur]
        seen = {cur}
        while cur != target:
            a = int(qg[cur].argmax())
            nxt = int(w.neighbors[cur, a])
            if nxt == w.shelf:
                r, c = w.cell(cur)
                dr, dc = (-1, 0, 1, 0)[a], (0, 1, 0, -1)[a]
                raise RouteError(
                    f"the table's route from {tuple(cell)} to {tuple(goal)} drives into the shelf at "
                    f"({r + dr}, {c + dc}) from {w.cell(cur)} after {len(path) - 1} step(s) "
                    "(train longer, e.g. with --until-optimal)"
                )
            if nxt in seen:
                raise RouteError(
                    f"the table's route from {tuple(cell)} to {tuple(goal)} loops back to {w.cell(nxt)} "
                    f"after {len(path)} step(s) (train longer, e.g. with --until-optimal)"
                )
            seen.add(nxt)
            path.append(nxt)
            cur = nxt
        return [w.cell(i) for i in path]

    def route_from(self, goal: Cell, cell: Cell) -> list[Cell]:
        """The trip out: the reversed route from ``cell`` to ``goal``, as the
        tutorial reverses its shortest path to leave the packaging area."""
        return self.route_to(cell, goal)[::-1]

    # -------------------------------------------------------------- files
    def save(self, path: str | Path) -> None:
        """Save as ``.npz`` with the map's content hash and the hyperparameters,
        to exactly ``path`` (numpy would add ``.npz`` to a name without it)."""
        w = self.warehouse
        with open(path, "wb") as fp:
            np.savez_compressed(
                fp,
                q=self.q,
                goals=w.cells[self.goal_ids],
                map_hash=np.array(w.content_hash),
                map_name=np.array(w.name),
                shape=np.array(w.shape),
                hyper=np.array(json.dumps(asdict(self.hyper))),
                stats=np.array(json.dumps(self.stats)),
            )

    @classmethod
    def load(cls, path: str | Path, warehouse: Warehouse) -> QTable:
        """Load a table saved by ``save``; a ``QTableError`` if it was trained
        on another map or is not a table file."""
        return cls._from_data(read_table_file(path), warehouse, path)

    @classmethod
    def _from_data(cls, data: dict[str, np.ndarray], warehouse: Warehouse, path: str | Path) -> QTable:
        """The table of a file's arrays (``read_table_file``), checked against ``warehouse``."""
        missing = {"q", "goals", "map_hash", "hyper"} - data.keys()
        if missing:
            raise QTableError(f"{path}: not a Q-table file (missing {', '.join(sorted(missing))})")
        if str(data["map_hash"]) != warehouse.content_hash:
            raise QTableError(
                f"{path}: the table was trained on another map ({data.get('map_name', '?')!s}, "
                f"hash {str(data['map_hash'])[:12]}), not on {warehouse.name} "
                f"(hash {warehouse.content_hash[:12]}); retrain it with fleet train"
            )
        goals, q = data["goals"], data["q"]
        if goals.ndim != 2 or goals.shape[1:] != (2,) or not np.issubdtype(goals.dtype, np.integer):
            raise QTableError(f"{path}: its goals have shape {goals.shape} ({goals.dtype}), expected (G, 2) integers")
        if q.shape != (len(goals), warehouse.n_cells, 4) or not np.issubdtype(q.dtype, np.floating):
            raise QTableError(f"{path}: its q array has shape {q.shape} ({q.dtype}), expected "
                              f"({len(goals)}, {warehouse.n_cells}, 4) floats for {len(goals)} goals on "
                              f"{warehouse.name}")
        goal_ids = [warehouse.cell_id(tuple(int(v) for v in g), what=f"{path}: table goal") for g in goals]
        try:
            hyper = Hyperparameters(**json.loads(str(data["hyper"])))
            stats = json.loads(str(data["stats"])) if "stats" in data else {}
        except (TypeError, ValueError) as exc:
            raise QTableError(f"{path}: its settings cannot be read ({exc})") from None
        return cls(warehouse, goal_ids, q, hyper, stats)


def read_table_file(path: str | Path) -> dict[str, np.ndarray]:
    """Every array of a table file saved by ``fleet train``; a ``QTableError``
    naming the file for one that is missing, a folder, empty, cut short or
    damaged (numpy's and zipfile's own errors never reach the user)."""
    p = Path(path)
    if p.is_dir():
        raise QTableError(f"{path}: a folder, not a table file")
    try:
        with open(p, "rb") as fp:
            head = fp.read(4)
        if head == b"":
            raise QTableError(f"{path}: not a readable table file (an empty file); save it again with fleet train")
        if head != b"PK\x03\x04":  # every .npz is a zip file
            raise QTableError(f"{path}: not a Q-table file (not the .npz archive that fleet train saves)")
        f = np.load(p, allow_pickle=False)
        if not hasattr(f, "files"):
            raise QTableError(f"{path}: not a table file (one bare array, not the .npz that fleet train saves)")
        with f:
            return {k: f[k] for k in f.files}
    except QTableError:
        raise
    except FileNotFoundError:
        raise QTableError(f"{path}: no such table file") from None
    except PermissionError:
        raise QTableError(f"{path}: cannot read the table file (permission denied)") from None
    except Exception as exc:  # EOFError, BadZipFile, zlib.error, ValueError ...: a damaged file
        why = str(exc) or type(exc).__name__
        size = p.stat().st_size if p.exists() else 0
        kind = "an empty file" if size == 0 else f"damaged or cut short: {type(exc).__name__}: {why}"
        raise QTableError(f"{path}: not a readable table file ({kind}); save it again with fleet train") from None


def argmax4(planes: Sequence[np.ndarray]) -> np.ndarray:
    """``np.argmax`` over four action planes (first maximum wins), without a
    slow reduction over a length-4 axis."""
    best = planes[0].copy()
    arg = np.zeros(best.shape, dtype=np.int64)
    for a in (1, 2, 3):
        better = planes[a] > best
        np.copyto(best, planes[a], where=better)
        arg[better] = a
    return arg


def goal_ids_of(warehouse: Warehouse, goals: str | Sequence[Cell] | None) -> np.ndarray:
    """Goal cell ids from ``None`` or ``"stations"`` (the packaging stations),
    ``"endpoints"`` (every pick endpoint) or a list of ``(row, col)`` cells."""
    if goals is None or goals == "stations":
        ids = warehouse.require_stations()
    elif goals == "endpoints":
        ids = warehouse.endpoint_ids
        if ids.size == 0:
            raise FleetError(f"{warehouse.name}: the map has no pick endpoints to use as goals")
    elif isinstance(goals, str):
        raise FleetError(f"goals must be 'stations', 'endpoints' or a list of cells, got {goals!r}")
    else:
        ids = np.array([warehouse.cell_id(g, what="goal") for g in goals], dtype=np.int32)
        if ids.size == 0:
            raise FleetError("no goals given")
        if len(np.unique(ids)) != len(ids):
            raise FleetError("the same goal is listed twice")
    return np.asarray(ids, dtype=np.int32)
