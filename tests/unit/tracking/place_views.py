"""Synthetic views rendered in memory for the place-recognition tests (cached per process)."""

from __future__ import annotations

from functools import cache

import cv2
import numpy as np

from mgslam.datasets.synthetic import SynthConfig, build_scene, synth_camera
from mgslam.datasets.synthetic.camera_path import FreeSpace, plan_path
from mgslam.datasets.synthetic.raycast import Renderer


@cache
def path_views(preset: str, seed: int, frames: int, width: int = 320, height: int = 240):
    """``(grey images, manhattan_from_cam N×4×4)`` of the preset's camera path with ``frames`` frames."""
    config = SynthConfig(
        preset=preset, seed=seed, frames=frames, width=width, height=height, texture_size_px=512
    )
    scene = build_scene(config)
    path = plan_path(scene, frames, config.fps, np.random.default_rng([seed, 1]), FreeSpace(scene))
    renderer = Renderer(scene, synth_camera(config), shadows=False)
    greys = tuple(cv2.cvtColor(renderer.render(p).rgb, cv2.COLOR_RGB2GRAY) for p in path.manhattan_from_cam)
    return greys, path.manhattan_from_cam
