"""Landmarks matched to a frame's keypoints by projection (the tracker's and loop closing's search)."""

from __future__ import annotations

import numpy as np

from mgslam.config.tracking import TrackingConfig
from mgslam.features import Matches, PointFeatures
from mgslam.features.matching import rotation_consistent
from mgslam.ops.optim import search_by_projection
from mgslam.types import Camera


def search_landmarks(
    camera: Camera,
    config: TrackingConfig,
    points: PointFeatures,
    points_in_world: np.ndarray,
    descriptors: np.ndarray,
    cam_from_world: np.ndarray,
    radius_px: float,
    *,
    landmark_octave: np.ndarray | None = None,
    scale_factors: np.ndarray | None = None,
    landmark_angle_deg: np.ndarray | None = None,
) -> Matches:
    """Native projection search of N landmarks (N×3 world, N×32 descriptors) into ``points`` at
    ``cam_from_world`` (``index_a`` landmark, ``index_b`` keypoint).

    With ``landmark_octave`` (N predicted octaves) and the frame's ``scale_factors`` the radius
    scales with the octave and a keypoint must lie within one octave; without them any octave
    matches. With ``landmark_angle_deg`` the rotation-histogram check of frame-to-frame matching
    drops matches whose orientation change disagrees with the majority.
    """
    lm, kp, dist = search_by_projection(
        cam_from_world,
        (camera.fx, camera.fy, camera.cx, camera.cy),
        (camera.width, camera.height),
        points_in_world,
        descriptors,
        points.keypoints_px,
        points.descriptors,
        radius_px,
        landmark_octave=landmark_octave,
        keypoint_octave=points.octave,
        scale_factors=scale_factors,
        octave_window=1,
        max_hamming=config.projection_max_hamming,
        ratio=config.features.matching.point_ratio,
    )
    matches = Matches(lm, kp, dist)
    if landmark_angle_deg is not None and len(matches):
        keep = rotation_consistent(
            landmark_angle_deg[lm], points.angle_deg[kp], config.features.matching.rotation_bins
        )
        matches = matches.subset(keep)
    return matches
