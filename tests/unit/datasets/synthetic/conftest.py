"""Small synthetic data sets shared by the synthetic-scene tests (generated once per session)."""

from __future__ import annotations

import pytest

from mgslam.datasets.synthetic import SynthConfig, synthesize

#: Small, fast settings: 160x120 images, 256 px textures.
SMALL = {"width": 160, "height": 120, "texture_size_px": 256}


def small_config(**fields) -> SynthConfig:
    return SynthConfig(**{**SMALL, **fields})


@pytest.fixture(scope="session")
def synth(tmp_path_factory):
    """``synth(name, **config_fields) -> (path, summary)``; each distinct request is generated once."""
    cache = {}

    def get(name: str, **fields):
        if name not in cache:
            path = tmp_path_factory.mktemp("synth") / name
            cache[name] = (path, synthesize(small_config(**fields), path))
        return cache[name]

    return get


@pytest.fixture(scope="session")
def clean_room(synth):
    """The room preset, seed 0, 24 noise-free frames and 4 held-out views."""
    return synth("clean_room", preset="room", seed=0, frames=24, noise=False, heldout_views=4)
