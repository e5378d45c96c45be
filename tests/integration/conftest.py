"""A small synthetic sequence shared by the integration tests (generated once per session)."""

from __future__ import annotations

import pytest

from mgslam.datasets.synthetic import SynthConfig, synthesize


@pytest.fixture(scope="session")
def small_room(tmp_path_factory):
    """40 frames of the ``room`` preset at 320×240 with depth noise, 2 held-out views."""
    out = tmp_path_factory.mktemp("synth") / "room"
    synthesize(SynthConfig(preset="room", seed=3, frames=40, width=320, height=240, heldout_views=2), out)
    return out
