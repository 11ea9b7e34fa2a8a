"""The planners' errors, under the project's ``FleetError``."""

from __future__ import annotations

from fleet.envs.errors import FleetError

__all__ = ["SchedulerError"]


class SchedulerError(FleetError):
    """Bad input to the scheduler."""
