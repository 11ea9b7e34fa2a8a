"""The policy seam: anything with ``reset(world)`` and ``act(state, deadline)``
plans, and the loop validates, measures and records it; the examples run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fleet
from fleet.envs.errors import FleetError
from fleet.logs import iter_steps
from fleet.observers import Observer

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


class Stay:
    def reset(self, world):
        self.n, self.wait = world.robots, 3 if world.motion == "turn" else 4  # fleet.envs.dynamics' codes

    def act(self, state, deadline):
        return np.full(self.n, self.wait)


class Scripted:
    """Robot 0 walks its ``moves`` and then waits; the others wait."""

    def __init__(self, moves):
        self.moves = list(moves)

    def reset(self, world):
        self.world = world

    def act(self, state, deadline):
        out = np.full(len(state.cells), 4)
        if state.step < len(self.moves):
            out[0] = self.moves[state.step]
        return out


def test_an_outside_policy_is_run_validated_and_recorded(tmp_path):
    """Robot 0 of the seed map walks right three cells; the recording, read
    back with the mcap reader, shows exactly those cells (an oracle that shares
    no code with the policy adapter)."""
    path = tmp_path / "run.mcap"
    config = fleet.RunConfig(robots=2, steps=6, seed=1, tasks="endpoints", record=str(path))
    start = fleet.prepare(config).replace(starts=[(5, 1), (9, 9)])
    result = fleet.simulate(setup=start, policy=Scripted([1, 1, 1]))
    assert result.steps == 6 and result.collisions == 0
    cells = [next(r for r in s.robots if r.id == "robot_0") for s in iter_steps(path)]
    assert [(r.row, r.col) for r in cells] == [(5, 1), (5, 2), (5, 3), (5, 4), (5, 4), (5, 4), (5, 4)]


def test_a_policy_that_drives_into_a_wall_or_a_robot_is_stopped_and_counted():
    config = fleet.RunConfig(robots=2, steps=3, seed=1, tasks="endpoints")
    setup = fleet.prepare(config).replace(starts=[(5, 1), (5, 2)])
    r = fleet.simulate(setup=setup, policy=Scripted([1, 1, 1]))  # robot 1 waits in the way
    assert r.collisions == 3 and r.tasks_completed == 0


@pytest.mark.parametrize(("policy", "message"), [
    (object(), "has no reset\\(world\\) and act\\(state, deadline\\)"),
    (type("Short", (Stay,), {"act": lambda self, s, d: np.zeros(1, int)})(), "expected 3 whole action codes"),
    (type("Bad", (Stay,), {"act": lambda self, s, d: np.full(3, 9)})(), "gave robot 0 \\(robot_0\\) the action 9"),
    (type("Floaty", (Stay,), {"act": lambda self, s, d: np.zeros(3)})(), "float64 of shape \\(3,\\)"),
])
def test_a_policy_mistake_is_one_clear_error(policy, message):
    with pytest.raises(FleetError, match=message):
        fleet.simulate(fleet.RunConfig(robots=3, steps=5), policy=policy)


def test_the_state_a_policy_sees_and_its_deadline():
    seen = []

    class Watch(Stay):
        def act(self, state, deadline):
            seen.append((state, deadline))
            return super().act(state, deadline)

    fleet.simulate(fleet.RunConfig(robots=3, steps=4, motion="turn", tasks="endpoints"), policy=Watch())
    state, deadline = seen[0]
    assert state.cells.shape == (3, 2) and state.goals.shape == (3, 2) and state.headings.shape == (3,)
    assert [s.step for s, _ in seen] == [0, 1, 2, 3] and deadline == float("inf")
    _, deadline = [], None
    fleet.simulate(fleet.RunConfig(robots=3, steps=2, step_budget=0.5), policy=Watch())
    assert seen[-1][1] < float("inf")


def test_an_observer_sees_every_step():
    class Count(Observer):
        def __init__(self):
            self.started = self.ended = False
            self.steps = []

        def start(self, first):
            self.started = first.step == 0

        def step(self, outcome):
            self.steps.append((outcome.step, len(outcome.after)))

        def end(self):
            self.ended = True

    count = Count()
    fleet.simulate(fleet.RunConfig(robots=3, steps=7), observers=[count])
    assert count.started and count.ended and count.steps == [(t, 3) for t in range(1, 8)]


@pytest.mark.parametrize(("script", "expect"), [
    (["greedy_policy.py"], ["greedy:", "fleet's scheduler:", "0 collisions"]),
    (["sizing_sweep.py", "{tmp}/sizing.png"], ["8 robots:", "orders per hour", "plot:"]),
])
def test_the_examples_run(tmp_path, script, expect):
    argv = [a.format(tmp=tmp_path) for a in script]
    proc = subprocess.run([sys.executable, str(EXAMPLES / argv[0]), *argv[1:]], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    for text in expect:
        assert text in proc.stdout, proc.stdout
    if script[0] == "sizing_sweep.py":
        assert (tmp_path / "sizing.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
