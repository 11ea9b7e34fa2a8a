"""The lifelong scheduler in the loop, against a trajectory checker written here.

Each run goes through the PettingZoo environment with the loop's
``fleet.sim.SchedulerPolicy``; the checker below shares no code with the
scheduler or with ``fleet.planners.validate``. The one-shot scheduler's tests are
in ``tests/test_oneshot.py``, the compiled kernels' in ``tests/test_lifelong.py``.
"""

from __future__ import annotations

import itertools
from importlib import resources

import pytest

from fleet.config import RunConfig
from fleet.envs.generate import kiva_layout, kiva_text
from fleet.envs.maps import Warehouse, load_map
from fleet.envs.warehouse_v0 import parallel_env
from fleet.planners.scheduler import LifelongScheduler
from fleet.sim import SchedulerPolicy, goal_table, simulate
from tests.oracle import passable_cells

SEED_TEXT = resources.files("fleet.envs").joinpath("data", "seed.map").read_text()

Cell = tuple[int, int]


def check_trajectory(text: str, trajectory: list[list[Cell]]) -> None:
    """A checker of its own (not fleet.planners.validate): every robot on a passable
    cell of the text, moving at most one cell per step, no two in one cell,
    no two exchanging cells."""
    free = set(passable_cells(text))
    for t, cells in enumerate(trajectory):
        assert all(c in free for c in cells), t
        assert len(set(cells)) == len(cells), f"vertex conflict at t={t}"
        if t == 0:
            continue
        before = trajectory[t - 1]
        where = {c: i for i, c in enumerate(before)}
        for i, (a, b) in enumerate(zip(before, cells, strict=True)):
            assert abs(a[0] - b[0]) + abs(a[1] - b[1]) <= 1, f"robot {i} jumps at t={t}"
            j = where.get(b)
            assert not (a != b and j is not None and j != i and cells[j] == a), f"swap at t={t}"


def run_lifelong(w: Warehouse, robots: int, steps: int, seed: int, starts: str):
    """The lifelong loop as ``fleet.sim.simulate`` runs it, keeping what it
    hides: the trajectory and the steps at which each robot finished a task."""
    env = parallel_env(map=w, n_robots=robots, tasks="endpoints", starts=starts, max_cycles=steps, shelves="block")
    scheduler = LifelongScheduler(w, goal_table(w, "endpoints"), seed=seed)
    obs, infos = env.reset(seed=seed)
    names = list(env.possible_agents)
    trajectory = [[tuple(int(v) for v in obs[a]["cell"]) for a in names]]
    finished: dict[str, list[int]] = {a: [] for a in names}
    collided = 0
    policy = SchedulerPolicy(w, scheduler, names)
    while env.agents:
        obs, rewards, _, _, infos = env.step(policy.env_actions(env))
        t = len(trajectory)
        for a in names:
            if rewards[a] > 0:
                finished[a].append(t)
            collided += bool(infos[a]["collided"])
        trajectory.append([tuple(int(v) for v in obs[a]["cell"]) for a in names])
    return trajectory, finished, collided


def longest_wait(finished: list[int], steps: int) -> int:
    """The longest stretch of steps without a finished task, from t=0 to the end."""
    marks = [0, *finished, steps]
    return max(b - a for a, b in itertools.pairwise(marks))


KIVA = kiva_layout(blocks=(3, 2), shelf=(1, 6))
TEXTS = {"seed": SEED_TEXT, KIVA.name: kiva_text(blocks=(3, 2), shelf=(1, 6))}
RUNS = {  # map, robots, seed, starts
    "seed-0": ("seed", 6, 0, "random"),
    "seed-1": ("seed", 6, 1, "random"),
    "seed-2": ("seed", 6, 2, "random"),
    "seed-3": ("seed", 6, 3, "random"),
    "kiva-0": (KIVA, 12, 0, "homes"),
    "kiva-1": (KIVA, 12, 1, "homes"),
}
STEPS = 300


@pytest.mark.parametrize("run", list(RUNS))
def test_lifelong_runs_without_collisions(run):
    spec, robots, seed, starts = RUNS[run]
    w = load_map(spec)
    trajectory, finished, collided = run_lifelong(w, robots, STEPS, seed, starts)
    assert len(trajectory) == STEPS + 1
    assert collided == 0
    check_trajectory(TEXTS[w.name], trajectory)
    # simulate() runs the same loop and validates it with fleet.planners.validate
    result = simulate(RunConfig(map=spec, robots=robots, steps=STEPS, tasks="endpoints", starts=starts, seed=seed))
    assert result.collisions == 0 and result.steps == STEPS
    assert result.tasks_completed == sum(len(f) for f in finished.values())
    # every robot finishes tasks
    assert all(len(f) >= 1 for f in finished.values()), {a: len(f) for a, f in finished.items()}


@pytest.mark.parametrize(
    "run",
    list(RUNS),
)
def test_lifelong_no_robot_waits_long_for_a_task(run):
    """The fleet is never stalled: every robot finishes a task in every 150
    steps (the seed map's longest route is 20 steps, the layout's 31)."""
    spec, robots, seed, starts = RUNS[run]
    _, finished, _ = run_lifelong(load_map(spec), robots, STEPS, seed, starts)
    waits = {a: longest_wait(f, STEPS) for a, f in finished.items()}
    assert max(waits.values()) <= 150, waits



def test_lifelong_dead_end_standoff_is_broken():
    """Regression for the starving runs, reduced: robot 0 in the dead end (9, 10)
    of the seed map must get out past robot 1, which waits at (9, 9) to enter
    (9, 10); two more robots shuttle along rows 1 and 7 (making progress, so
    the fleet never counts as stuck)."""
    w = load_map("seed")
    table = goal_table(w, "endpoints")
    cid = w.cell_id
    shuttle = {2: [cid((1, 1)), cid((1, 9))], 3: [cid((7, 1)), cid((7, 9))]}
    for seed in (0, 2):  # seeds whose tie-breaking gives robot 1 the higher priority
        scheduler = LifelongScheduler(w, table, seed=seed)
        cells = [cid((9, 10)), cid((9, 9)), cid((1, 1)), cid((7, 1))]
        goals = [cid((7, 5)), cid((9, 10)), shuttle[2][1], shuttle[3][1]]
        left = False
        for _ in range(150):
            cells = scheduler.step(cells, goals)
            left = left or cells[0] != cid((9, 10))
            for i in (2, 3):
                if cells[i] == goals[i]:
                    goals[i] = shuttle[i][0] if goals[i] == shuttle[i][1] else shuttle[i][1]
        assert left, f"seed {seed}: robot 0 never left (9, 10) in 150 steps"


def test_lifelong_is_deterministic():
    for spec, robots, seed, starts in (RUNS["seed-2"], RUNS["kiva-0"]):
        w = load_map(spec)
        first = run_lifelong(w, robots, 120, seed, starts)
        assert run_lifelong(w, robots, 120, seed, starts) == first
        a = simulate(RunConfig(map=spec, robots=robots, steps=120, tasks="endpoints", starts=starts, seed=seed))
        b = simulate(RunConfig(map=spec, robots=robots, steps=120, tasks="endpoints", starts=starts, seed=seed))
        assert (a.tasks_completed, a.stats) == (b.tasks_completed, b.stats)
    # and another seed gives another rollout
    w = load_map("seed")
    assert run_lifelong(w, 6, 120, 2, "random")[0] != run_lifelong(w, 6, 120, 3, "random")[0]

