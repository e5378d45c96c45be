"""Pipeline events of a camera sliding along x in front of an orange wall (live viewer tests)."""

import numpy as np

from mgslam.geometry import make_transform
from mgslam.io.ply_gaussians import GaussianArrays, rgb_to_sh_dc
from mgslam.pipeline.events import FrameTracked, MapUpdated
from mgslam.tracking import STATE_OK, TrackResult
from mgslam.types import Camera, Frame

CAMERA = Camera(60.0, 60.0, 39.5, 29.5, 80, 60)
ORANGE = (1.0, 0.55, 0.0)


def orange_wall(n_side: int = 30) -> GaussianArrays:
    """n_side² opaque orange Gaussians on the plane z = 2 m, x and y in [-1, 1]."""
    x, y = np.meshgrid(np.linspace(-1, 1, n_side), np.linspace(-1, 1, n_side))
    n = x.size
    return GaussianArrays(
        means=np.column_stack([x.ravel(), y.ravel(), np.full(n, 2.0)]).astype(np.float32),
        log_scales=np.log(np.full((n, 3), [0.05, 0.05, 0.01], np.float32)),
        quats_xyzw=np.tile(np.float32([0, 0, 0, 1]), (n, 1)),
        opacity_logits=np.full(n, 6.0, np.float32),
        sh_dc=rgb_to_sh_dc(np.tile(np.float32(ORANGE), (n, 1))),
    )


def frame_event(index: int, *, keyframe: bool) -> FrameTracked:
    """Frame ``index``: the camera 5 cm further along x, 20 tracked points and 2 lines."""
    rng = np.random.default_rng(index)
    pose = make_transform(np.eye(3), np.array([0.05 * index, 0.0, 0.0]))
    frame = Frame(index, index / 30.0, rng.integers(0, 255, (60, 80, 3), dtype=np.uint8),
                  np.full((60, 80), 2.0, np.float32))
    result = TrackResult(
        pose, STATE_OK, 20, 2, keyframe, index if keyframe else None,
        line_segments_px=np.float32([[0, 0, 79, 59], [0, 59, 79, 0]]),
        tracked_points_px=rng.uniform(0, 60, (20, 2)).astype(np.float32),
    )
    return FrameTracked(index, frame, result, index // 3 + 1)


def map_event(n_done: int, *, final: bool = False) -> MapUpdated:
    wall = orange_wall()
    return MapUpdated(n_done, len(wall), lambda: wall, final=final)
