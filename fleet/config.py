"""Run settings from a TOML file: ``fleet simulate --config run.toml``.

Every key is a ``fleet simulate`` option (``robots = 60``, ``tasks =
"endpoints"``, ...); options given on the command line win over the file. An
unknown key or a value of the wrong type is an error that names the file, the
line and the key.

>>> import tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "run.toml"
>>> _ = p.write_text('robots = 6\\nsteps = 100\\n')
>>> load_config(p, SIMULATE_KEYS)
{'robots': 6, 'steps': 100}
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from fleet.envs.errors import FleetError
from fleet.envs.faults import DELAY_MODELS, DURATION_MODELS
from fleet.envs.files import read_text
from fleet.settings import check_settings
from fleet.sim import FAULT_RESPONSES

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["ConfigError", "SIMULATE_CHOICES", "SIMULATE_KEYS", "line_of", "load_config"]

#: ``fleet simulate``'s settings and their types.
SIMULATE_KEYS: dict[str, type | tuple[type, ...]] = {
    "map": str,
    "stations": str,
    "problem": str,
    "robots": int,
    "steps": int,
    "seed": int,
    "tasks": str,
    "starts": str,
    "step_seconds": (int, float),
    "pick_time": (int, float),
    "drop_time": (int, float),
    "order_rate": (int, float),
    "backlog": int,
    "learn_congestion": bool,
    "route_memory": (str, int),
    "record": str,
    "heatmap": str,
    "delay_p": (int, float),
    "delay_model": str,
    "delay_steps": str,
    "delay_durations": str,
    "breakdown_mtbf": (int, float),
    "repair_steps": (int, str),
    "close": list,
    "breakdown": list,
    "fault_response": str,
    "motion": str,
    "step_budget": (int, float),
    "step_iterations": int,
    "lanes": (int, float),
}

#: The values ``fleet simulate`` accepts for its options with choices.
SIMULATE_CHOICES: dict[str, tuple] = {"tasks": ("pickpack", "endpoints"), "starts": ("homes", "random"),
                                      "delay_model": DELAY_MODELS, "delay_durations": DURATION_MODELS,
                                      "fault_response": FAULT_RESPONSES, "motion": ("grid", "turn")}


class ConfigError(FleetError):
    """A configuration file that cannot be used (names the file, line and key)."""


def line_of(text: str, key: str) -> int:
    for n, line in enumerate(text.splitlines(), start=1):
        if re.match(rf"\s*{re.escape(key)}\s*=", line):
            return n
    return 0


def load_config(
    path: str | Path, keys: dict[str, type | tuple[type, ...]], choices: dict[str, tuple] | None = None
) -> dict:
    """The settings in ``path``, checked against ``keys`` (name -> type) and
    ``choices`` (name -> the values allowed)."""
    path = Path(path)
    text = read_text(path, "configuration", "TOML", ConfigError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    out = {}
    for key, value in data.items():
        line = line_of(text, key)
        where = f"{path}: line {line}" if line else str(path)
        if key not in keys:
            raise ConfigError(f"{where}: unknown key {key!r} (expected one of {', '.join(keys)})")
        want = keys[key]
        if (isinstance(value, bool) and want is not bool) or not isinstance(value, want):
            names = " or ".join(t.__name__ for t in (want if isinstance(want, tuple) else (want,)))
            raise ConfigError(f"{where}: {key} must be {names}, got {value!r}")
        allowed = (choices or {}).get(key)
        if allowed is not None and value not in allowed:
            raise ConfigError(f"{where}: {key} must be one of {', '.join(allowed)}, got {value!r}")
        out[key] = value

    def name(key: str) -> str:
        line = line_of(text, key)
        return f"{path}: line {line}: {key}" if line else f"{path}: {key}"

    check_settings(out, name)
    return out
