"""New landmarks of a keyframe: points from keypoint depth, lines from their 3D fit (one routine).

A landmark stores its geometry (point, or line endpoints P and Q), its descriptor, the keyframe
and feature that created it, the scale-invariance distance (distance to the camera times the
octave's scale factor, ORB-SLAM's mfMaxDistance) and its mean viewing direction.
"""

from __future__ import annotations

import numpy as np

from mgslam.config.tracking import TrackingConfig
from mgslam.features import FrameFeatures
from mgslam.geometry import transform_points
from mgslam.tracking.landmarks import LandmarkTable


def add_landmarks(
    table: LandmarkTable,
    kf_id: int,
    feature_index: np.ndarray,
    geometry_in_world: np.ndarray,
    anchor_in_world: np.ndarray,
    descriptors: np.ndarray,
    scale: np.ndarray,
    centre_in_world: np.ndarray,
) -> np.ndarray:
    """Adds landmarks seen from a camera at ``centre_in_world``; returns their ids.

    Args:
        feature_index: N feature indices in the keyframe; geometry_in_world: N×D (D = table dim).
        anchor_in_world: N×3 point that sets distance and viewing direction (the point itself, a
            line's midpoint); scale: N octave scale factors.
    """
    offset = anchor_in_world - centre_in_world
    dist = np.linalg.norm(offset, axis=1)
    return table.add(
        geometry_in_world,
        descriptors,
        kf_id,
        feature_index,
        dist * scale,
        offset / np.maximum(dist, 1e-9)[:, None],
    )


def point_candidates(features: FrameFeatures, point_lm: np.ndarray, config: TrackingConfig) -> np.ndarray:
    """Unmapped keypoints with depth below ``max_depth_m``, closest first, at most
    ``new_points_per_keyframe``."""
    pts = features.points
    cand = np.flatnonzero((point_lm < 0) & pts.has_depth & (pts.depth_m < config.max_depth_m))
    return cand[np.argsort(pts.depth_m[cand], kind="stable")][: config.new_points_per_keyframe]


def create_landmarks(
    points: LandmarkTable,
    lines: LandmarkTable,
    kf_id: int,
    features: FrameFeatures,
    world_from_cam: np.ndarray,
    point_lm: np.ndarray,
    line_lm: np.ndarray,
    config: TrackingConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """New point and line landmarks for a keyframe's unmapped features (caller holds the map lock).

    Writes the new ids into ``point_lm`` / ``line_lm`` and returns them ``(new_points, new_lines)``.
    """
    centre = world_from_cam[:3, 3]
    pts = features.points
    cand = point_candidates(features, point_lm, config)
    x = transform_points(world_from_cam, pts.points_in_cam[cand].astype(np.float64))
    scale = features.point_scale_factors.astype(np.float64)[pts.octave[cand]]
    new_points = add_landmarks(points, kf_id, cand, x, x, pts.descriptors[cand], scale, centre)
    point_lm[cand] = new_points

    segs = features.lines
    lcand = np.flatnonzero((line_lm < 0) & segs.valid_3d)
    ends = segs.endpoints_in_cam[lcand].astype(np.float64)
    ends_w = np.concatenate(
        [transform_points(world_from_cam, ends[:, :3]), transform_points(world_from_cam, ends[:, 3:])], axis=1
    )
    mid = 0.5 * (ends_w[:, :3] + ends_w[:, 3:])
    lscale = features.line_scale_factors.astype(np.float64)[segs.octave[lcand]]
    new_lines = add_landmarks(lines, kf_id, lcand, ends_w, mid, segs.descriptors[lcand], lscale, centre)
    line_lm[lcand] = new_lines
    return new_points, new_lines
