"""Synthetic sequences the tracker tests share (generated once per session, no ../shared/data)."""

from __future__ import annotations

import pytest

from mgslam.datasets import open_sequence
from mgslam.datasets.synthetic import SynthConfig, synthesize


@pytest.fixture(scope="session")
def synthetic_room(tmp_path_factory):
    """The first 110 frames of the embedded ``room`` preset (seed 1; 640×480, Kinect-like noise)."""
    out = tmp_path_factory.mktemp("synthetic_room")
    synthesize(
        SynthConfig(preset="room", seed=1, first_frames=110, heldout_views=0, texture_size_px=512), out
    )
    return open_sequence(out)


@pytest.fixture(scope="session")
def synthetic_bare(tmp_path_factory):
    """The first 60 frames (2 s) of the harder textureless ``bare`` preset (seed 0), 320×240."""
    out = tmp_path_factory.mktemp("synthetic_bare")
    config = SynthConfig(
        preset="bare", seed=0, first_frames=60, width=320, height=240, heldout_views=0, texture_size_px=256
    )
    synthesize(config, out)
    return open_sequence(out)
