"""Every module's docstring examples, run from the installed ``fleet`` package.

The examples live in ``envs/``, ``planners/``, ``logs/`` and ``fleet/``,
which install as ``fleet.envs``, ``fleet.planners``, ``fleet.logs`` and
``fleet``. They are run here by module name, so each module is imported once,
under its installed name (pytest's own ``--doctest-modules`` would import
``envs/maps.py`` a second time, as a top-level ``envs.maps``).
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import fleet
import fleet.envs
import fleet.logs
import fleet.planners


def _modules() -> list[str]:
    names = []
    for package in (fleet, fleet.envs, fleet.planners, fleet.logs):
        names.append(package.__name__)
        names += [m.name for m in pkgutil.iter_modules(package.__path__, package.__name__ + ".") if not m.ispkg]
    return sorted(names)


MODULES = _modules()


def test_every_folder_is_searched():
    assert {"fleet.cli", "fleet.envs.maps", "fleet.planners.routes", "fleet.logs.recorder"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_the_examples_in_the_docstrings_run(name):
    if name == "fleet.__main__":
        pytest.skip("runs the command line when imported")
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=0, report=False, verbose=False)
    if result.failed:  # again, to show what differed
        runner = doctest.DocTestRunner()
        lines: list[str] = []
        for test in doctest.DocTestFinder().find(module):
            runner.run(test, out=lines.append)
        pytest.fail("".join(lines))
