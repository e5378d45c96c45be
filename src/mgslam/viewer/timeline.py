"""When each part of the map appeared: the first keyframe that saw each Gaussian (the time slider)."""

from __future__ import annotations

import numpy as np

from mgslam.geometry.se3 import invert
from mgslam.types import Camera

#: Points farther than this from a keyframe camera do not count as seen by it, metres.
MAX_SEEN_DEPTH_M = 8.0


def first_seen_keyframe(
    points_in_world: np.ndarray,
    keyframe_world_from_cam: np.ndarray,
    camera: Camera | None,
    *,
    max_depth_m: float = MAX_SEEN_DEPTH_M,
) -> np.ndarray:
    """For each point, the index of the first keyframe whose image it projects into.

    Args:
        points_in_world: N×3 positions, metres.
        keyframe_world_from_cam: K×4×4 keyframe poses in time order (OpenCV camera frame).
        camera: the keyframes' intrinsics; None counts every point as seen by the first keyframe.
        max_depth_m: a point in front of a camera farther than this is not seen by it.

    Returns:
        N int64 indices in ``[0, K)``; a point no keyframe saw gets ``K - 1`` (it appears last). All
        zeros when K is 0 or ``camera`` is None.
    """
    points = np.asarray(points_in_world, np.float64)
    n_kf = len(keyframe_world_from_cam)
    first = np.full(len(points), max(n_kf - 1, 0), np.int64)
    if camera is None or n_kf == 0:
        return np.zeros(len(points), np.int64)
    unseen = np.ones(len(points), bool)
    for k, world_from_cam in enumerate(keyframe_world_from_cam):
        if not unseen.any():
            break
        cam_from_world = invert(world_from_cam)
        candidates = np.flatnonzero(unseen)
        in_cam = points[candidates] @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
        z = in_cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = camera.fx * in_cam[:, 0] / z + camera.cx
            v = camera.fy * in_cam[:, 1] / z + camera.cy
        seen = (z > 0) & (z <= max_depth_m) & (u >= -0.5) & (u < camera.width - 0.5)
        seen &= (v >= -0.5) & (v < camera.height - 0.5)
        first[candidates[seen]] = k
        unseen[candidates[seen]] = False
    return first
