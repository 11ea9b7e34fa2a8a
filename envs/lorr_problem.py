"""A League of Robot Runners problem as data: its map, starts, tasks and rules, as cell ids.

``read_problem`` (``fleet.envs.lorr``) builds a ``Problem`` from the files of
either edition; ``fleet.envs.lorr_tasks`` hands its tasks to the robots.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fleet.envs.errors import EnvError
from fleet.envs.faults import FaultModel
from fleet.envs.maps import Cell, Warehouse

__all__ = ["STRATEGIES", "DelayConfig", "Problem"]

#: The task assignment strategies of LoRR 2023, as ``Problem.strategy`` spells them.
STRATEGIES = ("greedy", "roundrobin", "roundrobin-fixed")


@dataclass(frozen=True)
class DelayConfig:
    """A 2026 problem's ``delayConfig``: random execution delays, in ticks.

    Attributes (the JSON's keys in brackets):
        seed (``seed``): the delay generator's seed.
        min_delay, max_delay (``minDelay``, ``maxDelay``): ticks a delay lasts.
        event_model (``eventModel``): ``bernoulli`` or ``poisson``.
        p_delay (``pDelay``): the chance per robot (``bernoulli``), or the rate
            per robot (``poisson``: ``teamSize * pDelay`` events for the fleet).
        duration_model (``durationModel``): ``uniform`` or ``gaussian``.
        gauss_mean_ratio, gauss_std_ratio (``gaussMeanRatio``,
            ``gaussStdRatio``): the Gaussian's mean and deviation as shares of
            ``max_delay - min_delay``, from ``min_delay``.
    """

    seed: int = 0
    min_delay: int = 1
    max_delay: int = 1
    event_model: str = "bernoulli"
    p_delay: float = 0.0
    duration_model: str = "uniform"
    gauss_mean_ratio: float = 0.5
    gauss_std_ratio: float = 0.25



@dataclass(frozen=True, eq=False, repr=False)
class Problem:
    """A LoRR 2023 problem, with every cell as a project cell id.

    Attributes:
        warehouse: the map.
        starts: ``(team_size,)`` read-only int32 array, the start cell id of each robot.
        tasks: ``(m,)`` read-only int32 array, the cell id of each task, in file order.
        strategy: ``greedy``, ``roundrobin`` or ``roundrobin-fixed``.
        team_size: the number of robots.
        tasks_reveal: how many tasks each robot knows at a time (``numTasksReveal``).
        source: the problem's JSON file.
        files: the other files it read, each as ``(what, path)``: no output
            of the run may be one of them.

    >>> from fleet.envs.maps import parse_map
    >>> Problem(parse_map("..."), np.array([0]), np.array([2, 1]), "greedy", 1, 1, Path("p.json"))
    Problem(source='p.json', map=Warehouse(name='map', shape=(1, 3), cells=3, stations=0), team_size=1, tasks=2, \
strategy='greedy', tasks_reveal=1)
    """

    warehouse: Warehouse
    starts: np.ndarray
    tasks: np.ndarray
    strategy: str
    team_size: int
    tasks_reveal: float
    source: Path
    errands: np.ndarray | None = None
    edition: int = 2023
    agent_counter: int = 1
    agent_size: float = 1.0
    delay: DelayConfig | None = None
    files: tuple[tuple[str, Path], ...] = ()  # ("problem's agents", path): the files it read

    def __post_init__(self) -> None:
        for name in ("starts", "tasks"):
            arr = np.array(getattr(self, name), dtype=np.int32)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        errands = np.arange(len(self.tasks) + 1) if self.errands is None else np.array(self.errands)
        errands = errands.astype(np.int64)
        errands.setflags(write=False)
        object.__setattr__(self, "errands", errands)
        if self.edition not in (2023, 2024, 2026):
            raise EnvError(f"edition must be 2023, 2024 or 2026, got {self.edition!r}")
        if self.strategy not in (STRATEGIES if self.edition == 2023 else ("pool",)):
            raise EnvError(f"strategy must be one of {', '.join(STRATEGIES)} (2023) or 'pool' (2026), "
                           f"got {self.strategy!r} for a {self.edition} problem")
        if errands.ndim != 1 or errands[0] != 0 or errands[-1] != len(self.tasks) or np.any(np.diff(errands) < 1):
            raise EnvError("errands must be offsets 0 = e[0] < e[1] < ... < e[-1] = len(tasks) (one task: "
                           "tasks[e[k]:e[k + 1]])")
        if not (isinstance(self.agent_counter, int) and self.agent_counter >= 1):
            raise EnvError(f"agent_counter must be an integer of at least 1, got {self.agent_counter!r}")
        if len(self.starts) != self.team_size:
            raise EnvError(f"{len(self.starts)} starts for team_size {self.team_size}")
        for name in ("starts", "tasks"):
            ids = getattr(self, name)
            if ids.size and (ids.min() < 0 or ids.max() >= self.warehouse.n_cells):
                raise EnvError(f"{name} must be cell ids of the map (0 to {self.warehouse.n_cells - 1})")
        object.__setattr__(self, "source", Path(self.source))

    def fault_model(self, **more) -> FaultModel | None:
        """The ``delayConfig`` as an ``fleet.envs.faults.FaultModel`` whose steps are
        execution ticks (None for a problem without delays); ``more`` adds
        other faults (breakdowns, closures). The draws are fleet's, from
        the run's seed and the config's: the same model, not the Start-Kit's
        generator (to replay its very delays, pass its ``delayIntervals`` as
        ``delays``)."""
        d = self.delay
        if d is None or d.p_delay == 0:
            return FaultModel(**more) if more else None
        return FaultModel(delay_p=d.p_delay, delay_model=d.event_model, delay_steps=(d.min_delay, d.max_delay),
                          delay_durations=d.duration_model, gauss_mean=d.gauss_mean_ratio,
                          gauss_std=d.gauss_std_ratio, seed_offset=0xFA17 + d.seed, **more)

    @property
    def n_tasks(self) -> int:
        """The number of tasks in the file (a 2026 task has one or more errands)."""
        return len(self.errands) - 1

    def task_cells(self, k: int) -> np.ndarray:
        """The errand cells (ids) of the file's task ``k``, in the order they are done."""
        return self.tasks[self.errands[k]:self.errands[k + 1]]

    @property
    def name(self) -> str:
        """The problem's name: its JSON file's stem."""
        return self.source.stem

    @property
    def start_cells(self) -> tuple[Cell, ...]:
        """The robots' starts as ``(row, col)``, for the environment's ``starts``."""
        return self.warehouse.cells_of(self.starts)

    def __repr__(self) -> str:
        more = {2023: "", 2024: ", edition=2024",
                2026: f", edition=2026, agent_counter={self.agent_counter}"}[self.edition]
        return (f"Problem(source={str(self.source)!r}, map={self.warehouse!r}, team_size={self.team_size}, "
                f"tasks={self.n_tasks}, strategy={self.strategy!r}, tasks_reveal={self.tasks_reveal}{more})")
