"""Scheduler regression tests for users: ``fleet regress DIR [--update]``.

Each scenario is a small TOML file; its baseline, the figures of the last
accepted run, sits beside it as ``NAME.baseline.json``. A run validates every
plan or trajectory with the independent validator and compares its figures
with the baseline; a collision, an unsolved instance or a regression beyond
the scenario's tolerance fails the run. So does an improvement beyond it: the
baseline is then stale (it would let a later regression of that size pass
unseen), and the report prints the command that refreshes it. ``--update``
rewrites the baselines.

A one-shot scenario::

    name = "head-on in a corridor with a siding"
    mode = "one-shot"
    grid = \"\"\"
    ..........
    @@@@.@@@@@
    \"\"\"
    starts = [[0, 0], [0, 9]]
    goals = [[0, 9], [0, 0]]
    [tolerance]
    sum_of_costs = 0.0     # relative increase allowed
    makespan = 0.0

A lifelong scenario::

    name = "seed map, 6 robots"
    mode = "lifelong"
    map = "seed"           # a built-in map, or a path relative to the file
    robots = 6
    tasks = "endpoints"
    starts = "random"
    steps = 300
    seed = 0
    [tolerance]
    throughput = 0.05      # relative decrease allowed
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

from fleet.envs.errors import FleetError
from fleet.envs.files import read_json_object, read_text
from fleet.envs.maps import Warehouse, load_map, parse_map

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Outcome", "Scenario", "load_scenario", "run_dir", "run_scenario"]

#: Figures where a larger value is a regression (the rest: a smaller one).
_LOWER_IS_BETTER = {"sum_of_costs", "makespan"}
_KEYS = {"name", "mode", "map", "grid", "stations", "starts", "goals", "robots", "tasks", "steps", "seed",
         "time_limit", "window", "replan", "tolerance"}


class ScenarioFileError(FleetError):
    """A regression scenario file that cannot be used (names the file and key)."""


@dataclass(frozen=True)
class Scenario:
    """One regression scenario, as read from its file."""

    path: Path
    name: str
    mode: str
    warehouse: Warehouse
    starts: object
    goals: list | None
    robots: int
    tasks: str
    steps: int
    seed: int
    time_limit: float
    window: int
    replan: int
    tolerance: dict

    @property
    def baseline_path(self) -> Path:
        return self.path.with_name(self.path.stem + ".baseline.json")


@dataclass
class Outcome:
    """The figures of one run and what they say against the baseline."""

    scenario: Scenario
    figures: dict
    baseline: dict | None
    problems: list[str] = field(default_factory=list)
    stale: list[str] = field(default_factory=list)  # figures better than the baseline beyond the tolerance

    @property
    def passed(self) -> bool:
        return not self.problems and not self.stale


def _cells(value, path: Path, key: str) -> list[tuple[int, int]]:
    try:
        return [(int(r), int(c)) for r, c in value]
    except (TypeError, ValueError):
        raise ScenarioFileError(f"{path}: {key} must be a list of [row, col] pairs, got {value!r}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario file; ``ScenarioFileError`` names the file and the bad key."""
    path = Path(path)
    if path.name.endswith(".baseline.toml"):
        raise ScenarioFileError(f"{path}: a baseline is NAME.baseline.json (JSON, written by --update), and a "
                                ".toml file here is read as a scenario: rename or remove it")
    text = read_text(path, "scenario", "TOML", ScenarioFileError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioFileError(f"{path}: not valid TOML ({exc})") from None
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise ScenarioFileError(f"{path}: unknown key {unknown[0]!r} (expected one of {', '.join(sorted(_KEYS))})")
    mode = data.get("mode", "one-shot")
    if mode not in ("one-shot", "lifelong"):
        raise ScenarioFileError(f"{path}: mode must be 'one-shot' or 'lifelong', got {mode!r}")
    if "grid" in data:
        warehouse = parse_map(data["grid"], source=f"{path} (grid)", name=path.stem)
    elif "map" in data:
        spec = data["map"]
        local = path.parent / spec
        warehouse = load_map(local if local.exists() else spec)
    else:
        raise ScenarioFileError(f"{path}: give the map as 'map' (a name or path) or 'grid' (inline rows)")
    if "stations" in data:
        warehouse = warehouse.with_stations(_cells(data["stations"], path, "stations"), what=f"{path}: stations")
    starts = data.get("starts", "random" if mode == "lifelong" else None)
    goals = None
    if mode == "one-shot":
        if "starts" not in data or "goals" not in data:
            raise ScenarioFileError(f"{path}: a one-shot scenario needs 'starts' and 'goals'")
        starts = _cells(starts, path, "starts")
        goals = _cells(data["goals"], path, "goals")
        if len(starts) != len(goals):
            raise ScenarioFileError(f"{path}: {len(starts)} starts but {len(goals)} goals")
    elif not isinstance(starts, str):
        starts = _cells(starts, path, "starts")
    tol = data.get("tolerance", {})
    if not isinstance(tol, dict) or any(not isinstance(v, (int, float)) or v < 0 for v in tol.values()):
        raise ScenarioFileError(f"{path}: tolerance must be a table of non-negative numbers, got {tol!r}")
    return Scenario(
        path=path,
        name=str(data.get("name", path.stem)),
        mode=mode,
        warehouse=warehouse,
        starts=starts,
        goals=goals,
        robots=int(data.get("robots", len(starts) if isinstance(starts, list) else 1)),
        tasks=str(data.get("tasks", "endpoints")),
        steps=int(data.get("steps", 300)),
        seed=int(data.get("seed", 0)),
        time_limit=float(data.get("time_limit", 30.0)),
        window=int(data.get("window", 32)),
        replan=int(data.get("replan", 16)),
        tolerance={str(k): float(v) for k, v in tol.items()},
    )


def run_scenario(sc: Scenario) -> dict:
    """Run one scenario; returns its figures (the plan is validated first)."""
    from fleet.planners.qlearning import train
    from fleet.planners.scheduler import Scheduler, UnsolvableError
    from fleet.planners.validate import validate_paths

    if sc.mode == "one-shot":
        table = train(sc.warehouse, sc.goals, mode="sweep", until_optimal=True)
        try:
            plan = Scheduler(sc.warehouse, table, seed=sc.seed).solve(sc.starts, sc.goals, time_limit=sc.time_limit)
        except UnsolvableError as exc:
            return {"solved": False, "reason": str(exc)}
        if plan.solved:
            validate_paths(sc.warehouse, plan.paths)
        return {"solved": plan.solved, "sum_of_costs": plan.sum_of_costs, "makespan": plan.makespan,
                "lower_bound": plan.lower_bound, "collisions": 0, "reason": plan.reason}
    from fleet.config import RunConfig
    from fleet.setup import prepare
    from fleet.sim import simulate

    given = isinstance(sc.starts, list)  # start cells, or "homes" / "random"
    config = RunConfig(map=sc.warehouse, robots=sc.robots, steps=sc.steps, seed=sc.seed, tasks=sc.tasks,
                       starts=None if given else sc.starts, window=sc.window, replan=sc.replan)
    setup = prepare(config)
    result = simulate(setup=setup.replace(starts=sc.starts) if given else setup)
    return {"solved": True, "throughput": round(result.throughput, 6), "tasks_completed": result.tasks_completed,
            "collisions": result.collisions, "deadlocks_broken": result.deadlocks_broken}


def _compare(sc: Scenario, figures: dict, baseline: dict | None) -> tuple[list[str], list[str]]:
    """``(problems, stale)``: what fails the run, and the figures that are
    better than the baseline beyond the tolerance."""
    problems, stale = [], []
    if not figures.get("solved", False):
        problems.append(f"not solved: {figures.get('reason') or 'no plan'}")
    if figures.get("collisions", 0):
        problems.append(f"{figures['collisions']} collisions")
    if baseline is None:
        problems.append("no baseline (run with --update to record one)")
        return problems, stale
    for key in ("sum_of_costs", "makespan", "throughput"):
        if key not in figures or key not in baseline:
            continue
        now, then = float(figures[key]), float(baseline[key])
        tol = sc.tolerance.get(key, 0.0)
        high, low = now > then * (1 + tol), now < then * (1 - tol)
        worse, better = (high, low) if key in _LOWER_IS_BETTER else (low, high)
        if worse:
            problems.append(f"{key} {now:g} against baseline {then:g} (tolerance {tol:.0%})")
        elif better:
            change = f", {(now - then) / then:+.0%}" if then else ""
            stale.append(f"{key} {now:g} against baseline {then:g}{change}: better than the tolerance "
                         f"({tol:.0%}) allows, so the baseline is stale")
    return problems, stale


_BASELINE_KEYS = ("sum_of_costs", "makespan", "throughput", "lower_bound")


def load_baseline(path: Path) -> dict:
    """A baseline file: a JSON object of numbers, checked; a ``ScenarioFileError``
    names the file and what is wrong with it."""
    data, _ = read_json_object(path, "baseline", "figures", ScenarioFileError)
    for key, value in data.items():
        if key in _BASELINE_KEYS and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise ScenarioFileError(f"{path}: {key} must be a number, got {value!r}")
    return data


def run_dir(directory: str | Path, update: bool = False) -> list[Outcome]:
    """Run every ``*.toml`` scenario in a directory (not recursively)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise ScenarioFileError(f"{directory}: no such directory")
    files = sorted(directory.glob("*.toml"))
    if not files:
        raise ScenarioFileError(f"{directory}: no scenario files (*.toml)")
    outcomes = []
    for f in files:
        sc = load_scenario(f)
        baseline = load_baseline(sc.baseline_path) if sc.baseline_path.exists() else None  # before the run
        figures = run_scenario(sc)
        if update and figures.get("solved") and not figures.get("collisions"):
            keep = {k: v for k, v in figures.items() if k in _BASELINE_KEYS}
            try:
                sc.baseline_path.write_text(json.dumps(keep, indent=2, sort_keys=True) + "\n", encoding="utf-8")
            except OSError as exc:
                raise ScenarioFileError(f"{sc.baseline_path}: cannot write the baseline "
                                        f"({exc.strerror or exc})") from None
            baseline = keep
        outcomes.append(Outcome(sc, figures, baseline, *_compare(sc, figures, baseline)))
    return outcomes


def format_table(outcomes: list[Outcome]) -> str:
    """The readable report: one row per figure."""
    rows = [("scenario", "figure", "baseline", "now", "change", "status")]
    for o in outcomes:
        status = "FAIL" if o.problems else "STALE" if o.stale else "ok"
        shown = False
        for key in ("sum_of_costs", "makespan", "throughput"):
            if key not in o.figures:
                continue
            then = None if o.baseline is None else o.baseline.get(key)
            now = o.figures[key]
            change = "" if then in (None, 0) else f"{(float(now) - float(then)) / float(then):+.1%}"
            rows.append((o.scenario.name if not shown else "", key, "-" if then is None else f"{then:g}",
                         f"{now:g}", change, status if not shown else ""))
            shown = True
        if not shown:
            rows.append((o.scenario.name, "-", "-", "-", "", status))
        for p in o.problems + o.stale:
            rows.append(("", "", "", "", "", f"  {p}"))
    widths = [max(len(str(r[i])) for r in rows) for i in range(5)]
    return "\n".join(
        "  ".join(str(c).ljust(widths[i]) for i, c in enumerate(r[:5])) + "  " + r[5] for r in rows
    )
