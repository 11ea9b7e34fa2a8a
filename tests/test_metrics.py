"""Fleet metrics: hand-computed cases and consistency with the run they measure."""

from __future__ import annotations

import numpy as np
import pytest

from fleet.config import RunConfig
from fleet.envs.maps import load_map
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
    assert s["robots"][0] == {"id": "a", "tasks": 1, "moving": 1.0, "waiting": 0.0, "working": 0.0, "idle": 0.0}
    assert s["robots"][1] == {"id": "b", "tasks": 0, "moving": 0.0, "waiting": 0.5, "working": 0.0, "idle": 0.5}
    assert s["robot_shares"] == {"moving": 0.5, "waiting": 0.25, "working": 0.0, "idle": 0.25}
    congestion = np.array(s["congestion"])
    assert congestion.shape == (11, 11) and congestion.sum() == 1 and congestion[5, 9] == 1


@pytest.mark.parametrize("tasks", ["pickpack", "endpoints"])
def test_metrics_agree_with_the_run(tasks):
    r = simulate(RunConfig(map="seed", robots=5, steps=200, tasks=tasks, starts="random", seed=3))
    m = r.metrics
    assert m["tasks_completed"] == r.tasks_completed == sum(x["tasks"] for x in m["robots"])
    assert m["steps"] == r.steps == 200 and m["collisions"] == r.collisions == 0
    for x in m["robots"]:
        assert x["moving"] + x["waiting"] + x["working"] + x["idle"] == pytest.approx(1.0)
    waits = sum(x["waiting"] for x in m["robots"]) * 200
    assert np.array(m["congestion"]).sum() == pytest.approx(waits)
    assert m["task_time_median"] >= 1 and m["task_time_p95"] >= m["task_time_median"]
    again = simulate(RunConfig(map="seed", robots=5, steps=200, tasks=tasks, starts="random", seed=3)).metrics
    timing = ("ms_per_step", "ms_per_step_max", "ms_per_step_p99", "steps_over_1s")
    assert {k: v for k, v in again.items() if k not in timing} == {k: v for k, v in m.items() if k not in timing}


def test_station_queue_by_hand():
    """One station, (0, 5): a robot dropping there, two bound for it waiting
    behind, one bound for it moving (not queued), one waiting for a pick."""
    w = load_map("seed")
    names = ["a", "b", "c", "d", "e"]
    m = FleetMetrics(w, names)
    before = [(0, 5), (1, 5), (1, 4), (2, 1), (7, 1)]
    after = [(0, 5), (1, 5), (1, 4), (3, 1), (7, 1)]
    infos = {
        "a": {"goal": (0, 5), "phase": "dropping", "busy": 3, "collided": False},
        "b": {"goal": (0, 5), "phase": "to_station", "busy": 0, "collided": False},
        "c": {"goal": (0, 5), "phase": "to_station", "busy": 0, "collided": False},
        "d": {"goal": (0, 5), "phase": "to_station", "busy": 0, "collided": False},
        "e": {"goal": (7, 3), "phase": "to_pick", "busy": 0, "collided": False},
    }
    m.observe(before, after, infos, {})
    infos["a"] = {"goal": (3, 3), "phase": "to_pick", "busy": 0, "collided": False}  # done, not yet out
    m.observe(after, after, infos, {})
    s = m.summary()
    assert s["stations"] == [{"cell": [0, 5], "busy": 0.5, "queue_mean": 1.0, "queue_max": 2}]
    assert s["station_queue_mean"] == 1.0 and s["station_queue_max"] == 2
    assert s["robots"][0]["working"] == 0.5 and s["robots"][0]["waiting"] == 0.5


def test_the_heatmap_marks_stations_and_homes_and_its_colour_bar_is_the_maps_height():
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fleet.envs.maps import parse_map
    from fleet.metrics import heatmap_figure

    text = "P....\n.@@@.\n....r\n"  # a station at (0, 0), a home at (2, 4)
    w = parse_map(text)
    fig = heatmap_figure(w, np.arange(w.height * w.width, dtype=float).reshape(w.shape))
    fig.canvas.draw()
    ax, cax = fig.axes
    marks = {c.get_label(): c.get_offsets().tolist() for c in ax.collections}
    assert marks == {"packaging station": [[0.0, 0.0]], "robot home": [[4.0, 2.0]]}  # (x = col, y = row)
    assert abs(ax.get_position().height - cax.get_position().height) < 1e-9
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["packaging station", "robot home"]
    plt.close(fig)


def test_the_share_of_driving_empty_is_what_the_recording_shows(tmp_path):
    """Robot-steps that moved on the way to a pick (phase to_pick, or picking on
    arrival), counted from the MCAP recording read back: an oracle that shares
    no code with the metrics."""
    from fleet.logs import iter_steps

    path = tmp_path / "run.mcap"
    r = simulate(RunConfig(robots=5, steps=150, seed=2, order_rate=900.0, record=str(path)))
    steps = list(iter_steps(path))
    moved_empty = 0
    for prev, now in zip(steps, steps[1:], strict=False):
        where = {b.id: (b.row, b.col) for b in prev.robots}
        moved_empty += sum(1 for b in now.robots if (b.row, b.col) != where[b.id] and b.phase in ("to_pick", "picking"))
    assert moved_empty > 0
    assert r.metrics["driving_empty_share"] == pytest.approx(moved_empty / (150 * 5))
    assert 0 < r.metrics["driving_empty_share"] < r.metrics["robot_shares"]["moving"]
