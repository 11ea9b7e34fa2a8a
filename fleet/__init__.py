"""fleet: a multi-robot warehouse fleet planner.

The Python API in one namespace::

    import fleet

    result = fleet.simulate(fleet.RunConfig(robots=8, steps=300, seed=1))
    print(result.tasks_completed, result.metrics["orders_per_hour"])

``fleet.RunConfig`` holds every setting of a run (the command line's and the
TOML file's too), ``fleet.simulate`` runs one, ``fleet.Policy`` is the seam
for your own planner and ``fleet.Observer`` for your own watcher of every
step. The parts: the world (``fleet.envs``), the planners (``fleet.planners``),
the recordings (``fleet.logs``), and the running of things: the loop
(``fleet.loop``), metrics (``fleet.metrics``), sweeps (``fleet.sweep``),
regression runs (``fleet.regress``) and the ``fleet`` command (``fleet.cli``).
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import Any

try:
    __version__ = version("fleet-planner")  # the distribution's name (the import package is fleet)
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.1.0"

#: The public names, and the module each lives in (imported when first used,
#: so that ``fleet --help`` does not load the planners).
_API = {"RunConfig": "fleet.config", "simulate": "fleet.sim", "SimResult": "fleet.loop", "Policy": "fleet.policy",
        "State": "fleet.policy", "WorldView": "fleet.policy", "Observer": "fleet.observers",
        "StepOutcome": "fleet.observers", "prepare": "fleet.setup", "Setup": "fleet.setup"}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        value = getattr(import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'fleet' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
