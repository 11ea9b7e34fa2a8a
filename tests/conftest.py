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
