"""The project's exception hierarchy: every user-facing error is a ``FleetError``.

The command line prints a ``FleetError`` as one line and exits with status 2,
never with a traceback; anything else is a bug.
"""

from __future__ import annotations

__all__ = ["EnvError", "FleetError", "MapError", "ScenarioError"]


class FleetError(Exception):
    """Base class of every error caused by user input (a map, an argument, a file)."""


class MapError(FleetError):
    """A map that cannot be parsed or does not suit the job (names file, line and column)."""


class ScenarioError(FleetError):
    """A MovingAI ``.scen`` file that cannot be read or does not fit its map."""


class EnvError(FleetError, ValueError):
    """A bad argument or action given to the environment (names the value and the robot)."""
