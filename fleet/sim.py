"""The lifelong simulation loop: environment, scheduler (the policy), validation.

This is the loop of the scheduler's lifelong benchmark (the RHCR protocol:
robots start on the home cells, every goal a uniformly random pick endpoint,
throughput = tasks finished per step). The simulation work grows it into the
product (metrics, recordings, order streams).

>>> result = simulate("seed", robots=3, steps=30, tasks="endpoints", starts="random", seed=1)
>>> result.collisions, result.steps
(0, 30)
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from envs.maps import Warehouse, load_map
from envs.warehouse_v0 import parallel_env
from planners.qlearning import QTable, train
from planners.scheduler import LifelongScheduler
from planners.validate import validate_paths

__all__ = ["SimResult", "goal_table", "simulate"]


@dataclass(frozen=True)
class SimResult:
    """What one run did."""

    robots: int
    steps: int
    seed: int
    tasks_completed: int
    throughput: float  # tasks per step
    ms_per_step: float  # scheduler time
    collisions: int
    stalled: bool
    deadlocks_broken: int
    seconds: float
    stats: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


def goal_table(warehouse: Warehouse, tasks: str) -> QTable:
    """The shared Q-table for a task mode: every pick endpoint as a goal, and
    the packaging stations too where tasks visit them."""
    goals = [int(g) for g in warehouse.endpoint_ids]
    if tasks in ("pickpack", "single"):
        goals += [int(s) for s in warehouse.require_stations() if int(s) not in set(goals)]
    return train(warehouse, warehouse.cells_of(goals), mode="sweep", until_optimal=True)


def simulate(
    map: str | Warehouse,
    robots: int,
    steps: int,
    *,
    seed: int = 0,
    tasks: str = "endpoints",
    starts: str = "homes",
    table: QTable | None = None,
    window: int = 32,
    replan: int = 16,
    validate: bool = True,
) -> SimResult:
    """Run the lifelong loop for ``steps`` steps and measure it.

    The plan validator (``planners.validate``, no code shared with the
    scheduler) checks the whole trajectory; a fleet counts as stalled when
    more than half the robots made no progress over the scheduler's stuck
    window at least once (the scheduler then breaks the jam).
    """
    w = load_map(map)
    table = table or goal_table(w, tasks)
    env = parallel_env(map=w, n_robots=robots, tasks=tasks, starts=starts, max_cycles=steps, shelves="block")
    scheduler = LifelongScheduler(w, table, window=window, replan=replan, seed=seed)
    obs, infos = env.reset(seed=seed)
    names = list(env.possible_agents)
    trajectory = [[tuple(int(v) for v in obs[a]["cell"]) for a in names]]
    done = collisions = 0
    planning = 0.0
    t0 = time.perf_counter()
    while env.agents:
        s = time.perf_counter()
        actions = scheduler.act(obs, infos)
        planning += time.perf_counter() - s
        obs, rewards, _, _, infos = env.step(actions)
        done += sum(1 for a in names if infos[a]["tasks_completed"] > 0 and rewards[a] > 0)
        collisions += sum(1 for a in names if infos[a]["collided"])
        trajectory.append([tuple(int(v) for v in obs[a]["cell"]) for a in names])
    seconds = time.perf_counter() - t0
    if validate:
        validate_paths(w, [list(p) for p in zip(*trajectory, strict=True)], names=names)
    n_steps = len(trajectory) - 1
    return SimResult(
        robots=robots,
        steps=n_steps,
        seed=seed,
        tasks_completed=done,
        throughput=done / max(n_steps, 1),
        ms_per_step=1000.0 * planning / max(n_steps, 1),
        collisions=collisions,
        stalled=scheduler.stats["deadlocks"] > 0,
        deadlocks_broken=scheduler.stats["deadlocks"],
        seconds=seconds,
        stats=dict(scheduler.stats),
    )


def _free_flow(warehouse: Warehouse, robots: int) -> float:
    """Robots divided by the mean BFS distance between distinct endpoints."""
    from planners.bfs import distance_table

    ep = warehouse.endpoint_ids
    d = distance_table(warehouse, ep)[:, ep].astype(float)
    np.fill_diagonal(d, np.nan)
    return robots / float(np.nanmean(d))
