"""Fleet metrics: hand-computed cases and consistency with the run they measure."""

from __future__ import annotations

import numpy as np
import pytest

from envs.maps import load_map
from fleet.metrics import FleetMetrics
from fleet.sim import simulate


def test_hand_computed_steps():
    w = load_map("seed")
    m = FleetMetrics(w, ["a", "b"], step_seconds=2.0)
    task = {"goal": (5, 3), "collided": False}
    # step 1: a moves, b waits at (5, 9); step 2: a reaches its goal, b is idle (no task)
    m.observe([(5, 1), (5, 9)], [(5, 2), (5, 9)], {"a": task, "b": task}, {"a": -1.0, "b": -1.0})
    m.observe([(5, 2), (5, 9)], [(5, 3), (5, 9)], {"a": task, "b": {"goal": None, "collided": True}},
              {"a": 100.0, "b": -11.0})
    s = m.summary()
    assert s["tasks_completed"] == 1 and s["steps"] == 2
    assert s["throughput_per_step"] == 0.5 and s["throughput_per_hour"] == pytest.approx(0.5 / 2.0 * 3600)
    assert s["task_time_median"] == 2.0 and s["collisions"] == 1
    assert s["robots"][0] == {"id": "a", "tasks": 1, "moving": 1.0, "waiting": 0.0, "idle": 0.0}
    assert s["robots"][1] == {"id": "b", "tasks": 0, "moving": 0.0, "waiting": 0.5, "idle": 0.5}
    assert s["robot_shares"] == {"moving": 0.5, "waiting": 0.25, "idle": 0.25}
    congestion = np.array(s["congestion"])
    assert congestion.shape == (11, 11) and congestion.sum() == 1 and congestion[5, 9] == 1


@pytest.mark.parametrize("tasks", ["pickpack", "endpoints"])
def test_metrics_agree_with_the_run(tasks):
    r = simulate("seed", robots=5, steps=200, tasks=tasks, starts="random", seed=3)
    m = r.metrics
    assert m["tasks_completed"] == r.tasks_completed == sum(x["tasks"] for x in m["robots"])
    assert m["steps"] == r.steps == 200 and m["collisions"] == r.collisions == 0
    for x in m["robots"]:
        assert x["moving"] + x["waiting"] + x["idle"] == pytest.approx(1.0)
    waits = sum(x["waiting"] for x in m["robots"]) * 200
    assert np.array(m["congestion"]).sum() == pytest.approx(waits)
    assert m["task_time_median"] >= 1 and m["task_time_p95"] >= m["task_time_median"]
    again = simulate("seed", robots=5, steps=200, tasks=tasks, starts="random", seed=3).metrics
    assert {k: v for k, v in again.items() if k != "ms_per_step"} == {k: v for k, v in m.items() if k != "ms_per_step"}
