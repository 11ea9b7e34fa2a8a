"""The seed tutorial's tabular Q-learning, exact by default, fast and scalable on demand.

One table serves the whole fleet: ``Q[goal, cell, action]``, with a goal axis
so that the same table routes any robot to any of its goals (the packaging
stations by default; every pick endpoint for lifelong tasks). Routes follow the
greedy action; the trip out of a station is the reversed trip in, as in the
tutorial.

Three training modes, all temporal-difference updates on transitions produced
by the world's own step function (``fleet.envs.dynamics.move``):

``tutorial``
    The tutorial's algorithm exactly (the default): one walker, each episode
    from a uniformly random aisle cell, epsilon-greedy with ``epsilon`` the
    probability of the *greedy* action (the tutorial's convention), the update
    ``Q += lr * (r + gamma * max Q' - Q)``, episodes ending in a shelf (crash,
    -100) or at the goal (+100). With several goals each episode heads for one
    goal drawn at random and every goal's slice learns from each transition
    (all-goals updating, Kaelbling 1993).
``walkers``
    The same epsilon-greedy episodes for many walkers at once, vectorised.
``sweep``
    Synchronous Q-learning with a generative model: every (cell, action)
    transition is drawn once per pass and every goal's slice is updated from
    it. Information travels one cell per pass, so a map whose longest route is
    D steps needs about D passes.

``until_optimal`` stops training as soon as every greedy route is shortest.
The check needs no BFS: following the greedy actions gives each cell's route
length ``L``; if ``L(goal) = 0`` and ``L(s) <= 1 + L(n)`` for every
neighbour ``n`` of every other cell ``s`` (the Bellman equation of shortest
paths), then ``L`` is the true distance, so every greedy route is shortest.

Discount and precision. With discount ``g`` and the tutorial's rewards, a cell
``d`` steps from the goal is worth ``-1/(1-g) + (100 + 1/(1-g)) g**(d-1)``, and
the best action leads the second best by ``(100 (1-g) + 1) g**(d-1)``. With the
tutorial's 0.9 that lead falls below one float32 ulp of the value 156 steps
from the goal, and below one float64 ulp 347 steps out: past that, greedy
routes go wrong. ``discount="auto"`` and ``dtype="auto"`` pick the first of
0.9 in float32, 0.99 in float32, 0.9 in float64, 0.99 in float64 whose lead
stays at least 1000 ulps wide along the map's longest route (bounded from
flood fills out of the goals): 0.9 in float32 up to 89 steps, 0.99 in float32
up to 555, 0.99 in float64 up to 2555 (``auto_precision``). 0.99 is the
largest discount for which driving into a shelf (-100) never looks better
than a long route.

>>> from fleet.envs.maps import load_map
>>> table = train(load_map("seed"), until_optimal=True)
>>> table.route_to((3, 9))
[(3, 9), (2, 9), (1, 9), (1, 8), (1, 7), (1, 6), (1, 5), (0, 5)]
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from fleet.envs.dynamics import CRASH_REWARD, GOAL_REWARD, STEP_REWARD, move, reward
from fleet.envs.errors import FleetError
from fleet.envs.maps import Cell, Warehouse

__all__ = ["Hyperparameters", "QTable", "QTableError", "RouteError", "auto_precision", "goal_ids_of", "train"]

MODES = ("tutorial", "walkers", "sweep")  # the dense modes; "prioritised" is fleet.planners.routes
_MARGIN = 1e3  # how many float ulps the smallest action gap must span
_EXACT_BOUND_GOALS = 16  # up to this many goals, route bounds come from one flood fill each
_TUTORIAL_CHECK_EVERY = 25  # episodes between optimality checks in tutorial mode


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


ProgressFn = Callable[[int, int], None]


# ------------------------------------------------------------------ precision
def _action_gap(discount: float, d: int) -> float:
    """Value lead of the best action over the second best, d steps from the goal."""
    return (GOAL_REWARD * (1.0 - discount) + 1.0) * discount ** max(d - 1, 0)


def _value(discount: float, d: int) -> float:
    """Value of the best action d steps from the goal (tutorial rewards)."""
    k = 1.0 / (1.0 - discount)
    return -k + (GOAL_REWARD + k) * discount ** max(d - 1, 0)


def _resolves(discount: float, dtype: type, d: int) -> bool:
    """True when the action gap d steps out spans ``_MARGIN`` ulps of the value there."""
    ulp = float(np.spacing(dtype(abs(_value(discount, d)))))
    return _action_gap(discount, d) >= _MARGIN * ulp


def auto_precision(route_bound: int) -> tuple[float, str]:
    """Discount and float type that keep greedy routes shortest up to
    ``route_bound`` steps (see the module docstring).

    >>> auto_precision(18), auto_precision(200), auto_precision(1000)
    ((0.9, 'float32'), (0.99, 'float32'), (0.99, 'float64'))
    """
    safe = 1.0 + 1.0 / CRASH_REWARD  # 0.99: -1/(1-g) >= CRASH_REWARD
    # float32 first (half the memory and time of float64), the tutorial's 0.9 first.
    for dtype, discount in ((np.float32, 0.9), (np.float32, safe), (np.float64, 0.9), (np.float64, safe)):
        if _resolves(discount, dtype, route_bound):
            return discount, np.dtype(dtype).name
    raise FleetError(
        f"routes up to {route_bound} steps long are beyond what the tutorial's rewards can "
        "resolve with any discount; split the map or give an explicit --discount"
    )


def _route_bounds(warehouse: Warehouse, goal_ids: np.ndarray) -> tuple[int, int]:
    """(lower, upper) bounds on the longest shortest route to any goal, after
    checking that every cell can reach every goal (``MapError`` if not).

    One flood fill out of the goal ``g0`` nearest the goals' centre proves the
    map connected and gives ``ecc(g0) <= D <= ecc(g0) + max_g d(g0, g)`` (the
    triangle inequality); up to 16 goals, one flood fill each makes it exact.
    """
    centre = warehouse.cells[goal_ids].mean(axis=0)
    g0 = int(goal_ids[int(np.argmin(((warehouse.cells[goal_ids] - centre) ** 2).sum(axis=1)))])
    depth = warehouse.reach([g0])
    if (depth < 0).any():
        warehouse.validate_goals(goal_ids)  # raises, naming the cells cut off
    ecc = int(depth.max())
    if len(goal_ids) <= _EXACT_BOUND_GOALS:
        d = max([ecc] + [int(warehouse.reach([int(g)]).max()) for g in goal_ids if g != g0])
        return max(d, 1), max(d, 1)
    return max(ecc, 1), max(ecc + int(depth[goal_ids].max()), 1)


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


def _steps_of(w: Warehouse, goal_ids: np.ndarray, actions: np.ndarray, horizon: int | None = None) -> np.ndarray:
    """Greedy route lengths from ``(G, S)`` greedy actions."""
    succ = w.neighbors[np.arange(w.n_cells)[None, :], actions]
    return greedy_steps(succ, goal_ids, w.shelf, horizon)


def _certify(steps: np.ndarray, neighbors: np.ndarray, shelf: int) -> bool:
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
        return _argmax4([self.q[:, :, a] for a in range(4)])

    @property
    def steps(self) -> np.ndarray:
        """``(G, n_cells)`` int32 cost-to-go: steps taken by the greedy route from
        each cell to each goal, ``-1`` where it would crash or loop. This is the
        table's own cost-to-go (the scheduler's heuristic)."""
        if self._steps is None:
            self._steps = _steps_of(self.warehouse, self.goal_ids, self.greedy_actions())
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
        act = _argmax4([self.q[i, :, a] for a in range(4)])
        return self.warehouse.neighbors[np.arange(self.warehouse.n_cells), act]

    def learn(self, goal_ids: Sequence[int] | np.ndarray | None = None) -> None:
        """Nothing to do: a dense table learned every goal up front (``rows``
        names any goal it does not hold)."""

    def is_optimal(self) -> bool:
        """True when every greedy route is shortest (BFS-free certificate)."""
        return _certify(self.steps, self.warehouse.neighbors, self.warehouse.shelf)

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


# ----------------------------------------------------------------- training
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


class _Stream:
    """Seeded random numbers drawn in blocks (one numpy call per 4096 draws)."""

    def __init__(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._u: list[float] = []
        self._a: list[int] = []

    def uniform(self) -> float:
        if not self._u:
            self._u = self._rng.random(4096).tolist()
        return self._u.pop()

    def action(self) -> int:
        if not self._a:
            self._a = self._rng.integers(0, 4, 4096).tolist()
        return self._a.pop()

    def index(self, n: int) -> int:
        return min(int(self.uniform() * n), n - 1)


def _train_tutorial(
    w: Warehouse, goal_ids: np.ndarray, hp: Hyperparameters, max_steps: int, check: Callable, progress
) -> tuple[np.ndarray, dict]:
    """The tutorial's loop, in plain Python floats (float64, the tutorial's
    arithmetic, in its order of operations)."""
    n, shelf = w.n_cells, w.shelf
    goals = [int(g) for g in goal_ids]
    n_goals = len(goals)
    nxt = transitions(w).tolist()
    q = [[[0.0] * 4 for _ in range(n)] for _ in range(n_goals)]
    rnd = _Stream(hp.seed)
    lr, gamma, eps = hp.learning_rate, hp.discount, hp.epsilon
    step_r, goal_r, crash_r = STEP_REWARD, GOAL_REWARD, CRASH_REWARD
    episodes = steps = 0
    report = max(1, hp.episodes // 100)
    while episodes < hp.episodes:
        gi = rnd.index(n_goals) if n_goals > 1 else 0
        goal = goals[gi]
        s = rnd.index(n - 1)
        s += s >= goal  # a uniformly random non-terminal cell
        qg = q[gi]
        for _ in range(max_steps):
            qs = qg[s]
            if rnd.uniform() < eps:
                m = max(qs)
                a = qs.index(m)  # np.argmax: the first maximum
            else:
                a = rnd.action()
            s2 = nxt[s][a]
            steps += 1
            for h in range(n_goals):
                gh = goals[h]
                if s == gh:
                    continue  # terminal for that goal's slice: never updated
                qh = q[h]
                if s2 == gh:
                    r, future = goal_r, 0.0
                elif s2 == shelf:
                    r, future = crash_r, 0.0
                else:
                    r, future = step_r, max(qh[s2])
                old = qh[s][a]
                td = r + (gamma * future) - old
                qh[s][a] = old + (lr * td)
            if s2 == goal or s2 == shelf:
                break
            s = s2
        episodes += 1
        if progress and episodes % report == 0:
            progress(episodes, hp.episodes)
        if check is not None and episodes % _TUTORIAL_CHECK_EVERY == 0:
            if check(lambda: np.array(q, dtype=np.float64).argmax(axis=2)):
                break
    return np.array(q, dtype=np.float64), {"episodes": episodes, "steps": steps}


def _padded_terminal_index(w: Warehouse, goal_ids: np.ndarray) -> np.ndarray:
    """``(G, S + 1)`` per-goal next-cell index into a value table padded with a
    zero column at ``S``: terminal cells (the goal, a shelf) read 0."""
    g = len(goal_ids)
    idx = np.tile(np.arange(w.n_cells + 1, dtype=np.int32), (g, 1))
    idx[np.arange(g), goal_ids] = w.shelf
    return idx


def _train_walkers(
    w: Warehouse, goal_ids: np.ndarray, hp: Hyperparameters, max_steps: int, check: Callable, progress
) -> tuple[np.ndarray, dict]:
    """Epsilon-greedy episodes for ``hp.walkers`` walkers at once; every goal's
    slice learns from each transition (all-goals updating)."""
    n, shelf = w.n_cells, w.shelf
    g = len(goal_ids)
    dt = np.dtype(hp.dtype).type
    rng = np.random.default_rng(hp.seed)
    q = np.zeros((g, n + 1, 4), dtype=dt)  # row n: the shelf, always 0
    rtab = reward(w, np.arange(n + 1)[None, :], goal_ids[:, None]).astype(dt)  # (G, S+1)
    live = _padded_terminal_index(w, goal_ids) != shelf  # (G, S+1): non-terminal next cells
    live[:, shelf] = False
    rows = np.arange(g)[:, None]
    lr, gamma = dt(hp.learning_rate), dt(hp.discount)

    def fresh(k: int) -> tuple[np.ndarray, np.ndarray]:
        goal_idx = rng.integers(0, g, k)
        start = rng.integers(0, n - 1, k)
        start = start + (start >= goal_ids[goal_idx])
        return goal_idx, start

    goal_idx, pos = fresh(hp.walkers)
    age = np.zeros(hp.walkers, dtype=np.int64)
    episodes = steps = 0
    next_report = max(hp.walkers, min(hp.episodes // 100, 50 * hp.walkers))
    while episodes < hp.episodes:
        qs = q[goal_idx, pos]
        greedy = rng.random(hp.walkers) < hp.epsilon
        a = np.where(greedy, qs.argmax(axis=1), rng.integers(0, 4, hp.walkers))
        s2, _ = move(w, pos, a)
        future = q[:, s2, :].max(axis=2) * live[:, s2]  # (G, W)
        target = rtab[:, s2] + gamma * future
        old = q[rows, pos[None, :], a[None, :]]
        new = old + lr * (target - old)
        q[rows, pos[None, :], a[None, :]] = np.where(live[:, pos], new, old)
        steps += hp.walkers
        age += 1
        done = (s2 == shelf) | (s2 == goal_ids[goal_idx]) | (age >= max_steps)
        pos = s2
        k = int(done.sum())
        if k:
            goal_idx[done], pos[done] = fresh(k)
            age[done] = 0
            episodes += k
            if episodes >= next_report:
                next_report += max(hp.walkers, min(hp.episodes // 100, 50 * hp.walkers))
                if progress:
                    progress(min(episodes, hp.episodes), hp.episodes)
                if check is not None and check(lambda: _argmax4([q[:, :n, a] for a in range(4)])):
                    break
    return np.ascontiguousarray(q[:, :n]), {"episodes": episodes, "steps": steps}


def _argmax4(planes: Sequence[np.ndarray]) -> np.ndarray:
    """``np.argmax`` over four action planes (first maximum wins), without a
    slow reduction over a length-4 axis."""
    best = planes[0].copy()
    arg = np.zeros(best.shape, dtype=np.int64)
    for a in (1, 2, 3):
        better = planes[a] > best
        np.copyto(best, planes[a], where=better)
        arg[better] = a
    return arg


def _train_sweep(
    w: Warehouse, goal_ids: np.ndarray, hp: Hyperparameters, first_check: int, check: Callable, progress
) -> tuple[np.ndarray, dict]:
    """Synchronous Q-learning: every (cell, action) transition each pass.

    Works on an action-major copy ``qa[goal, action, cell]`` so that the max
    over actions is three elementwise maxima, not a reduction over a
    length-4 axis (20x faster here); the table is returned as ``q[goal, cell, action]``.
    """
    n = w.n_cells
    g = len(goal_ids)
    dt = np.dtype(hp.dtype).type
    nxt_a = transitions(w).T.copy()  # (4, S): next cell of each action; S = the shelf
    lr, gamma = dt(hp.learning_rate), dt(hp.discount)
    # Q <- Q + lr (r + gamma V' - Q), arranged as (1 - lr) Q + lr r + lr gamma V'.
    lr_r = (hp.learning_rate * reward(w, nxt_a[None], goal_ids[:, None, None])).astype(dt)  # (G, 4, S)
    gather = nxt_a.ravel().astype(np.intp)
    qa = np.zeros((g, 4, n), dtype=dt)
    v = np.zeros((g, n + 1), dtype=dt)  # column S: the shelf, worth 0 (terminal)
    vs = v[:, :n]
    tq = np.empty_like(qa)
    tq_flat = tq.reshape(g, 4 * n)
    keep, lr_gamma = dt(1.0 - hp.learning_rate), lr * gamma
    rows = np.arange(g)
    every = max(1, first_check // 8)

    def greedy() -> np.ndarray:
        return _argmax4([qa[:, a] for a in range(4)])

    sweeps = 0
    while sweeps < hp.sweeps:
        np.maximum(qa[:, 0], qa[:, 1], out=vs)
        np.maximum(vs, qa[:, 2], out=vs)
        np.maximum(vs, qa[:, 3], out=vs)  # the goal's own row stays 0: terminal
        np.take(v, gather, axis=1, out=tq_flat)
        tq *= lr_gamma
        tq += lr_r
        qa *= keep
        qa += tq
        qa[rows, :, goal_ids] = 0  # the goal is terminal for its own slice
        sweeps += 1
        if sweeps >= first_check and (sweeps - first_check) % every == 0:
            if progress:
                progress(sweeps, hp.sweeps)
            if check is not None and check(greedy):
                break
    return np.ascontiguousarray(qa.transpose(0, 2, 1)), {"sweeps": sweeps, "steps": sweeps * n * 4}


def train(
    warehouse: Warehouse,
    goals: str | Sequence[Cell] | None = None,
    *,
    mode: str = "tutorial",
    episodes: int | None = None,
    sweeps: int | None = None,
    learning_rate: float = 0.9,
    discount: float | str = "auto",
    epsilon: float = 0.9,
    walkers: int = 64,
    dtype: str = "auto",
    until_optimal: bool = False,
    seed: int = 0,
    max_episode_steps: int | None = None,
    progress: ProgressFn | None = None,
) -> QTable:
    """Learn one shared table ``Q[goal, cell, action]`` by Q-learning.

    Args:
        warehouse: the map.
        goals: ``None`` or ``"stations"`` (the packaging stations),
            ``"endpoints"`` (every pick endpoint), or a list of cells.
        mode: ``"tutorial"`` (the default: the tutorial's loop exactly),
            ``"walkers"`` or ``"sweep"`` (see the module docstring).
        episodes: episodes to run (tutorial, walkers); default 1000, the
            tutorial's; with ``until_optimal`` a cap, default 1,000,000.
        sweeps: passes to run (sweep mode); default 2 D + 20, D the route
            bound; with ``until_optimal`` a cap, default 10 D + 100.
        learning_rate, epsilon: the tutorial's 0.9 and 0.9; ``epsilon`` is the
            probability of the greedy action.
        discount: a number, or ``"auto"`` (0.9 where it resolves the map's
            longest route, else 0.99; see the module docstring).
        walkers: walkers at once in walkers mode.
        dtype: ``"float32"``, ``"float64"`` or ``"auto"``; tutorial mode
            always computes in float64, as the tutorial does.
        until_optimal: stop as soon as every greedy route is shortest.
        seed: seed of the generator (``np.random.default_rng``); the same seed
            gives the same table, bit for bit.
        max_episode_steps: safety cap on one episode (default 20 x cells).
        progress: called as ``progress(done, total)`` every so often.

    Returns:
        The trained ``QTable``; ``table.stats["optimal"]`` says whether every
        greedy route is shortest.

    Raises:
        FleetError: bad goals or arguments; ``MapError`` if a goal cannot be
        reached from every passable cell.
    """
    if mode not in MODES:
        raise FleetError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    for name, value in (("learning_rate", learning_rate), ("epsilon", epsilon)):
        if not 0.0 < value <= 1.0:
            raise FleetError(f"{name} must be in (0, 1], got {value}")
    if warehouse.n_cells < 2:
        raise FleetError(f"{warehouse.name}: a map needs at least two passable cells to learn routes")
    goal_ids = goal_ids_of(warehouse, goals)
    lower, upper = _route_bounds(warehouse, goal_ids)
    auto_discount, auto_dtype = auto_precision(upper)
    if discount == "auto":
        discount = auto_discount
    elif isinstance(discount, str) or not 0.0 < float(discount) < 1.0:
        raise FleetError(f"discount must be in (0, 1) or 'auto', got {discount!r}")
    if mode == "tutorial":
        dtype = "float64"
    elif dtype == "auto":
        dtype = auto_dtype if float(discount) == auto_discount else "float64"
    if dtype not in ("float32", "float64"):
        raise FleetError(f"dtype must be float32, float64 or auto, got {dtype!r}")
    if episodes is None:
        episodes = 1_000_000 if until_optimal else 1000
    if sweeps is None:
        sweeps = 10 * upper + 100 if until_optimal else 2 * upper + 20
    if episodes < 1 or sweeps < 1 or walkers < 1:
        raise FleetError("episodes, sweeps and walkers must be positive")
    hp = Hyperparameters(
        mode=mode,
        learning_rate=float(learning_rate),
        discount=float(discount),
        epsilon=float(epsilon),
        episodes=int(episodes) if mode != "sweep" else 0,
        sweeps=int(sweeps) if mode == "sweep" else 0,
        walkers=int(walkers) if mode == "walkers" else 0,
        dtype=dtype,
        until_optimal=bool(until_optimal),
        seed=int(seed),
    )
    cap = max_episode_steps or 20 * warehouse.n_cells
    def certified(greedy: Callable[[], np.ndarray]) -> bool:
        steps = _steps_of(warehouse, goal_ids, greedy(), horizon=upper)
        return _certify(steps, warehouse.neighbors, warehouse.shelf)

    check = certified if until_optimal else None
    t0 = time.perf_counter()
    if mode == "tutorial":
        q, stats = _train_tutorial(warehouse, goal_ids, hp, cap, check, progress)
    elif mode == "walkers":
        q, stats = _train_walkers(warehouse, goal_ids, hp, cap, check, progress)
    else:
        q, stats = _train_sweep(warehouse, goal_ids, hp, lower, check, progress)
    stats = {"episodes": 0, "sweeps": 0, **stats, "seconds": time.perf_counter() - t0}
    table = QTable(warehouse, goal_ids, q, hp, stats)
    table.stats["optimal"] = table.is_optimal()
    return table
