"""Ground truth for feature matches between two RGB-D frames with known poses.

A point match (i in a, j in b) is correct when keypoint i, lifted with a's depth and moved into b
with the ground-truth relative pose, projects within ``tol_px`` (times b's octave scale) of
keypoint j. Keypoint i is *matchable* when its projection is inside b, not occluded (b's depth
there agrees within 3 %) and some keypoint of b lies within tolerance at an octave within ±1.
Recall = correct matches / matchable keypoints.
"""

from __future__ import annotations

import numpy as np

from mgslam.features import FrameFeatures, Matches, project_points
from mgslam.types import Camera


def b_from_a(world_from_a: np.ndarray, world_from_b: np.ndarray) -> np.ndarray:
    return np.linalg.inv(world_from_b) @ world_from_a


def point_truth(
    fa: FrameFeatures,
    fb: FrameFeatures,
    depth_b: np.ndarray,
    cam_b_from_a: np.ndarray,
    camera: Camera,
    tol_px: float = 3.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(predicted pixel in b N_a×2 (NaN where unknown), matchable N_a bool) for a's keypoints."""
    pa = fa.points
    uv, z = project_points(pa.points_in_cam.astype(np.float64), cam_b_from_a, camera)
    known = pa.has_depth & (z > 0)
    h, w = depth_b.shape
    inside = known & (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
    ui = np.clip(np.rint(uv[:, 0]).astype(int), 0, w - 1)
    vi = np.clip(np.rint(uv[:, 1]).astype(int), 0, h - 1)
    zb = depth_b[vi, ui]
    visible = inside & (zb > 0) & (np.abs(zb - z) < 0.03 * z)
    pred = np.where(known[:, None], uv, np.nan)
    scale = fb.point_scale_factors[fb.points.octave]
    d = np.linalg.norm(pred[:, None, :] - fb.points.keypoints_px[None, :, :], axis=2)
    close = (d <= tol_px * scale[None, :]) & (
        np.abs(fa.points.octave[:, None] - fb.points.octave[None, :]) <= 1
    )
    return pred, visible & close.any(axis=1)


def point_match_correct(
    matches: Matches, pred: np.ndarray, fb: FrameFeatures, tol_px: float = 3.0
) -> np.ndarray:
    """K bool (NaN-predicted matches count as not verifiable → False) ."""
    scale = fb.point_scale_factors[fb.points.octave[matches.index_b]]
    err = np.linalg.norm(pred[matches.index_a] - fb.points.keypoints_px[matches.index_b], axis=1)
    return np.nan_to_num(err, nan=np.inf) <= tol_px * scale


def point_precision_recall(
    matches: Matches,
    fa: FrameFeatures,
    fb: FrameFeatures,
    depth_b: np.ndarray,
    cam_b_from_a: np.ndarray,
    camera: Camera,
) -> tuple[float, float, int]:
    """(precision over verifiable matches, recall over matchable keypoints, number verifiable)."""
    pred, matchable = point_truth(fa, fb, depth_b, cam_b_from_a, camera)
    verifiable = np.isfinite(pred[matches.index_a, 0])
    correct = point_match_correct(matches, pred, fb)
    n_ver = int(verifiable.sum())
    precision = float(correct[verifiable].sum() / max(n_ver, 1))
    recall = float((correct & matchable[matches.index_a]).sum() / max(int(matchable.sum()), 1))
    return precision, recall, n_ver


def line_match_correct(
    matches: Matches,
    fa: FrameFeatures,
    fb: FrameFeatures,
    cam_b_from_a: np.ndarray,
    camera: Camera,
    tol_px: float = 4.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(correct K bool, verifiable K bool): b's segment lies on the projection of a's 3D line."""
    la, lb = fa.lines, fb.lines
    ends = la.endpoints_in_cam[matches.index_a].astype(np.float64)
    uv0, z0 = project_points(ends[:, 0:3], cam_b_from_a, camera)
    uv1, z1 = project_points(ends[:, 3:6], cam_b_from_a, camera)
    verifiable = la.valid_3d[matches.index_a] & (z0 > 0) & (z1 > 0)
    d = uv1 - uv0
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.maximum(np.linalg.norm(d, axis=1), 1e-9)[:, None]
    seg = lb.endpoints_px[matches.index_b].astype(np.float64)
    perp0 = np.abs(((seg[:, 0:2] - uv0) * n).sum(axis=1))
    perp1 = np.abs(((seg[:, 2:4] - uv0) * n).sum(axis=1))
    scale = fb.line_scale_factors[lb.octave[matches.index_b]]
    correct = verifiable & (perp0 <= tol_px * scale) & (perp1 <= tol_px * scale)
    return correct, verifiable
