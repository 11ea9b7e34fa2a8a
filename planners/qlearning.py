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
paths), then ``L`` is the true distance, so every greedy route is shortest
(``fleet.planners.qtable.certify``; the table itself lives there).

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

import time
from collections.abc import Callable, Sequence

import numpy as np

from fleet.envs.dynamics import CRASH_REWARD, GOAL_REWARD, STEP_REWARD, move, reward
from fleet.envs.errors import FleetError
from fleet.envs.maps import Cell, Warehouse
from fleet.planners.qtable import (
    Hyperparameters,
    QTable,
    QTableError,
    RouteError,
    argmax4,
    certify,
    goal_ids_of,
    read_table_file,
    steps_of,
    transitions,
)

# The table and its file live in fleet.planners.qtable; they stay importable from here.
__all__ = ["Hyperparameters", "QTable", "QTableError", "RouteError", "TutorialDraws", "auto_precision",
           "goal_ids_of", "read_table_file", "train", "transitions"]

MODES = ("tutorial", "walkers", "sweep")  # the dense modes; "prioritised" is fleet.planners.routes
_MARGIN = 1e3  # how many float ulps the smallest action gap must span
_EXACT_BOUND_GOALS = 16  # up to this many goals, route bounds come from one flood fill each
_TUTORIAL_CHECK_EVERY = 25  # episodes between optimality checks in tutorial mode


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


class TutorialDraws:
    """The seeded draws tutorial mode consumes, in blocks (one numpy call per
    4096 draws): uniform floats, random actions, random indices."""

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
    rnd = TutorialDraws(hp.seed)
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
                if check is not None and check(lambda: argmax4([q[:, :n, a] for a in range(4)])):
                    break
    return np.ascontiguousarray(q[:, :n]), {"episodes": episodes, "steps": steps}


def _train_sweep(
    w: Warehouse, goal_ids: np.ndarray, hp: Hyperparameters, first_check: int, check: Callable, progress
) -> tuple[np.ndarray, dict]:
    """Synchronous Q-learning: every (cell, action) transition each pass.

    Works on an action-major copy ``qa[goal, action, cell]`` so that the max
    over actions is three elementwise maxima, not a reduction over a
    length-4 axis (much faster); the table is returned as ``q[goal, cell, action]``.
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
        return argmax4([qa[:, a] for a in range(4)])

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
    hp = _hyperparameters(mode, upper, episodes, sweeps, learning_rate, discount, epsilon, walkers, dtype,
                          until_optimal, seed)
    cap = max_episode_steps or 20 * warehouse.n_cells

    def certified(greedy: Callable[[], np.ndarray]) -> bool:
        steps = steps_of(warehouse, goal_ids, greedy(), horizon=upper)
        return certify(steps, warehouse.neighbors, warehouse.shelf)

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


def _hyperparameters(mode: str, upper: int, episodes: int | None, sweeps: int | None, learning_rate: float,
                     discount: float | str, epsilon: float, walkers: int, dtype: str, until_optimal: bool,
                     seed: int) -> Hyperparameters:
    """``train``'s settings checked, with the defaults and the ``"auto"``
    choices made for a map whose longest route is at most ``upper`` steps."""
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
    return Hyperparameters(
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
