"""Shared fixtures: the benchmark maps in ../shared/maps (skipped cleanly when absent)."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED_MAPS = Path(__file__).resolve().parents[2] / "shared" / "maps"


@pytest.fixture
def shared_map():
    """Path of a file in ../shared/maps; skips the test when the folder is absent."""

    def get(name: str) -> Path:
        path = SHARED_MAPS / name
        if not path.exists():
            pytest.skip(f"{path} is absent (the benchmark maps live in ../shared/maps)")
        return path

    return get


_WARMUP: list = []


def pytest_sessionstart(session) -> None:
    """On a cold kernel cache (a fresh clone), compile the kernels in a
    second process (``tests/warmup.py``) on the core the tests leave idle."""
    import os
    import subprocess
    import sys

    if os.environ.get("FLEET_TEST_WARMUP", "1") == "0":
        return
    import importlib

    from fleet.console import COMPILING
    from fleet.planners import kernel_cache

    kernels = [getattr(importlib.import_module(f"fleet.planners.{module}"), name)
               for module, name in dict.fromkeys(COMPILING.values())]
    if not kernel_cache.cold(kernels):
        return
    root = Path(__file__).resolve().parents[1]
    _WARMUP.append(subprocess.Popen([sys.executable, "-m", "tests.warmup"], cwd=root, stdin=subprocess.DEVNULL,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))


def pytest_sessionfinish(session, exitstatus) -> None:
    for proc in _WARMUP:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
