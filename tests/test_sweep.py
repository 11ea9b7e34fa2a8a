"""fleet sweep: counts, outputs, a failed run that loses nothing, local and Ray engines agree."""

from __future__ import annotations

import csv
import json

import pytest

from fleet.cli import main
from fleet.config import RunConfig
from fleet.envs.errors import FleetError
from fleet.sweep import SweepSpec, main_sweep, parse_counts, run_sweep


def test_parse_counts():
    assert parse_counts("20,40,...,200") == list(range(20, 201, 20))
    assert parse_counts("0-9") == list(range(10))
    assert parse_counts("1,5,9,5") == [1, 5, 9]
    assert parse_counts("10,25,...,60") == [10, 25, 40, 55, 60]
    for bad in ("a", "20,...", "5,...,9", "", "-3"):
        with pytest.raises(FleetError, match=r"--robots: (cannot read|expected)"):
            parse_counts(bad)


def test_local_sweep_writes_results_and_reports_a_failed_run(tmp_path, capsys):
    out = tmp_path / "sweep"
    # 60 robots do not fit on the seed map's 56 free cells: fleet sweep says so before any run ...
    code = main(["sweep", "--map", "seed", "--robots", "2,4,60", "--seeds", "0-1", "--steps", "60",
                 "--starts", "random", "--out", str(out)])
    text, err = capsys.readouterr()
    assert code == 2 and "n_robots=60 is more than the 56 free cells of seed" in err and not out.exists()
    # ... and a run that fails in its worker all the same is reported, and the others are kept
    spec = SweepSpec(RunConfig(map="seed", steps=60, tasks="endpoints", starts="random"))
    summary, notes = main_sweep(spec, [2, 4, 60], [0, 1], "local", None,
                                out)
    err = "\n".join(notes)
    assert "run robots=60 seed=0 failed: EnvError: n_robots=60 is more than the 56 free cells of seed" in err
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [(r["robots"], r["seed"]) for r in rows] == [("2", "0"), ("2", "1"), ("4", "0"), ("4", "1"),
                                                        ("60", "0"), ("60", "1")]
    assert all(r["error"] == "" for r in rows[:4]) and all(r["collisions"] == "0" for r in rows[:4])
    summary = json.loads((out / "summary.json").read_text())
    sizes = {p["robots"]: p for p in summary["sizes"]}
    assert sizes[2]["runs"] == 2 and sizes[60]["failed"] == 2 and sizes[60]["throughput_median"] is None
    assert sizes[4]["free_flow"] == pytest.approx(2 * sizes[2]["free_flow"])
    assert (out / "throughput.png").stat().st_size > 1000
    assert sizes[60]["runs"] == 0 or sizes[60]["throughput_median"] is None


def test_a_sweep_run_equals_the_same_simulation():
    from fleet.sim import simulate

    spec = SweepSpec(RunConfig(map="seed", steps=80, tasks="endpoints", starts="random"))
    rows = run_sweep(spec, [3], [5], engine="local", workers=1)
    r = simulate(RunConfig(map="seed", robots=3, steps=80, seed=5, tasks="endpoints", starts="random"))
    assert rows[0]["tasks_completed"] == r.tasks_completed and rows[0]["throughput"] == r.throughput


def test_local_and_ray_engines_agree():
    pytest.importorskip("ray", reason="needs Ray: pip install -e '.[test,ray]' (the README's test command)")
    spec = SweepSpec(RunConfig(map="seed", steps=60, tasks="endpoints", starts="random"))
    keys = ("robots", "seed", "tasks_completed", "throughput", "collisions", "moving", "waiting", "idle")
    local = run_sweep(spec, [2, 5], [0, 1], engine="local", workers=2)
    ray_rows = run_sweep(spec, [2, 5], [0, 1], engine="ray", workers=2)
    assert [tuple(r[k] for k in keys) for r in local] == [tuple(r[k] for k in keys) for r in ray_rows]
    assert all(r["error"] == "" for r in local + ray_rows)


def test_pickpack_sweep_reports_orders_and_its_free_flow_bound(tmp_path, capsys):
    import networkx as nx

    from fleet.envs.maps import load_map
    from fleet.sim import simulate
    from tests.oracle import grid_graph

    out = tmp_path / "orders"
    code = main(["sweep", "--map", "seed", "--robots", "2,4", "--seeds", "0-1", "--steps", "150", "--starts", "random",
                 "--tasks", "pickpack", "--order-rate", "500", "--pick-time", "2", "--drop-time", "3",
                 "--out", str(out)])
    text, _ = capsys.readouterr()
    assert code == 0 and "orders/h" in text
    rows = list(csv.DictReader(open(out / "results.csv")))
    r = simulate(RunConfig(map="seed", robots=4, steps=150, seed=1, tasks="pickpack", starts="random", order_rate=500.0,
                           pick_time=2, drop_time=3)).metrics
    row = next(x for x in rows if x["robots"] == "4" and x["seed"] == "1")
    assert int(row["orders_delivered"]) == r["orders_delivered"]
    assert float(row["orders_per_hour"]) == pytest.approx(r["orders_per_hour"])
    sizes = {p["robots"]: p for p in json.loads((out / "summary.json").read_text())["sizes"]}
    per_hour = sorted(float(x["orders_per_hour"]) for x in rows if x["robots"] == "2")
    assert sizes[2]["orders_per_hour_median"] == pytest.approx(sum(per_hour) / 2)
    # free flow: one robot does a pick-to-nearest-station trip per task, plus half the work of an order
    w = load_map("seed")
    g = grid_graph(w.to_text())
    trips = [min(nx.shortest_path_length(g, e, s) for s in w.stations) for e in w.endpoints]
    assert sizes[2]["free_flow"] == pytest.approx(2 / (sum(trips) / len(trips) + (2 + 3) / 2))


def test_a_sweep_without_matplotlib_lists_only_what_it_wrote(tmp_path, capsys, monkeypatch):
    """Without matplotlib there is no plot: the summary says so and does not
    list throughput.png, and an earlier sweep's plot in the folder goes."""
    import sys

    (tmp_path / "throughput.png").write_bytes(b"old")
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now fails
    code = main(["sweep", "--map", "seed", "--robots", "2", "--seeds", "0", "--steps", "20", "--starts", "random",
                 "--out", str(tmp_path)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert f"results in {tmp_path}/results.csv, summary.json\n" in out
    assert "matplotlib is not installed: no throughput.png" in out + err
    assert not (tmp_path / "throughput.png").exists()


def test_the_sweep_plot_reads_as_it_should():
    """Whole fleet sizes on the axis, the waiting panel from 0, waiting and
    the bound in colours of their own, the settings in the title; a pickpack
    sweep draws its order rate as a ceiling and plots orders per hour and the
    95th percentile cycle time."""
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.colors as mcolors
    import matplotlib.pyplot as plt

    from fleet.sweep import throughput_figure

    sizes = [{"robots": n, "throughput_min": 0.1 * n, "throughput_max": 0.2 * n, "throughput_median": 0.15 * n,
              "free_flow": 0.3 * n, "waiting_share": 0.05 * n, "orders_per_hour_median": 50.0 * n,
              "order_cycle_time_p95_s_median": 30.0 + n} for n in (2, 4, 6)]
    meta = {"map": "seed", "tasks": "pickpack", "starts": "random", "steps": 200, "seeds": [0, 1, 2],
            "order_rate": 720.0}
    fig = throughput_figure(plt, sizes, {"knee": None}, meta)
    ax1, ax2, ax3 = fig.axes[:3]
    assert ax3.get_xticks().tolist() == [2, 4, 6]
    assert ax2.get_ylim()[0] == 0 and ax1.get_ylim()[0] == 0
    assert "pickpack tasks, random starts, 200 steps, 3 seeds" in ax1.get_title()
    colours = {ln.get_label(): mcolors.to_hex(ln.get_color()) for ln in ax1.get_lines()}
    waiting = mcolors.to_hex(ax2.get_lines()[0].get_color())
    assert waiting != colours["free-flow bound"] and colours["free-flow bound"] != colours["throughput (median)"]
    ceiling = [ln for ln in ax1.get_lines() if ln.get_label().startswith("order rate")]
    assert ceiling and ceiling[0].get_ydata()[0] == pytest.approx(2 * 720 / 3600)
    assert ax3.get_lines()[0].get_ydata().tolist() == [100.0, 200.0, 300.0]
    assert fig.axes[3].get_lines()[0].get_ydata().tolist() == [32.0, 34.0, 36.0]  # the cycle time's own axis
    plt.close(fig)
