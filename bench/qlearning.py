"""Benchmark: the project's Q-learning against the seed tutorial's own training loop.

What it measures, in one run:

1. Seed map (11 x 11, built in). The baseline is the tutorial's pure-Python
   loop, rebuilt here as the tutorial writes it (numpy ``q_values``, the
   ``rewards`` table from its ``aisles`` dict, ``is_terminal_state``,
   ``get_starting_location``, ``get_next_action``, ``get_next_location``, the TD
   update with learning rate 0.9 and discount 0.9), with a seeded
   ``np.random.default_rng`` in place of the global ``np.random``. Figures:
   the time the loop needs until all 56 aisle cells' greedy routes
   (``get_shortest_path``) are shortest (checked every 10 episodes, the check
   not timed, up to 20,000 episodes), the episodes that took, the plain
   1000-episode time and the share of cells on a shortest route after those
   1000 episodes. Against it: ``fleet.planners.qlearning.train(load_map("seed"),
   mode="sweep", until_optimal=True)`` (and ``mode="tutorial"``), timed
   around the whole call. Medians (min, max) over ``--runs`` seeds.
   Targets: 100 % shortest routes, baseline median / project median >= 20.
2. ``kiva-33x46.map``: one table to all 480 pick endpoints (sweep mode,
   until optimal). Targets: <= 2 s, <= 50 MB, 100 % shortest.
3. ``warehouse-20-40-10-2-1.map`` (123 x 321) with 8 packaging stations on
   its left and right edges. Target: <= 10 s, 100 % shortest; plus the time
   ``fleet.envs.maps.read_map`` takes to load it (target: under 0.5 s).

Every route length is checked against networkx BFS on a 4-neighbour graph
built straight from the map text, not through the project's own code. A
route that is not shortest is a correctness failure: the script prints it and
exits 1. A missed target is reported as MISSED with its figure, and the
script still exits 0.

Needs: numpy and networkx; parts 2 and 3 need ``../shared/maps/`` beside the
repository (they are skipped, with a message, when it is absent).

Run from the repository root::

    python bench/qlearning.py              # 15 seeds, a table
    python bench/qlearning.py --runs 5     # fewer seeds
    python bench/qlearning.py --json       # every figure as one JSON object
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
from _oracle import grid_graph, map_rows  # bench/ is on sys.path when a script in it runs
from _report import add_markdown, finish, print_verdicts  # bench/ is on sys.path when a script in it runs

from fleet.envs.maps import Cell, Warehouse, load_map, read_map
from fleet.planners.qlearning import QTable, RouteError, train

MAPS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "maps"
SEED_GOAL: Cell = (0, 5)
CHECK_EVERY = 10  # baseline episodes between shortest-route checks
TUTORIAL_EPISODES = 1000
MAX_EPISODES = 20_000
RATIO_TARGET = 20.0
KIVA_SECONDS, KIVA_MB = 2.0, 50.0
BIG_SECONDS, READ_SECONDS = 10.0, 0.5
REPEATS = 3  # runs per figure on the shared maps


class CorrectnessError(Exception):
    """A route that is not shortest, or a map that is not what the benchmark expects."""


# ------------------------------------------------------------------ oracle
def bfs_table(graph: nx.Graph, w: Warehouse, goals: list[Cell]) -> np.ndarray:
    """``(len(goals), n_cells)`` BFS distances, columns indexed by the project's
    ``w.index[r, c]``; -1 where a cell cannot reach the goal."""
    out = np.full((len(goals), w.n_cells), -1, dtype=np.int64)
    for i, goal in enumerate(goals):
        dist = nx.single_source_shortest_path_length(graph, goal)
        cells = np.array(list(dist.keys()), dtype=np.int64).reshape(-1, 2)
        ids = w.index[cells[:, 0], cells[:, 1]]
        if (ids < 0).any():
            raise CorrectnessError(f"{w.name}: the map text and the project disagree on which cells are passable")
        out[i, ids] = np.fromiter(dist.values(), dtype=np.int64, count=len(dist))
    if graph.number_of_nodes() != w.n_cells:
        raise CorrectnessError(f"{w.name}: {graph.number_of_nodes()} passable cells in the text, {w.n_cells} parsed")
    return out


def check_steps(table: QTable, bfs: np.ndarray, what: str) -> float:
    """Compare every (goal, cell) greedy route length with BFS; raise on any
    difference; return the share of shortest routes (1.0)."""
    steps = np.asarray(table.steps, dtype=np.int64)
    wrong = np.argwhere(steps != bfs)
    if wrong.size:
        gi, cid = (int(x) for x in wrong[0])
        w = table.warehouse
        raise CorrectnessError(
            f"{what}: {len(wrong)} of {steps.size} greedy routes are not shortest; e.g. from "
            f"{w.cell(cid)} to {w.cell(int(table.goal_ids[gi]))}: {steps[gi, cid]} steps, BFS says {bfs[gi, cid]}"
        )
    return 1.0


def med(xs: list[float]) -> dict[str, float]:
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs)}


def timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


# --------------------------------------------------------------- baseline
class Tutorial:
    """The tutorial's environment and training loop, as it writes them.

    The helpers are closures over the tutorial's arrays (as fast to reach as
    the tutorial's module globals); ``rng`` replaces ``np.random``:
    ``np.random.randint(n)`` -> ``rng.integers(n)``, ``np.random.random()`` ->
    ``rng.random()``.
    """

    def __init__(self, seed: int) -> None:
        rng = np.random.default_rng(seed)
        environment_rows = 11
        environment_columns = 11
        q_values = np.zeros((environment_rows, environment_columns, 4))
        actions = ["up", "right", "down", "left"]
        rewards = np.full((environment_rows, environment_columns), -100.0)
        rewards[0, 5] = 100.0
        aisles = {}
        aisles[1] = [i for i in range(1, 10)]
        aisles[2] = [1, 7, 9]
        aisles[3] = [i for i in range(1, 8)]
        aisles[3].append(9)
        aisles[4] = [3, 7]
        aisles[5] = [i for i in range(11)]
        aisles[6] = [5]
        aisles[7] = [i for i in range(1, 10)]
        aisles[8] = [3, 7]
        aisles[9] = [i for i in range(11)]
        for row_index in range(1, 10):
            for column_index in aisles[row_index]:
                rewards[row_index, column_index] = -1.0

        def is_terminal_state(current_row_index: int, current_column_index: int) -> bool:
            if rewards[current_row_index, current_column_index] == -1.0:
                return False
            else:
                return True

        def get_starting_location() -> tuple[int, int]:
            current_row_index = rng.integers(environment_rows)
            current_column_index = rng.integers(environment_columns)
            while is_terminal_state(current_row_index, current_column_index):
                current_row_index = rng.integers(environment_rows)
                current_column_index = rng.integers(environment_columns)
            return current_row_index, current_column_index

        def get_next_action(current_row_index: int, current_column_index: int, epsilon: float) -> int:
            if rng.random() < epsilon:
                return np.argmax(q_values[current_row_index, current_column_index])
            else:
                return rng.integers(4)

        def get_next_location(current_row_index: int, current_column_index: int, action_index: int) -> tuple[int, int]:
            new_row_index = current_row_index
            new_column_index = current_column_index
            if actions[action_index] == "up" and current_row_index > 0:
                new_row_index -= 1
            elif actions[action_index] == "right" and current_column_index < environment_columns - 1:
                new_column_index += 1
            elif actions[action_index] == "down" and current_row_index < environment_rows - 1:
                new_row_index += 1
            elif actions[action_index] == "left" and current_column_index > 0:
                new_column_index -= 1
            return new_row_index, new_column_index

        def get_shortest_path(start_row_index: int, start_column_index: int, cap: int = 121) -> list[list[int]]:
            # The tutorial's, capped at ``cap`` steps so that a looping route ends.
            # It calls get_next_action(r, c, 1.), always the argmax but drawing
            # one random number; the check takes the argmax without drawing, so
            # that checking does not shift the training stream.
            if is_terminal_state(start_row_index, start_column_index):
                return []
            current_row_index, current_column_index = start_row_index, start_column_index
            shortest_path = [[current_row_index, current_column_index]]
            while not is_terminal_state(current_row_index, current_column_index) and len(shortest_path) <= cap:
                action_index = np.argmax(q_values[current_row_index, current_column_index])
                current_row_index, current_column_index = get_next_location(
                    current_row_index, current_column_index, action_index
                )
                shortest_path.append([current_row_index, current_column_index])
            return shortest_path

        def run_episodes(count: int) -> None:
            epsilon = 0.9
            discount_factor = 0.9
            learning_rate = 0.9
            for _episode in range(count):
                row_index, column_index = get_starting_location()
                while not is_terminal_state(row_index, column_index):
                    action_index = get_next_action(row_index, column_index, epsilon)
                    old_row_index, old_column_index = row_index, column_index
                    row_index, column_index = get_next_location(row_index, column_index, action_index)
                    reward = rewards[row_index, column_index]
                    old_q_value = q_values[old_row_index, old_column_index, action_index]
                    temporal_difference = (
                        reward + (discount_factor * np.max(q_values[row_index, column_index])) - old_q_value
                    )
                    new_q_value = old_q_value + (learning_rate * temporal_difference)
                    q_values[old_row_index, old_column_index, action_index] = new_q_value

        self.rewards = rewards
        self.run_episodes = run_episodes
        self.get_shortest_path = get_shortest_path

    def shortest_share(self, bfs: dict[Cell, int]) -> float:
        """Share of aisle cells whose greedy route ends at the goal in BFS steps."""
        good = 0
        for (r, c), d in bfs.items():
            path = self.get_shortest_path(r, c)
            good += tuple(path[-1]) == SEED_GOAL and len(path) - 1 == d
        return good / len(bfs)


def run_baseline(seed: int, bfs: dict[Cell, int]) -> dict[str, Any]:
    """Time to 100 % shortest routes (checks not timed), then the plain 1000 episodes."""
    tut = Tutorial(seed)
    seconds, episodes, share = 0.0, 0, 0.0
    while episodes < MAX_EPISODES:
        dt, _ = timed(lambda t=tut: t.run_episodes(CHECK_EVERY))
        seconds += dt
        episodes += CHECK_EVERY
        share = tut.shortest_share(bfs)
        if share == 1.0:
            break
    plain = Tutorial(seed)
    plain_seconds, _ = timed(lambda: plain.run_episodes(TUTORIAL_EPISODES))
    return {
        "seconds_to_optimal": seconds,
        "episodes_to_optimal": episodes,
        "reached": share == 1.0,
        "share_at_stop": share,
        "seconds_1000": plain_seconds,
        "share_after_1000": plain.shortest_share(bfs),
    }


# ------------------------------------------------------------------ parts
def part_seed(runs: int) -> dict[str, Any]:
    text = resources.files("fleet.envs").joinpath("data", "seed.map").read_text(encoding="utf-8")
    graph = grid_graph(text)
    dist = nx.single_source_shortest_path_length(graph, SEED_GOAL)
    bfs = {cell: d for cell, d in dist.items() if cell != SEED_GOAL}
    rewards = Tutorial(0).rewards
    if len(bfs) != 56 or sorted(bfs) != sorted(map(tuple, np.argwhere(rewards == -1.0).tolist())):
        raise CorrectnessError("the tutorial's aisles and envs/data/seed.map disagree")

    train(load_map("seed"), mode="sweep", until_optimal=True)  # warm-up: imports, first-call caches
    base: list[dict[str, Any]] = []
    ours: dict[str, list[float]] = {"sweep": [], "tutorial": []}
    ours_units: dict[str, list[int]] = {"sweep": [], "tutorial": []}
    # Where the sweep's time goes (for reading the ratio, not for the target).
    parts: dict[str, list[float]] = {"load_map": [], "train_only": [], "learning_loop": []}
    # Two phases, each timed in its own steady state: the tutorial loop for
    # every seed, then the project for every seed. A project call made right
    # after the tutorial loop finds the caches cold and takes ~0.5 ms more; it
    # is timed too and reported (for information) as "cold".
    cold: list[float] = []
    for seed in range(runs):
        base.append(run_baseline(seed, bfs))
        cold.append(timed(lambda s=seed: train(load_map("seed"), mode="sweep", until_optimal=True, seed=s))[0])
    for seed in range(runs):
        for mode in ours:
            dt, table = timed(lambda m=mode, s=seed: train(load_map("seed"), mode=m, until_optimal=True, seed=s))
            for cell, d in bfs.items():
                n = len(table.route_to(cell)) - 1
                if n != d:
                    raise CorrectnessError(f"seed map, {mode=}, {seed=}: route from {cell} has {n} steps, BFS {d}")
            ours[mode].append(dt)
            ours_units[mode].append(int(table.stats["sweeps" if mode == "sweep" else "episodes"]))
        dt_load, w = timed(lambda: load_map("seed"))
        dt_train, table = timed(lambda s=seed, w=w: train(w, mode="sweep", until_optimal=True, seed=s))
        parts["load_map"].append(dt_load)
        parts["train_only"].append(dt_train)
        parts["learning_loop"].append(float(table.stats["seconds"]))

    b_time = med([b["seconds_to_optimal"] for b in base])
    o_time = med(ours["sweep"])
    return {
        "runs": runs,
        "seeds": list(range(runs)),
        "baseline": {
            "seconds_to_optimal": b_time,
            "episodes_to_optimal": med([b["episodes_to_optimal"] for b in base]),
            "seeds_reaching_100pct": sum(b["reached"] for b in base),
            "seeds_over_1000_episodes": sum(b["episodes_to_optimal"] > TUTORIAL_EPISODES for b in base),
            "share_at_stop": med([b["share_at_stop"] for b in base]),
            "seconds_1000_episodes": med([b["seconds_1000"] for b in base]),
            "share_after_1000_episodes": med([b["share_after_1000"] for b in base]),
            "seeds_short_of_100pct_after_1000": sum(b["share_after_1000"] < 1.0 for b in base),
            "per_seed": base,
        },
        "project_sweep": {
            "seconds": o_time,
            "sweeps": med(ours_units["sweep"]),
            "share_shortest": 1.0,
            "breakdown_seconds": {k: med(v) for k, v in parts.items()},
            "cold_seconds": med(cold),
        },
        "project_tutorial": {
            "seconds": med(ours["tutorial"]),
            "episodes": med(ours_units["tutorial"]),
            "share_shortest": 1.0,
        },
        "ratio": b_time["median"] / o_time["median"],
        "ratio_tutorial_mode": b_time["median"] / statistics.median(ours["tutorial"]),
        "ratio_cold": b_time["median"] / statistics.median(cold),
        "ratio_train_only": b_time["median"] / statistics.median(parts["train_only"]),
        "ratio_learning_loop": b_time["median"] / statistics.median(parts["learning_loop"]),
    }


def part_kiva() -> dict[str, Any]:
    path = MAPS_DIR / "kiva-33x46.map"
    text = path.read_text(encoding="utf-8")
    w = read_map(path)
    endpoints = [(r, c) for r, row in enumerate(map_rows(text)) for c, ch in enumerate(row) if ch == "e"]
    secs, table = [], None
    for _ in range(REPEATS):
        dt, table = timed(lambda: train(w, "endpoints", mode="sweep", until_optimal=True))
        secs.append(dt)
    assert table is not None
    goals = [w.cell(int(g)) for g in table.goal_ids]
    if sorted(goals) != sorted(endpoints) or len(goals) != 480:
        raise CorrectnessError(f"kiva: the table has {len(goals)} goals, the map text {len(endpoints)} endpoints")
    share = check_steps(table, bfs_table(grid_graph(text), w, goals), "kiva-33x46")
    return {
        "goals": len(goals),
        "cells": w.n_cells,
        "seconds": med(secs),
        "mb": table.q.nbytes / 1e6,
        "dtype": table.hyper.dtype,
        "discount": table.hyper.discount,
        "sweeps": int(table.stats["sweeps"]),
        "share_shortest": share,
    }


def stations_for(w: Warehouse) -> list[Cell]:
    """4 stations on column 1 and 4 on column width - 2, moved down past shelves."""
    h = w.height
    cells: list[Cell] = []
    for col in (1, w.width - 2):
        for row in np.linspace(2, h - 3, 4).astype(int):
            r = int(row)
            while w.index[r, col] < 0:
                r += 1
            cells.append((r, col))
    return cells


def part_big() -> dict[str, Any]:
    path = MAPS_DIR / "warehouse-20-40-10-2-1.map"
    text = path.read_text(encoding="utf-8")
    reads = []
    for _ in range(REPEATS):
        dt, w = timed(lambda: read_map(path))
        reads.append(dt)
    stations = stations_for(w)
    ws = w.with_stations(stations)
    secs, table = [], None
    for _ in range(REPEATS):
        dt, table = timed(lambda: train(ws, mode="sweep", until_optimal=True))
        secs.append(dt)
    assert table is not None
    goals = [ws.cell(int(g)) for g in table.goal_ids]
    if sorted(goals) != sorted(stations):
        raise CorrectnessError(f"warehouse: the table's goals {goals} are not the stations {stations}")
    bfs = bfs_table(grid_graph(text), ws, goals)
    share = check_steps(table, bfs, "warehouse-20-40-10-2-1")
    return {
        "shape": list(ws.shape),
        "cells": ws.n_cells,
        "stations": [list(s) for s in stations],
        "read_seconds": med(reads),
        "seconds": med(secs),
        "discount": table.hyper.discount,
        "dtype": table.hyper.dtype,
        "sweeps": int(table.stats["sweeps"]),
        "longest_route": int(bfs.max()),
        "longest_route_to_nearest_station": int(bfs.min(axis=0).max()),
        "share_shortest": share,
    }


# ---------------------------------------------------------------- report
def targets(res: dict[str, Any]) -> list[tuple[str, bool, str]]:
    """(name, met, figure) for every target."""
    out: list[tuple[str, bool, str]] = []
    s = res["seed"]
    out.append(("seed: 100 % shortest", s["project_sweep"]["share_shortest"] == 1.0, "100 %"))
    out.append((f"seed: ratio >= {RATIO_TARGET:g}", s["ratio"] >= RATIO_TARGET, f"{s['ratio']:.0f}x"))
    if "kiva" in res:
        k = res["kiva"]
        out.append(
            (f"kiva: <= {KIVA_SECONDS:g} s", k["seconds"]["median"] <= KIVA_SECONDS, f"{k['seconds']['median']:.2f} s")
        )
        out.append((f"kiva: <= {KIVA_MB:g} MB", k["mb"] <= KIVA_MB, f"{k['mb']:.1f} MB"))
        out.append(("kiva: 100 % shortest", k["share_shortest"] == 1.0, "100 %"))
    if "warehouse" in res:
        b = res["warehouse"]
        out.append(
            (
                f"warehouse: <= {BIG_SECONDS:g} s",
                b["seconds"]["median"] <= BIG_SECONDS,
                f"{b['seconds']['median']:.2f} s",
            )
        )
        out.append(("warehouse: 100 % shortest", b["share_shortest"] == 1.0, "100 %"))
        rs = b["read_seconds"]["median"]
        out.append((f"warehouse: read_map < {READ_SECONDS:g} s", rs < READ_SECONDS, f"{rs * 1e3:.1f} ms"))
    return out


def _s(x: dict[str, float], scale: float = 1.0, unit: str = "s", fmt: str = ".3f") -> str:
    return f"{x['median'] * scale:{fmt}} {unit} ({x['min'] * scale:{fmt}}..{x['max'] * scale:{fmt}})"


def print_table(res: dict[str, Any]) -> None:
    rows: list[tuple[str, str, str, str]] = []
    s, b = res["seed"], res["seed"]["baseline"]
    n = s["runs"]
    rows.append((f"1. seed map 11x11, 56 aisle cells, {n} seeds, median (min..max)", "", "", ""))
    rows.append(
        (
            "time to 100 % shortest: tutorial loop vs train(load_map('seed'), mode='sweep')",
            _s(b["seconds_to_optimal"]),
            _s(s["project_sweep"]["seconds"], 1e3, "ms", ".2f"),
            "",
        )
    )
    bd = s["project_sweep"]["breakdown_seconds"]
    rows.append(
        (
            "  sweep, same call made right after the tutorial loop (cold caches)",
            "",
            _s(s["project_sweep"]["cold_seconds"], 1e3, "ms", ".2f"),
            "",
        )
    )
    rows.append(("  sweep, split: load_map('seed')", "", _s(bd["load_map"], 1e3, "ms", ".2f"), ""))
    rows.append(("  sweep, split: train() on a loaded map", "", _s(bd["train_only"], 1e3, "ms", ".2f"), ""))
    rows.append(
        ("  sweep, split: learning loop (table.stats['seconds'])", "", _s(bd["learning_loop"], 1e3, "ms", ".2f"), "")
    )
    rows.append(
        (
            "  ... vs mode=tutorial (the tutorial's algorithm, project code)",
            "",
            _s(s["project_tutorial"]["seconds"], 1e3, "ms", ".2f"),
            "",
        )
    )
    rows.append(
        (
            "episodes / sweeps to 100 %",
            _s(b["episodes_to_optimal"], unit="ep", fmt=".0f"),
            _s(s["project_sweep"]["sweeps"], unit="sweeps", fmt=".0f"),
            "",
        )
    )
    rows.append(
        (
            "  ... mode=tutorial episodes (checked every 25)",
            "",
            _s(s["project_tutorial"]["episodes"], unit="ep", fmt=".0f"),
            "",
        )
    )
    rows.append(
        (
            "seeds needing > 1000 episodes (the tutorial stops at 1000)",
            f"{b['seeds_over_1000_episodes']} of {n}",
            "",
            "",
        )
    )
    rows.append(
        ("seeds reaching 100 % within 20,000 episodes", f"{b['seeds_reaching_100pct']} of {n}", f"{n} of {n}", "")
    )
    rows.append(("tutorial's plain 1000 episodes: time", _s(b["seconds_1000_episodes"]), "", "(issue: ~0.07 s)"))
    share = b["share_after_1000_episodes"]
    rows.append(
        (
            "  ... shortest routes after 1000 episodes",
            f"{share['median']:.1%} ({share['min']:.1%}..{share['max']:.1%})",
            "",
            "",
        )
    )
    rows.append(
        ("  ... seeds short of 100 % after 1000 episodes", f"{b['seeds_short_of_100pct_after_1000']} of {n}", "", "")
    )
    rows.append(("shortest routes (vs networkx BFS)", "", "100 %", "100 %"))
    rows.append(
        ("speed-up: baseline median / sweep median (whole call)", "1x", f"{s['ratio']:.0f}x", f">= {RATIO_TARGET:g}x")
    )
    rows.append(("  ... baseline median / sweep, cold caches", "1x", f"{s['ratio_cold']:.0f}x", "(info)"))
    rows.append(("  ... baseline median / train() on a loaded map", "1x", f"{s['ratio_train_only']:.0f}x", "(info)"))
    rows.append(("  ... baseline median / learning loop only", "1x", f"{s['ratio_learning_loop']:.0f}x", "(info)"))
    rows.append(("  ... baseline median / mode=tutorial median", "1x", f"{s['ratio_tutorial_mode']:.0f}x", "(info)"))
    for part, title in (("kiva", "2. kiva-33x46"), ("warehouse", "3. warehouse-20-40-10-2-1")):
        if part not in res:
            rows.append((f"{title}: skipped, {MAPS_DIR} is absent", "", "", ""))
    if "kiva" in res:
        k = res["kiva"]
        rows.append(
            (f"2. kiva-33x46: {k['cells']} cells, {k['goals']} endpoint goals, sweep, {REPEATS} runs", "", "", "")
        )
        rows.append(("training time, until optimal", "", _s(k["seconds"]), f"<= {KIVA_SECONDS:g} s"))
        rows.append(("table size (q.nbytes)", "", f"{k['mb']:.1f} MB ({k['dtype']})", f"<= {KIVA_MB:g} MB"))
        rows.append(("sweeps; discount", "", f"{k['sweeps']}; {k['discount']}", ""))
        rows.append(("(goal, cell) routes shortest (vs networkx BFS)", "", "100 %", "100 %"))
    if "warehouse" in res:
        w = res["warehouse"]
        rows.append(
            (
                f"3. warehouse-20-40-10-2-1: {w['shape'][0]}x{w['shape'][1]}, {w['cells']} cells, 8 stations, "
                f"sweep, {REPEATS} runs",
                "",
                "",
                "",
            )
        )
        rows.append(("read_map load time", "", _s(w["read_seconds"], 1e3, "ms", ".1f"), f"< {READ_SECONDS:g} s"))
        rows.append(("training time, until optimal", "", _s(w["seconds"]), f"<= {BIG_SECONDS:g} s"))
        rows.append(("discount; dtype; sweeps", "", f"{w['discount']}; {w['dtype']}; {w['sweeps']}", ""))
        rows.append(
            (
                "longest route to a station (any; nearest)",
                "",
                f"{w['longest_route']}; {w['longest_route_to_nearest_station']} steps",
                "",
            )
        )
        rows.append(("(station, cell) routes shortest (vs networkx BFS)", "", "100 %", "100 %"))
    widths = [max(len(r[i]) for r in rows) for i in range(1, 4)]
    wid0 = max(len(r[0]) for r in rows if any(r[1:]))
    head = ("figure", "baseline (tutorial loop)", "ours (project)", "target")
    widths = [max(w, len(h)) for w, h in zip(widths, head[1:], strict=True)]
    print(f"{head[0]:<{wid0}}  {head[1]:<{widths[0]}}  {head[2]:<{widths[1]}}  {head[3]}")
    for r in rows:
        if not any(r[1:]):
            print(f"\n{r[0]}")
        else:
            print(f"{r[0]:<{wid0}}  {r[1]:<{widths[0]}}  {r[2]:<{widths[1]}}  {r[3]}")
    print()
    skipped = "" if MAPS_DIR.is_dir() else f"; parts 2 and 3 skipped ({MAPS_DIR} absent)"
    print_verdicts(targets(res), skipped)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=15, help="seeds for the seed map (0..N-1), default 15")
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    add_markdown(ap)
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    res: dict[str, Any] = {}
    try:
        res["seed"] = part_seed(args.runs)
        if MAPS_DIR.is_dir():
            res["kiva"] = part_kiva()
            res["warehouse"] = part_big()
        else:
            res["skipped"] = f"parts 2 and 3 skipped: {MAPS_DIR} is absent"
    except (CorrectnessError, RouteError) as exc:
        print(f"CORRECTNESS FAILURE: {exc}", file=sys.stderr)
        return 1
    return finish(res, targets(res), print_table, args.json, args.markdown)


if __name__ == "__main__":
    sys.exit(main())
