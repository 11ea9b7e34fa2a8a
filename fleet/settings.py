"""The run settings' rules, in one place: the command line, the ``--config``
file and the sweep check them here, with the same words.

``check_settings(values, name)`` checks every setting it knows in ``values``
(a setting that is ``None`` is left to its default) and raises a
``FleetError`` for the first bad one. ``name(key)`` says how the caller
spells the setting: ``--pick-time`` on the command line, ``run.toml: line 3:
pick_time`` in a configuration file.

>>> check_settings({"robots": 4, "seed": -1}, option)
Traceback (most recent call last):
...
fleet.envs.errors.FleetError: --seed must be a whole number >= 0, got -1
>>> check_settings({"time_limit": float("nan")}, option)
Traceback (most recent call last):
...
fleet.envs.errors.FleetError: --time-limit must be a number of seconds > 0, got nan
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from fleet.envs.errors import FleetError

__all__ = ["MAX_STEPS", "MAX_WORK_STEPS", "check_settings", "option"]

#: The longest run a setting accepts, in steps (or ticks): about three years of
#: one-second steps. A larger figure is a typing mistake that would run for ever
#: and write nothing.
MAX_STEPS = 100_000_000

#: The longest pick or drop a run accepts, in steps. A robot at work holds its
#: cell for that long; beyond about a day of one-second steps a figure is a
#: typing mistake, not a warehouse.
MAX_WORK_STEPS = 100_000


def option(key: str) -> str:
    """The command line's spelling of a setting: ``pick_time`` -> ``--pick-time``."""
    return "--" + key.replace("_", "-")


def _whole(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value)


def _at_least(lo: int) -> Callable[[Any], bool]:
    return lambda v: _whole(v) and v >= lo


def _run_length(v: Any) -> bool:
    return _whole(v) and 1 <= v <= MAX_STEPS


def _memory_size(v: Any) -> bool:
    from fleet.planners.routes import parse_memory  # here: the routes' module loads numba, which --help need not

    try:
        parse_memory(v)
    except FleetError:
        return False
    return True


def _positive_seconds(v: Any) -> bool:
    return _number(v) and 0 < v < math.inf


def _seconds_from_zero(v: Any) -> bool:
    return _number(v) and 0 <= v < math.inf


#: setting -> (test, what a good value is)
RULES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "robots": (_at_least(1), "a whole number >= 1"),
    "steps": (_run_length, f"a whole number from 1 to {MAX_STEPS:,}"),
    "ticks": (_run_length, f"a whole number from 1 to {MAX_STEPS:,}"),
    "agents": (_at_least(1), "a whole number >= 1"),
    "seed": (_at_least(0), "a whole number >= 0"),
    "backlog": (_at_least(0), "a whole number >= 0"),
    "step_seconds": (_positive_seconds, "a number of seconds > 0"),
    "pick_time": (_seconds_from_zero, "a number of seconds >= 0"),
    "drop_time": (_seconds_from_zero, "a number of seconds >= 0"),
    "order_rate": (_positive_seconds, "a number of orders per hour > 0"),
    "time_limit": (_positive_seconds, "a number of seconds > 0"),
    "improve": (_seconds_from_zero, "a number of seconds >= 0"),
    "step_budget": (_positive_seconds, "a number of seconds > 0"),
    "step_iterations": (_at_least(0), "a whole number >= 0"),
    "lanes": (_seconds_from_zero, "a cost in steps >= 0"),
    "delay_p": (lambda v: _number(v) and 0 <= v <= 1, "a chance between 0 and 1"),
    "breakdown_mtbf": (lambda v: _number(v) and (v == 0 or 1 <= v < math.inf), "a number of steps >= 1 (0: none)"),
    "window": (_at_least(1), "a whole number >= 1"),
    "learn_states": (_at_least(1), "a whole number of states >= 1"),
    "replan": (_at_least(1), "a whole number >= 1"),
    "route_memory": (_memory_size, "a size such as 512M or 2G"),
}


def check_settings(values: Mapping[str, Any], name: Callable[[str], str] = option) -> None:
    """A ``FleetError`` for the first bad setting in ``values`` (see the module docstring)."""
    for key, (ok, want) in RULES.items():
        value = values.get(key)
        if value is not None and not ok(value):
            raise FleetError(f"{name(key)} must be {want}, got {value!r}")
    if values.get("step_budget") is not None and values.get("step_iterations") is not None:
        raise FleetError(f"{name('step_budget')} and {name('step_iterations')} are two budgets for the same "
                         "planning: give one")
    if values.get("lanes") is not None and values.get("step_budget") is None and values.get("step_iterations") is None:
        raise FleetError(f"{name('lanes')} guides the anytime planner: give {name('step_budget')} or "
                         f"{name('step_iterations')} too")
    step = values.get("step_seconds") or 1.0
    for key in ("pick_time", "drop_time"):
        value = values.get(key)
        if value is not None and value / step > MAX_WORK_STEPS:
            raise FleetError(f"{name(key)} {value:g} is {value / step:.3g} steps of work at {step:g} s per step; "
                             f"at most {MAX_WORK_STEPS} steps are accepted")
