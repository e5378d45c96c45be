"""Shared fixtures: the location of ../shared/data and a deterministic RNG."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def shared_data_root() -> Path:
    """``$MGSLAM_SHARED_DATA`` or ``<repo>/../shared/data``."""
    return Path(os.environ.get("MGSLAM_SHARED_DATA", REPO_ROOT.parent / "shared" / "data"))


@pytest.fixture
def shared_sequence():
    """Returns a function giving the path of a ../shared/data sequence, skipping when absent."""

    def get(name: str) -> Path:
        path = shared_data_root() / name
        if not path.is_dir():
            pytest.skip(f"shared data sequence {name!r} not found at {path}")
        return path

    return get


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
