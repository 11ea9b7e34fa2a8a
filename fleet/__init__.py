"""Running things: the simulation loop (``fleet.sim``), its metrics (``fleet.metrics``), sweeps
(``fleet.sweep``), scheduler regression runs (``fleet.regress``), settings files (``fleet.config``) and
the ``fleet`` command line (``fleet.cli``)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("fleet-planner")  # the distribution's name (the import package is fleet)
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.1.0"

__all__ = ["__version__"]
