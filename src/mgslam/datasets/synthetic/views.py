"""The frames of a synthetic sequence rendered in memory (no files), for tests and benchmarks.

Same random streams as :func:`~mgslam.datasets.synthetic.synthesize` (scene ``[seed, 0]``, path
``[seed, 1]``, depth noise ``[seed, 3, i]``), so the images equal the written data set's (before
PNG depth quantisation).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mgslam.datasets.synthetic.camera_path import FreeSpace, plan_path
from mgslam.datasets.synthetic.config import SynthConfig
from mgslam.datasets.synthetic.generate import build_scene, synth_camera
from mgslam.datasets.synthetic.noise import add_depth_noise
from mgslam.datasets.synthetic.raycast import Renderer
from mgslam.types import Camera


@dataclass(frozen=True)
class PathViews:
    """Frames along a synthetic camera path.

    Attributes:
        rgb: N H×W×3 uint8 images; depth_m: N H×W float32 depths (metres, 0 = invalid).
        manhattan_from_cam: N×4×4 camera poses in the scene's Manhattan frame.
        camera: the pinhole camera of the frames.
    """

    rgb: tuple[np.ndarray, ...]
    depth_m: tuple[np.ndarray, ...]
    manhattan_from_cam: np.ndarray
    camera: Camera


def render_path_views(config: SynthConfig) -> PathViews:
    """Renders every frame of ``config``'s camera path (``config.frames`` or the preset's count)."""
    scene = build_scene(config)
    n_frames = config.frames or scene.default_frames
    config = replace(config, frames=n_frames)
    camera = synth_camera(config)
    path = plan_path(scene, n_frames, config.fps, np.random.default_rng([config.seed, 1]), FreeSpace(scene))
    renderer = Renderer(scene, camera, config.shadows, blur_sigma_px=config.blur_sigma_px)
    rgb, depth = [], []
    for i, pose in enumerate(path.manhattan_from_cam):
        view = renderer.render(pose)
        d = view.depth_m
        if config.noise:
            d = add_depth_noise(d, camera.fx, config.depth_noise, np.random.default_rng([config.seed, 3, i]))
        rgb.append(view.rgb)
        depth.append(d)
    return PathViews(tuple(rgb), tuple(depth), path.manhattan_from_cam, camera)
