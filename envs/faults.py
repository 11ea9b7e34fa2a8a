"""Faults of the world: robots that are late, robots that break down, cells that close.

A ``FaultModel`` says what can go wrong; the environment draws what does go
wrong from a generator of its own (``Faults``), seeded from the run's seed,
so the tasks of a run with faults are those of the same run without them,
and one seed gives one run.

* **Delays** (the parameters of the League of Robot Runners 2026
  ``delayConfig``): each step every robot that is neither delayed nor stopped
  becomes delayed with probability ``delay_p`` (``bernoulli``), or delay
  events arrive for the whole fleet as a Poisson stream of ``n * delay_p`` a
  step, each striking a random available robot (``poisson``). A delay lasts
  a whole number of steps between ``delay_steps[0]`` and ``delay_steps[1]``,
  drawn uniformly or from a Gaussian (mean at ``gauss_mean`` and standard
  deviation ``gauss_std`` of the way from the minimum to the maximum, as
  LoRR's ``gaussMeanRatio`` and ``gaussStdRatio``), rounded and clipped.
* **Breakdowns**: each step every robot that is not stopped breaks down with
  probability ``1 / breakdown_mtbf``, and named ones break down at named steps
  (``breakdowns``). A broken robot stays where it is for ``repair_steps``
  steps, or for good (``None``), and blocks its cell meanwhile.
* **Closures**: a cell closed from one step to another (``(cell, start, end)``:
  closed at the steps ``start <= t < end``, ``end`` None for good). Nobody may
  enter a closed cell; a robot standing in it when it closes may leave.

What a fault means for a step: the faults of step ``t`` are drawn when step
``t - 1`` ends (at reset for step 1) and reported in that step's infos and
global state, before the policy chooses step ``t``'s actions: a robot tells
the fleet manager that it is stopped (safety field, waiting for a lift,
broken) before its next command. A delayed or stopped robot does not move in
step ``t`` whatever action it is given.

>>> import numpy as np
>>> f = Faults(FaultModel(delay_p=0.5, delay_steps=(2, 3)), n_robots=4, n_cells=10, seed=3)
>>> f.advance(1, np.arange(4))  # (kind, robot, steps)
[('delay', 0, 3), ('delay', 2, 2)]
>>> f.frozen.tolist(), f.left.tolist()
([True, False, True, False], [3, 0, 2, 0])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fleet.envs.errors import EnvError

__all__ = ["FaultModel", "Faults", "parse_closure", "parse_steps"]

DELAY_MODELS = ("bernoulli", "poisson")
DURATION_MODELS = ("uniform", "gaussian")
FOREVER = np.iinfo(np.int64).max // 4  # steps left of a robot broken for good


@dataclass(frozen=True)
class FaultModel:
    """What can go wrong in a run (all off by default).

    Args:
        delay_p: per robot and step, the chance of a delay (``bernoulli``),
            or the Poisson rate per robot (``poisson``: ``n * delay_p`` events
            a step for the fleet).
        delay_model: ``bernoulli`` or ``poisson``.
        delay_steps: ``(min, max)`` steps a delay lasts, ``1 <= min <= max``.
        delay_durations: ``uniform`` or ``gaussian``.
        gauss_mean, gauss_std: the Gaussian's mean and standard deviation as
            shares of ``max - min``, from ``min`` (LoRR's ratios).
        breakdown_mtbf: mean steps between failures of one robot; None: none.
        breakdowns: ``(robot, step)`` pairs: that robot breaks down at that step.
        repair_steps: steps a broken robot stays stopped; None: for good.
        closures: ``(cell id, start, end)``: closed for ``start <= t < end``
            (``end`` None: for good).
        delays: ``(robot, step, steps)``: that robot is delayed from that
            step for that many steps (a scripted delay, as LoRR's
            ``delayIntervals`` record them).
        until: random delays and breakdowns strike only before this step
            (None: all run long); scripted ones and closures keep their steps.
        seed_offset: mixed with the run's seed into the faults' own stream.
    """

    delay_p: float = 0.0
    delay_model: str = "bernoulli"
    delay_steps: tuple[int, int] = (1, 1)
    delay_durations: str = "uniform"
    gauss_mean: float = 0.5
    gauss_std: float = 0.25
    breakdown_mtbf: float | None = None
    breakdowns: tuple[tuple[int, int], ...] = ()
    repair_steps: int | None = 20
    closures: tuple[tuple[int, int, int | None], ...] = ()
    delays: tuple[tuple[int, int, int], ...] = ()
    until: int | None = None
    seed_offset: int = 0xFA17

    def __post_init__(self) -> None:
        if not (isinstance(self.delay_p, (int, float)) and 0.0 <= self.delay_p <= 1.0):
            raise EnvError(f"delay probability must be between 0 and 1, got {self.delay_p!r}")
        if self.delay_model not in DELAY_MODELS:
            raise EnvError(f"delay model must be one of {', '.join(DELAY_MODELS)}, got {self.delay_model!r}")
        if self.delay_durations not in DURATION_MODELS:
            raise EnvError(
                f"delay durations must be one of {', '.join(DURATION_MODELS)}, got {self.delay_durations!r}"
            )
        lo, hi = self.delay_steps
        if not (isinstance(lo, int) and isinstance(hi, int) and 1 <= lo <= hi):
            raise EnvError(f"delay steps must be MIN-MAX with 1 <= MIN <= MAX, got {lo}-{hi}")
        if self.gauss_std < 0:
            raise EnvError(f"the Gaussian's standard deviation ratio must be >= 0, got {self.gauss_std!r}")
        if self.breakdown_mtbf is not None and not self.breakdown_mtbf >= 1:
            raise EnvError(f"breakdown MTBF must be at least 1 step, got {self.breakdown_mtbf!r}")
        if self.repair_steps is not None and (not isinstance(self.repair_steps, int) or self.repair_steps < 1):
            raise EnvError(f"repair steps must be a whole number >= 1 or 'never', got {self.repair_steps!r}")
        for robot, step in self.breakdowns:
            if robot < 0 or step < 1:
                raise EnvError(f"breakdown of robot {robot} at step {step}: need robot >= 0 and step >= 1")
        for robot, step, steps in self.delays:
            if robot < 0 or step < 1 or steps < 1:
                raise EnvError(f"delay of robot {robot} at step {step} for {steps} steps: need robot >= 0, "
                               "step >= 1 and steps >= 1")
        if self.until is not None and self.until < 0:
            raise EnvError(f"until must be a step >= 0, got {self.until!r}")
        for cell, start, end in self.closures:
            if start < 0 or (end is not None and end <= start):
                raise EnvError(f"closure of cell {cell} from step {start} to {end}: need 0 <= FROM < TO")

    @property
    def active(self) -> bool:
        """True if anything can go wrong."""
        return bool(self.delay_p > 0 or self.breakdown_mtbf or self.breakdowns or self.closures or self.delays)


def parse_steps(text: str, what: str = "--delay-steps") -> tuple[int, int]:
    """``"MIN-MAX"`` or ``"N"`` as ``(min, max)``; ``EnvError`` naming ``what`` otherwise."""
    parts = str(text).split("-")
    try:
        values = [int(p) for p in parts]
    except ValueError:
        values = []
    if len(values) not in (1, 2):
        raise EnvError(f"{what} {text!r}: expected MIN-MAX (whole steps, e.g. 2-8) or N")
    lo, hi = values[0], values[-1]
    if not 1 <= lo <= hi:
        raise EnvError(f"{what} {text!r}: need 1 <= MIN <= MAX")
    return lo, hi


def parse_closure(text: str) -> tuple[tuple[int, int], int, int | None]:
    """``"R,C@FROM-TO"`` (or ``"R,C@FROM-"`` / ``"R,C"``: from then, or from the
    start, for good) as ``((row, col), from, to)``; ``EnvError`` naming it otherwise."""
    cell, _, span = str(text).partition("@")
    try:
        r, c = (int(v) for v in cell.split(","))
    except ValueError:
        raise EnvError(f"--close {text!r}: expected R,C@FROM-TO, e.g. 5,7@100-300") from None
    start, end = 0, None
    if span:
        a, _, b = span.partition("-")
        try:
            start = int(a)
            end = int(b) if b.strip() else None
        except ValueError:
            raise EnvError(f"--close {text!r}: expected R,C@FROM-TO with whole steps, e.g. 5,7@100-300") from None
        if start < 0 or (end is not None and end <= start):
            raise EnvError(f"--close {text!r}: need 0 <= FROM < TO")
    return (r, c), start, end


@dataclass
class Faults:
    """The faults of one run as it goes: who is delayed or stopped, which cells are closed.

    ``advance(t, live)`` draws the faults of step ``t`` for the live robots and
    returns its events; then ``frozen`` says who cannot move in step ``t``
    (``delay_left`` and ``stop_left`` how long each still has), and
    ``closed`` which cells are closed. ``rng``: continue another run's
    stream (an unseeded reset after a seeded one).
    """

    model: FaultModel
    n_robots: int
    n_cells: int
    seed: int | None = None
    rng: np.random.Generator | None = None

    def __post_init__(self) -> None:
        if self.rng is None:  # the run's seed mixed with the model's offset; none: fresh entropy
            self.rng = np.random.default_rng(None if self.seed is None else [self.model.seed_offset, int(self.seed)])
        n = self.n_robots
        self.delay_left = np.zeros(n, dtype=np.int64)
        self.stop_left = np.zeros(n, dtype=np.int64)
        self.closed = np.zeros(self.n_cells, dtype=bool)
        self.delays = 0  # delay events so far
        self.breakdowns = 0
        self.lost = 0  # robot-steps spent delayed or stopped
        #: every delay so far, ``(robot, first step, steps)``
        self.delay_log: list[tuple[int, int, int]] = []
        for cell, _, _ in self.model.closures:
            if not 0 <= cell < self.n_cells:
                raise EnvError(f"closure of cell id {cell}: not a passable cell of the map")
        for what, items in (("breakdown", self.model.breakdowns), ("delay", self.model.delays)):
            for robot, *_ in items:
                if robot >= n:
                    raise EnvError(f"{what} of robot {robot}: the fleet has robots 0 .. {n - 1}")
        self._planned: dict[int, list[int]] = {}
        for robot, step in self.model.breakdowns:
            self._planned.setdefault(step, []).append(robot)
        self._scripted: dict[int, list[tuple[int, int]]] = {}
        for robot, step, steps in self.model.delays:
            self._scripted.setdefault(step, []).append((robot, steps))

    @property
    def frozen(self) -> np.ndarray:
        """Robots that cannot move this step."""
        return (self.delay_left > 0) | (self.stop_left > 0)

    @property
    def left(self) -> np.ndarray:
        """Steps each robot still cannot move, this one included (0: free to move)."""
        return np.maximum(self.delay_left, self.stop_left)

    def _durations(self, k: int) -> np.ndarray:
        lo, hi = self.model.delay_steps
        if self.model.delay_durations == "uniform":
            return self.rng.integers(lo, hi + 1, size=k)
        mean = lo + self.model.gauss_mean * (hi - lo)
        std = self.model.gauss_std * (hi - lo)
        return np.clip(np.rint(self.rng.normal(mean, std, size=k)), lo, hi).astype(np.int64)

    def advance(self, t: int, live: Sequence[int] | np.ndarray) -> list[tuple[str, int, int]]:
        """The faults of step ``t`` (``live``: the robots still in the run).

        Returns ``(kind, robot or cell id, steps)`` events, kind one of
        ``delay``, ``breakdown``, ``repaired``, ``closed``, ``reopened``
        (steps: how long the delay or the repair lasts, -1 for good).
        """
        m = self.model
        live = np.asarray(live, dtype=np.intp)
        events: list[tuple[str, int, int]] = []
        # the previous step is over: one step less to go
        was_stopped = self.stop_left > 0
        np.subtract(self.delay_left, 1, out=self.delay_left, where=self.delay_left > 0)
        finite = (self.stop_left > 0) & (self.stop_left < FOREVER)
        self.stop_left[finite] -= 1
        for i in np.flatnonzero(was_stopped & (self.stop_left == 0)).tolist():
            events.append(("repaired", i, 0))
        # closures
        for cell, start, end in m.closures:
            if t == start:
                self.closed[cell] = True
                events.append(("closed", cell, -1 if end is None else end - start))
            elif end is not None and t == end:
                self.closed[cell] = False
                events.append(("reopened", cell, 0))
        random = m.until is None or t < m.until
        alive = set(live.tolist())
        # breakdowns
        up = live[self.stop_left[live] == 0]
        broken = list(self._planned.get(t, []))
        if m.breakdown_mtbf and up.size and random:
            broken += up[self.rng.random(up.size) < 1.0 / m.breakdown_mtbf].tolist()
        for i in dict.fromkeys(broken):
            if self.stop_left[i] > 0 or i not in alive:
                continue
            self.stop_left[i] = FOREVER if m.repair_steps is None else m.repair_steps
            self.delay_left[i] = 0
            self.breakdowns += 1
            events.append(("breakdown", int(i), -1 if m.repair_steps is None else m.repair_steps))
        # delays
        for i, steps in self._scripted.get(t, []):
            if i in alive and self.stop_left[i] == 0 and self.delay_left[i] == 0:
                self.delay_left[i] = steps
                self.delays += 1
                events.append(("delay", i, steps))
                self.delay_log.append((i, t, steps))
        if m.delay_p > 0 and random:
            free = live[(self.stop_left[live] == 0) & (self.delay_left[live] == 0)]
            if m.delay_model == "bernoulli":
                hit = free[self.rng.random(free.size) < m.delay_p]
            else:
                k = int(self.rng.poisson(self.n_robots * m.delay_p))
                hit = self.rng.choice(free, size=min(k, free.size), replace=False) if free.size else free
            if hit.size:
                d = self._durations(hit.size)
                self.delay_left[hit] = d
                self.delays += int(hit.size)
                drawn = [(int(i), int(s)) for i, s in zip(hit.tolist(), d.tolist(), strict=True)]
                events += [("delay", i, s) for i, s in drawn]
                self.delay_log += [(i, t, s) for i, s in drawn]
        self.lost += int(np.count_nonzero(self.frozen[live]))
        return events
