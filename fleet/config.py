"""One definition of a run's settings: ``RunConfig``.

Every setting of a simulation, its type, default, range and help text, is
written once, here, as a field of the frozen ``RunConfig``. The rest is
derived from it: ``fleet simulate``'s and ``fleet sweep``'s options
(``add_arguments``), the keys of a ``--config`` TOML file (``from_toml``),
the sweep's runs and the Python API (``fleet.simulate(RunConfig(...))``). So
``fleet simulate``, ``fleet sweep``, ``fleet.simulate()`` and an empty TOML
file run the same thing.

A setting left at ``None`` takes the default its help text gives, decided in
one place when the run is set up (``fleet.setup``): ``robots`` is 4, or the
team size of a ``problem``; ``motion`` is grid, or turn for a problem.

>>> RunConfig().robots is None, RunConfig(robots=6).robots
(True, 6)
>>> RunConfig(robots=0)
Traceback (most recent call last):
...
fleet.envs.errors.FleetError: robots must be a whole number >= 1, got 0
>>> import tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "run.toml"
>>> _ = p.write_text('robots = 6\\nsteps = 100\\n')
>>> RunConfig.from_toml(p) == RunConfig(robots=6, steps=100)
True
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any

from fleet.envs.errors import FleetError
from fleet.envs.faults import DELAY_MODELS, DURATION_MODELS
from fleet.envs.files import read_text
from fleet.envs.maps import BUILTIN_MAPS, Warehouse
from fleet.settings import check_settings, option

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["DROP_TIME", "ConfigError", "FAULT_RESPONSES", "GROUPS", "PICK_TIME", "RunConfig", "add_arguments", "check",
           "from_arguments", "line_of", "load_config", "settings"]

#: How the fleet answers faults: robust (the default), or the two baselines.
FAULT_RESPONSES = ("robust", "replan", "wait")
#: Default pick and drop times of ``pickpack`` runs, seconds.
PICK_TIME = 5.0
DROP_TIME = 5.0
#: The settings' groups, in the order the help lists them.
GROUPS = ("map", "fleet", "run", "tasks", "faults", "planner", "recording")

_NUMBER = (int, float)


class ConfigError(FleetError):
    """A configuration file that cannot be used (names the file, line and key)."""


def _setting(default: Any, group: str, help: str, types: tuple[type, ...], *, choices: tuple | None = None,
             metavar: str | None = None) -> Any:
    """A ``RunConfig`` field with what the command line, the TOML file and the checks need to know."""
    return field(default=default, metadata={"group": group, "help": help, "types": types, "choices": choices,
                                            "metavar": metavar})


@dataclass(frozen=True)
class RunConfig:
    """Every setting of one simulation run (see the module docstring).

    Build it directly (``RunConfig(robots=8, steps=300)``), from a TOML file
    (``RunConfig.from_toml``) or from the command line; change it with
    ``config.replace(seed=2)``. A bad value raises a ``FleetError`` naming it.
    """

    # -- map
    map: str | Warehouse | None = _setting(None, "map", "a built-in map (seed) or a .map file (default seed)",
                                           (str, PurePath, Warehouse), metavar="MAP")
    stations: str | None = _setting(None, "map", "add packaging stations at these cells", (str,),
                                    metavar="R,C;R,C")
    problem: str | None = _setting(
        None, "map", "a League of Robot Runners problem (2023, 2024 or 2026 edition): its map, robots, starts, tasks, "
        "ticks per action and delays", (str, PurePath), metavar="FILE.json")
    # -- fleet
    robots: int | None = _setting(None, "fleet", "fleet size (default 4; with a problem, its team size)", (int,))
    starts: str | None = _setting(None, "fleet", "where robots start (default random; with a problem, its starts)",
                                  (str,), choices=("homes", "random"))
    motion: str | None = _setting(
        None, "fleet", "grid: moves in four directions (the default, but with a problem); turn: robots with "
        "headings drive forward and turn in place (the League of Robot Runners' model, the default with a problem)",
        (str,), choices=("grid", "turn"))
    # -- run
    steps: int | None = _setting(None, "run", "steps to simulate (default 500)", (int,))
    ticks: int | None = _setting(
        None, "run", "with a 2026 problem: execution ticks to simulate, as the Start-Kit's --simulationTime "
        "(default: steps times its agentCounter)", (int,), metavar="N")
    seed: int = _setting(0, "run", "random seed (default 0)", (int,))
    step_seconds: float = _setting(1.0, "run", "simulated seconds per step (default 1)", _NUMBER)
    # -- tasks
    tasks: str | None = _setting(None, "tasks", "task model (default pickpack; with a problem, its tasks)", (str,),
                                 choices=("pickpack", "endpoints"))
    assign: str | None = _setting(
        None, "tasks", "which robot takes which open task (the task pools of LoRR 2024 and 2026 problems; pickpack "
        "orders waiting with an order rate or a backlog): greedy, the pairs of least cost first (robot to the task's "
        "first errand or pick, plus the rest of its trip, by the shared route table), matching, the least total "
        "cost over each robot's nearest tasks, or roundrobin, robots in number order take tasks oldest first "
        "(default: the problem's own dispatcher, nearest first by Manhattan distance, or a 2023 problem's "
        "taskAssignmentStrategy; for orders, the oldest first to the nearest robot)", (str,),
        choices=("greedy", "matching", "roundrobin"))
    pick_time: float = _setting(PICK_TIME, "tasks", f"pickpack: seconds a robot spends picking at the endpoint "
                                f"(default {PICK_TIME:g})", _NUMBER, metavar="S")
    drop_time: float = _setting(DROP_TIME, "tasks", f"pickpack: seconds a robot spends at the packaging station "
                                f"(default {DROP_TIME:g})", _NUMBER, metavar="S")
    order_rate: float | None = _setting(None, "tasks", "pickpack: orders arrive as a Poisson stream of R per hour "
                                        "(default: an endless backlog)", _NUMBER, metavar="R")
    backlog: int | None = _setting(None, "tasks", "pickpack: orders waiting at the start (default: endless without "
                                   "an order rate, 0 with it)", (int,), metavar="N")
    # -- faults
    delay_p: float | None = _setting(None, "faults", "chance per robot and step that a robot is delayed (default 0)",
                                     _NUMBER, metavar="P")
    delay_model: str | None = _setting(None, "faults", "bernoulli (the default): each robot by itself; poisson: a "
                                       "stream of n*P delays a step for the fleet", (str,), choices=DELAY_MODELS)
    delay_steps: str | None = _setting(None, "faults", "how long a delay lasts (default 2-8)", (str,),
                                       metavar="MIN-MAX")
    delay_durations: str | None = _setting(None, "faults", "delay lengths uniform in MIN..MAX (the default) or "
                                           "Gaussian about the middle", (str,), choices=DURATION_MODELS)
    breakdown_mtbf: float | None = _setting(None, "faults", "mean steps between breakdowns of one robot (default "
                                            "0: none)", _NUMBER, metavar="STEPS")
    repair_steps: int | str = _setting(20, "faults", "steps a broken robot stays stopped, or never repaired "
                                       "(default 20)", (int, str), metavar="N|never")
    breakdown: tuple[str, ...] = _setting((), "faults", "robot number ROBOT breaks down at step STEP (repeatable)",
                                          (list, tuple), metavar="ROBOT@STEP")
    close: tuple[str, ...] = _setting((), "faults", "close an aisle cell from step FROM to TO (repeatable; "
                                      "R,C@FROM- closes it for good)", (list, tuple), metavar="R,C@FROM-TO")
    fault_response: str = _setting("robust", "faults", "robust (default); the baselines: replan (everybody at every "
                                   "fault), wait (the whole fleet waits while a robot is delayed or stopped)", (str,),
                                   choices=FAULT_RESPONSES)
    # -- planner
    route_memory: str | int | None = _setting(
        None, "planner", "cap on the memory of the learned routes, e.g. 512M or 2G (default 1G, 2G for turning "
        "robots); beyond it the least recently used goal's routes are dropped and learned again when needed",
        (str, int), metavar="SIZE")
    learn_states: int | None = _setting(
        None, "planner", "route learning a step, in states (cells, or cells times 4 headings for turning robots): a "
        "robot whose goal's routes do not fit waits a step for them, so no step stalls learning a thousand goals at "
        "once (default: no cap; 10,000,000 with a LoRR 2024 problem, whose steps have 1 s each)", (int,), metavar="N")
    learn_congestion: bool = _setting(False, "planner", "keep learning the shared Q-table from where robots wait, "
                                      "so routes avoid hot spots", (bool,))
    window: int = _setting(32, "planner", "the lifelong scheduler's planning horizon, steps (default 32)", (int,))
    replan: int = _setting(16, "planner", "the lifelong scheduler replans every robot at least this often, steps "
                           "(default 16)", (int,))
    step_budget: float | None = _setting(
        None, "planner", "plan with the anytime planner (EPIBT over short operations, guided by the windowed plans, "
        "then windowed LNS), giving each step this much wall time in all; the JSON result holds every step's "
        "planning time and the steps over the budget", _NUMBER, metavar="SECONDS")
    step_iterations: int | None = _setting(
        None, "planner", "the anytime planner with N LNS neighbourhoods a step instead of a time budget: the same "
        "seed gives the same run, bit for bit (0: EPIBT alone)", (int,), metavar="N")
    lanes: float | None = _setting(
        None, "planner", "with the anytime planner: crisscross lanes (every row and column one way, alternately), a "
        "move against its lane costing STEPS more; 0 for none (default: lanes of 1 where the robots fill 55 %% of "
        "the free cells, none below)", _NUMBER, metavar="STEPS")
    # -- recording
    record: str | None = _setting(
        None, "recording", "MCAP file to record to ('none' for no recording; the command line's default is "
        "runs/MAP.mcap, runs/seed.mcap for the built-in map; the Python API records only when asked)", (str, PurePath),
        metavar="RUN.mcap")
    heatmap: str | None = _setting(None, "recording", "draw where robots waited over the layout", (str, PurePath),
                                   metavar="FILE.png")
    lorr_output: str | None = _setting(None, "recording", "also write the run in the Start-Kit's output format, "
                                       "which PlanViz opens (a run that is not a LoRR problem's: the 2023 format, "
                                       "with its map beside it as FILE.planviz.map)", (str, PurePath),
                                       metavar="FILE.json")

    def __post_init__(self) -> None:
        for key in ("breakdown", "close"):
            value = getattr(self, key)
            if isinstance(value, list):
                object.__setattr__(self, key, tuple(value))
        check(self.to_dict(), lambda key: key)

    def to_dict(self) -> dict[str, Any]:
        """The settings as a plain mapping (the map as given: a name, a path or a ``Warehouse``)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def replace(self, **changes: Any) -> RunConfig:
        """A copy with these settings changed (checked like a new one)."""
        unknown = sorted(set(changes) - set(settings()))
        if unknown:
            raise FleetError(f"unknown setting {unknown[0]!r} (expected one of {', '.join(settings())})")
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_toml(cls, path: str | Path, **overrides: Any) -> RunConfig:
        """The settings of a TOML file (every key a ``RunConfig`` field), with
        ``overrides`` winning. Errors name the file, the line and the key."""
        return cls(**{**load_config(path), **overrides})


def settings() -> dict[str, dataclasses.Field]:
    """Every ``RunConfig`` setting by name, in the order of its groups."""
    return {f.name: f for f in dataclasses.fields(RunConfig)}


def _type_names(types: tuple[type, ...]) -> str:
    return " or ".join("list" if t is tuple else t.__name__ for t in types if t not in (Warehouse, PurePath))


def check(values: Mapping[str, Any], name: Callable[[str], str]) -> None:
    """A ``FleetError`` for the first bad setting in ``values``: its type, its
    choices, its range, and the settings that go together. ``name(key)`` is
    how the caller spells a setting (``--pick-time``, ``run.toml: line 3:
    pick_time``, ``pick_time``)."""
    fields = settings()
    for key, value in values.items():
        if value is None or key not in fields:
            continue
        meta = fields[key].metadata
        types = meta["types"]
        if (isinstance(value, bool) and bool not in types) or not isinstance(value, types):
            raise FleetError(f"{name(key)} must be {_type_names(types)}, got {value!r}")
        if meta["choices"] is not None and value not in meta["choices"]:
            raise FleetError(f"{name(key)} must be one of {', '.join(meta['choices'])}, got {value!r}")
    check_settings(values, name)
    _check_together(values, name)


def _check_together(values: Mapping[str, Any], name: Callable[[str], str]) -> None:
    """The settings that need, or rule out, others."""
    given = {k for k, v in values.items() if v is not None and v != () and v is not False}
    if "problem" in values and values["problem"] is not None:
        clash = [k for k in ("map", "stations", "robots", "tasks", "starts") if k in given]
        if clash:
            them = "it" if len(clash) == 1 else "them"
            raise FleetError(f"{', '.join(name(k) for k in clash)}: the map, robots, starts and tasks come from "
                             f"{name('problem')} {values['problem']}; leave {them} out")
    else:
        for key in ("ticks",):
            if key in given:
                raise FleetError(f"{name(key)} is for League of Robot Runners problems: give one with "
                                 f"{name('problem')} FILE.json")
    if "ticks" in given and "steps" in given:
        raise FleetError(f"{name('ticks')} and {name('steps')} both say how long to run: give one")
    if values.get("lorr_output") is not None and values.get("motion") == "grid" and values.get("problem"):
        raise FleetError(f"{name('lorr_output')} writes the Start-Kit's output, of turning robots: leave out "
                         f"{name('motion')} grid")
    tasks = values.get("tasks") or ("problem" if values.get("problem") else "pickpack")
    if tasks != "pickpack":
        orders = [k for k in ("order_rate", "backlog") if k in given]
        if orders:
            verb = "need" if len(orders) > 1 else "needs"
            raise FleetError(f"{' and '.join(name(k) for k in orders)} {verb} {name('tasks')} pickpack (the orders "
                             f"model), not {tasks}")
    faulty = any(values.get(k) for k in ("delay_p", "breakdown_mtbf", "close", "breakdown"))
    if values.get("learn_congestion") and faulty:
        raise FleetError(f"{name('learn_congestion')} and faults ({name('delay_p')}, {name('breakdown_mtbf')}, "
                         f"{name('close')}) do not go together yet")


def line_of(text: str, key: str) -> int:
    """The line of a TOML text that sets ``key`` (0: none)."""
    for n, line in enumerate(text.splitlines(), start=1):
        if re.match(rf"\s*{re.escape(key)}\s*=", line):
            return n
    return 0


def load_config(path: str | Path, keys: Iterable[str] | None = None) -> dict:
    """The settings in the TOML file ``path``, checked as ``RunConfig`` checks
    them (``keys``: the ones allowed, default every setting but ``map``'s
    ``Warehouse``); errors name the file, the line and the key."""
    path = Path(path)
    text = read_text(path, "configuration", "TOML", ConfigError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    allowed = list(settings() if keys is None else keys)

    def name(key: str) -> str:
        line = line_of(text, key)
        return f"{path}: line {line}: {key}" if line else f"{path}: {key}"

    for key, value in data.items():
        if key not in allowed:
            line = line_of(text, key)
            where = f"{path}: line {line}" if line else str(path)
            raise ConfigError(f"{where}: unknown key {key!r} (expected one of {', '.join(allowed)})")
        if key == "map" and not isinstance(value, str):
            raise ConfigError(f"{name(key)} must be str, got {value!r}")
    try:
        check(data, name)
    except ConfigError:
        raise
    except FleetError as exc:
        raise ConfigError(str(exc)) from None
    return _beside(data, path.parent)


#: The settings that are paths: relative ones in a TOML file are relative to the file's folder.
PATH_KEYS = ("map", "problem", "record", "heatmap", "lorr_output")


def _beside(data: dict, folder: Path) -> dict:
    """``data`` with its relative paths made relative to ``folder`` (a built-in map's
    name and ``record = "none"`` stay as they are)."""
    out = dict(data)
    for key in PATH_KEYS:
        value = out.get(key)
        if not isinstance(value, str) or not value or Path(value).is_absolute():
            continue
        if (key == "map" and value in BUILTIN_MAPS) or (key == "record" and value == "none"):
            continue
        out[key] = str(folder / value)
    return out


def add_arguments(parser: argparse.ArgumentParser, exclude: Iterable[str] = ()) -> None:
    """``RunConfig``'s settings as options of ``parser``, one group per
    settings group; ``exclude``: settings the command spells its own way.
    Every option's default is ``SUPPRESS``: the namespace holds only what
    the command line gave, so a ``--config`` file fills in the rest."""
    skip = set(exclude)
    groups: dict[str, Any] = {}
    for key, f in settings().items():
        if key in skip:
            continue
        meta = f.metadata
        group = groups.get(meta["group"])
        if group is None:
            group = groups[meta["group"]] = parser.add_argument_group(f"{meta['group']} settings")
        kwargs: dict[str, Any] = {"dest": key, "default": argparse.SUPPRESS, "help": meta["help"]}
        types = meta["types"]
        if types == (bool,):
            kwargs["action"] = "store_true"
        elif list in types:
            kwargs.update(action="append", metavar=meta["metavar"])
        else:
            kwargs["type"] = int if types == (int,) else _number if types == _NUMBER else str
            if meta["choices"] is not None:
                kwargs["choices"] = meta["choices"]
            elif meta["metavar"] is not None:
                kwargs["metavar"] = meta["metavar"]
        group.add_argument(option(key), **kwargs)


def _number(text: str) -> float:
    """A number on the command line (one: lists are ``fleet sweep``'s)."""
    try:
        return float(text)
    except ValueError:
        hint = " (one value here: lists are for fleet sweep)" if "," in text else ""
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}{hint}") from None


def from_arguments(args: argparse.Namespace, config_file: str | None = None, **extra: Any) -> RunConfig:
    """The ``RunConfig`` of a parsed command line: the ``--config`` file's
    settings, then the options given (which win), then ``extra``. Errors name
    the option as the user spelled it."""
    known = settings()
    given = {k: v for k, v in vars(args).items() if k in known}
    base = load_config(config_file) if config_file else {}
    check(given, option)
    values = {**base, **given, **extra}
    check(values, lambda key: option(key) if key in given else f"{config_file}: {key}")
    return RunConfig(**values)
