"""Synthetic views rendered in memory for the place-recognition tests (cached per process)."""

from __future__ import annotations

from functools import cache

import cv2

from mgslam.datasets.synthetic import SynthConfig
from mgslam.datasets.synthetic.views import render_path_views


@cache
def path_views(preset: str, seed: int, frames: int, width: int = 320, height: int = 240):
    """``(grey images, manhattan_from_cam N×4×4)`` of the preset's camera path with ``frames`` frames."""
    config = SynthConfig(
        preset=preset,
        seed=seed,
        frames=frames,
        width=width,
        height=height,
        texture_size_px=512,
        shadows=False,
    )
    views = render_path_views(config)
    return tuple(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) for rgb in views.rgb), views.manhattan_from_cam
