"""Congestion-aware routes: the shared Q-table re-learned from where the fleet waits.

A robot that waits in a cell makes that cell cost more, and the table's
routes spread over parallel aisles. Every cell gets a step cost

    ``c(s) = 1 + alpha * rho(s)``,

``rho(s)`` the robots waiting in ``s`` per step (an exponentially forgetting
average over the learner's periods; at most 1, since a cell holds one robot),
and the table ``Q[goal, cell, action]`` is learned again by synchronous
Q-learning with a generative model, as ``fleet.planners.qlearning``'s ``sweep``
mode learns it: every (cell, action) transition from the world's step
function (``fleet.envs.dynamics.move``) once per pass, every goal's slice updated
from it. The reward for entering ``s'`` is ``-c(s')``; a move into a shelf is
worth ``-1e9`` (never greedy) and the goal is terminal, worth 0, for its own
slice. The update is *undiscounted*:

    ``Q(s, a) <- Q(s, a) + lr * (-c(s') + max_b Q(s', b) - Q(s, a))``.

Why undiscounted: with a discount, a cheap loop that postpones an expensive
stretch can look better than going through it, and greedy routes loop. With
``gamma = 1`` and every cost at least 1, this is a deterministic shortest-path
problem in which every loop costs at least its length: value iteration
converges from any finite start (Bertsekas, *Dynamic Programming and Optimal
Control*, stochastic shortest paths), and along the greedy route of the
converged table the cost-to-go falls by at least 1 per step, so the route
cannot loop: it is a weighted shortest path. With the default ``lr = 1`` the
sweeps reach the fixed point exactly, after at most about ``(1 + max c)``
times the number of cells passes (Bellman-Ford's bound, from a warm start that
may be off in either direction); training stops when a pass changes nothing.

The result is an ordinary ``QTable`` of the same map and goal ids: ``q`` holds
negated costs-to-go, so the greedy action is still ``argmax q``, and
``route_to``, ``greedy_actions`` and ``steps`` (the greedy route's length in
steps, the scheduler's heuristic) keep their meaning. A warm start where it
makes sense: the first table starts from the plain table's route lengths
(``-steps``, the exact answer when nothing waited), later ones from the
previous congestion table.

What the lifelong scheduler sees of a table is its ``steps`` (the A* and
PIBT heuristic), not the costs: moving a route to an equally short parallel
aisle changes nothing there (its space-time A* breaks ties between equally
short routes itself), so as long as no learned route is longer than the
shortest, a run is step for step that of the plain table. What acts is a
detour: a cell whose learned route goes round a hot spot gets a longer
cost-to-go, which steers the search away from it.
A grid detour is at least 2 steps, so ``alpha * rho`` along the hot stretch
has to pass 2 before anything changes; hot cells on kiva-33x46 reach ``rho``
of 0.2 to 0.35 with 200 robots, hence the large default ``alpha``.

>>> import numpy as np
>>> from fleet.envs.maps import load_map
>>> from fleet.planners.qlearning import train
>>> w = load_map("seed")
>>> plain = train(w, "endpoints", mode="sweep", until_optimal=True)
>>> learner = CongestionLearner(plain, alpha=4.0, period=10)
>>> waits = np.zeros(w.shape, dtype=np.int64)
>>> learner(5, waits) is None  # not a multiple of the period
True
>>> waits[4, 3] = 8  # robots waited 8 of the first 10 steps in (4, 3)
>>> table = learner(10, waits)
>>> table.route_to((5, 5), (3, 5))  # the parallel aisle in column 7, just as short
[(5, 5), (5, 6), (5, 7), (4, 7), (3, 7), (3, 6), (3, 5)]
>>> bool((table.steps >= 0).all())  # no route loops or crashes
True
>>> int((table.steps - plain.steps).max())  # some routes now go round (4, 3), 2 steps longer
2
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from fleet.envs.errors import FleetError
from fleet.envs.maps import Warehouse
from fleet.planners.qtable import Hyperparameters, QTable, RouteError, transitions

__all__ = ["CongestionLearner", "Relearn", "learn_routes"]

MODE = "congestion"  # ``QTable.hyper.mode`` of a table learned here: its q holds negated costs-to-go
_CRASH = -1e9  # value of a move into a shelf: worse than any route (costs stay far below 1e9)


@dataclass(frozen=True)
class Relearn:
    """One re-learning of the table by a ``CongestionLearner``."""

    step: int
    sweeps: int
    seconds: float
    max_cost: float
    longer: float  # share of (goal, cell) routes longer than the plain table's
    accepted: bool  # False: not converged within the cap, the old table kept


def _cell_costs(warehouse: Warehouse, cost: np.ndarray) -> np.ndarray:
    """Check ``cost`` (``(n_cells,)`` by cell id, or ``(H, W)`` over the grid)
    and return it as a float64 vector by cell id."""
    c = np.asarray(cost, dtype=np.float64)
    if c.shape == warehouse.shape:
        c = c[warehouse.cells[:, 0], warehouse.cells[:, 1]]
    if c.shape != (warehouse.n_cells,):
        raise FleetError(
            f"cell costs must have shape ({warehouse.n_cells},) (one per passable cell) or {warehouse.shape} "
            f"(the grid), got {c.shape}"
        )
    bad = np.flatnonzero(~np.isfinite(c) | (c < 1.0))
    if bad.size:
        raise FleetError(
            f"every cell cost must be finite and at least 1 (so that no route can loop), "
            f"got {c[bad[0]]} at {warehouse.cell(int(bad[0]))}"
        )
    return c


def learn_routes(
    table: QTable,
    cost: np.ndarray,
    *,
    init: QTable | None = None,
    learning_rate: float = 1.0,
    max_sweeps: int | None = None,
    tol: float = 0.0,
    dtype: str = "float32",
) -> QTable:
    """Learn the table's goals again by undiscounted Q-learning with cell costs.

    Args:
        table: the table whose map and goals to use (a plain or congestion table).
        cost: cost of entering each cell, at least 1: ``(n_cells,)`` by cell
            id, or ``(H, W)`` over the grid (shelves ignored).
        init: where to start: a congestion table (``hyper.mode ==
            "congestion"``) of the same map and goals starts from its ``q``;
            any other table, or ``None`` for ``table`` itself, from its greedy
            route lengths (``-steps``; 0 where a route fails).
        learning_rate: step size of the update; 1 (the default) reaches the
            fixed point exactly.
        max_sweeps: cap on the passes (default ``(3 + max cost)`` times the
            number of cells, beyond the convergence bound).
        tol: stop when no value changed by more than this in a pass.
        dtype: ``"float32"`` (the default, as the plain tables; half the
            time) or ``"float64"``.

    Returns:
        A ``QTable`` (``hyper.mode == "congestion"``, ``discount == 1.0``) whose
        greedy routes are weighted shortest paths; ``stats`` holds
        ``sweeps``, ``seconds``, ``converged``, ``max_cost``, ``optimal``.

    Raises:
        FleetError: bad costs or arguments, or an ``init`` of another map or goals.
        RouteError: no convergence within ``max_sweeps`` and some greedy route
            still loops (the table is never returned with ``steps < 0``).
    """
    w = table.warehouse
    c = _cell_costs(w, cost)
    if not 0.0 < learning_rate <= 1.0:
        raise FleetError(f"learning_rate must be in (0, 1], got {learning_rate}")
    n, goal_ids = w.n_cells, table.goal_ids
    g = len(goal_ids)
    if max_sweeps is None:
        max_sweeps = int(math.ceil(3.0 + c.max())) * n
    if max_sweeps < 1:
        raise FleetError(f"max_sweeps must be positive, got {max_sweeps}")
    dt = np.dtype(dtype)
    if dt not in (np.float32, np.float64):
        raise FleetError(f"dtype must be float32 or float64, got {dtype!r}")
    t0 = time.perf_counter()
    gather = transitions(w).T.ravel().astype(np.intp)  # (4 S,) next cell of (action, cell); S = the shelf
    qa = _warm_start(table, init, w, goal_ids, gather, dt)
    qa, sweeps, converged = _relax(qa, c, gather, goal_ids, learning_rate, max_sweeps, tol)
    q = np.ascontiguousarray(qa.reshape(4, n, g).transpose(2, 1, 0))  # (G, S, 4), the QTable's layout
    q[np.arange(g), goal_ids] = 0.0  # as in the sweep mode: the goal's own row is terminal
    hyper = Hyperparameters(
        mode=MODE, learning_rate=float(learning_rate), discount=1.0, epsilon=1.0, episodes=0,
        sweeps=sweeps, walkers=0, dtype=dt.name, until_optimal=False, seed=0,
    )
    stats = {"episodes": 0, "sweeps": sweeps, "steps": sweeps * n * 4, "seconds": time.perf_counter() - t0,
             "converged": converged, "max_cost": float(c.max())}
    out = QTable(w, goal_ids, q, hyper, stats)
    if (out.steps < 0).any():
        gi, cell = (int(x[0]) for x in np.nonzero(out.steps < 0))
        raise RouteError(
            f"congestion routes did not converge in {sweeps} sweeps: the route from {w.cell(cell)} to "
            f"{w.cell(int(goal_ids[gi]))} still loops (raise max_sweeps)"
        )
    out.stats["optimal"] = out.is_optimal()
    return out


def _relax(qa: np.ndarray, c: np.ndarray, gather: np.ndarray, goal_ids: np.ndarray, learning_rate: float,
           max_sweeps: int, tol: float) -> tuple[np.ndarray, int, bool]:
    """Synchronous sweeps of ``qa[action * S + cell, goal]`` towards the fixed
    point of the cell costs ``c``, at most ``max_sweeps``, until no value
    changes by more than ``tol``: ``(qa, sweeps, converged)``."""
    dt = qa.dtype
    n, g = len(c), len(goal_ids)
    step_cost = np.append(c, 0.0)[gather].astype(dt)[:, None]  # cost of entering it; 0 into a shelf
    rows = np.arange(g)
    # Cell-major values qa[action * S + cell, goal]: the pass gathers whole rows of v (one row
    # per next cell, all goals at once) and the max over actions is three elementwise maxima.
    # v has a last row for the shelf, worth _CRASH.
    v = np.full((n + 1, g), _CRASH, dtype=dt)
    vs = v[:n]
    tq = np.empty_like(qa)
    prev = np.empty((n, g), dtype=dt)
    sweeps, converged = 0, False

    def values() -> None:
        p = qa.reshape(4, n, g)
        np.maximum(p[0], p[1], out=vs)
        np.maximum(vs, p[2], out=vs)
        np.maximum(vs, p[3], out=vs)
        vs[goal_ids, rows] = 0.0  # the goal is terminal for its own slice

    values()
    while sweeps < max_sweeps:
        np.copyto(prev, vs)
        np.take(v, gather, axis=0, out=tq)  # max_b Q(s', b): the target's future
        tq -= step_cost  # + r = -c(s')
        if learning_rate == 1.0:
            qa, tq = tq, qa
        else:
            tq -= qa
            tq *= dt.type(learning_rate)
            qa += tq
        sweeps += 1
        values()
        np.subtract(vs, prev, out=prev)
        if float(np.abs(prev).max()) <= tol:
            converged = True
            break
    return qa, sweeps, converged


def _warm_start(table: QTable, init: QTable | None, w: Warehouse, goal_ids: np.ndarray, gather: np.ndarray,
                dt: np.dtype) -> np.ndarray:
    """Starting values ``qa[action * S + cell, goal]``."""
    init = table if init is None else init
    if init.warehouse.content_hash != w.content_hash or not np.array_equal(init.goal_ids, goal_ids):
        raise FleetError("the warm-start table belongs to another map or other goals")
    n, g = w.n_cells, len(goal_ids)
    if init.hyper.mode == MODE:
        return np.ascontiguousarray(init.q.transpose(2, 1, 0), dtype=dt).reshape(4 * n, g)
    # A reward-trained table's values are discounted rewards, not costs: start from its route
    # lengths instead, Q(s, a) = -(1 + steps(s')), exact for unit costs when the table is.
    steps = init.steps.T.astype(dt)
    v = np.concatenate([-np.where(steps < 0, 0.0, steps), np.zeros((1, g), dtype=dt)]).astype(dt)
    qa = v[gather] - dt.type(1.0)
    qa[gather == n] = _CRASH
    return qa


class CongestionLearner:
    """The ``retable`` hook of ``fleet.sim.simulate``: re-learns the shared
    table every ``period`` steps from where robots waited.

    Called as ``learner(step, waits)`` with the step number and the ``(H, W)``
    cumulative robot-steps waited per cell; returns a new ``QTable`` at every
    multiple of ``period`` and ``None`` otherwise. The waits of the last
    period, per step, give each cell's ``rho``, folded into the running
    estimate as ``rho <- memory * rho + (1 - memory) * rho_period``; the cell
    costs ``1 + alpha * rho`` are learned by ``learn_routes``, warm-started
    from the previous table. A learner follows one run: a step number below
    the last one starts it afresh.

    Args:
        table: the plain table (map, goals, and the first warm start).
        alpha: cost of a cell in which a robot waits every step, beyond 1.
        period: steps between re-learnings.
        memory: weight of the old estimate at each re-learning, in [0, 1):
            0 forgets everything but the last period.
        learning_rate: as for ``learn_routes``.

    Attributes:
        table: the current table (``table`` until the first re-learning).
        rho: ``(n_cells,)`` current waiting estimate by cell id.
        history: one ``Relearn`` per re-learning.

    Raises:
        FleetError: bad arguments, or waits of the wrong shape.

    The defaults were chosen on kiva-33x46 under the RHCR protocol, and
    ``bench/congestion.py`` measures them against the plain table.
    """

    def __init__(self, table: QTable, *, alpha: float = 32.0, period: int = 100, memory: float = 0.5,
                 learning_rate: float = 1.0) -> None:
        if not (math.isfinite(alpha) and alpha >= 0.0):
            raise FleetError(f"alpha must be a finite number >= 0, got {alpha}")
        if period < 1:
            raise FleetError(f"period must be at least 1 step, got {period}")
        if not 0.0 <= memory < 1.0:
            raise FleetError(f"memory must be in [0, 1), got {memory}")
        if not 0.0 < learning_rate <= 1.0:
            raise FleetError(f"learning_rate must be in (0, 1], got {learning_rate}")
        self.base = table
        self.alpha, self.period, self.memory = float(alpha), int(period), float(memory)
        self.learning_rate = float(learning_rate)
        self.reset()

    def __repr__(self) -> str:
        return (f"CongestionLearner(alpha={self.alpha:g}, period={self.period}, memory={self.memory:g}, "
                f"relearned={len(self.history)})")

    def reset(self) -> None:
        """Forget every wait seen: back to the plain table."""
        n = self.base.warehouse.n_cells
        self.table = self.base
        self.rho = np.zeros(n)
        self.history: list[Relearn] = []
        self._seen = np.zeros(n)
        self._last_step = 0

    def costs(self) -> np.ndarray:
        """``(n_cells,)`` current cell costs ``1 + alpha * rho``."""
        return 1.0 + self.alpha * self.rho

    def __call__(self, step: int, waits: np.ndarray) -> QTable | None:
        w = self.base.warehouse
        if step < self._last_step:
            self.reset()
        if step <= self._last_step or step % self.period:
            return None
        waits = np.asarray(waits)
        if waits.shape != w.shape:
            raise FleetError(f"waits must have the map's shape {w.shape}, got {waits.shape}")
        seen = waits[w.cells[:, 0], w.cells[:, 1]].astype(np.float64)
        fresh = np.clip(seen - self._seen, 0.0, None) / (step - self._last_step)
        first = not self.history
        self.rho = fresh if first else self.memory * self.rho + (1.0 - self.memory) * fresh
        self._seen, self._last_step = seen, step
        t0 = time.perf_counter()
        try:
            new = learn_routes(self.base, self.costs(), init=self.table, learning_rate=self.learning_rate)
        except RouteError:
            self.history.append(Relearn(step, 0, time.perf_counter() - t0, float(self.costs().max()), 0.0, False))
            return None
        longer = float((new.steps > self.base.steps).mean())
        self.history.append(Relearn(step, new.stats["sweeps"], time.perf_counter() - t0, new.stats["max_cost"],
                                    longer, True))
        self.table = new
        return new
