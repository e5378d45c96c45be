"""Depth back-projection to camera-frame points and normals: native op and its numpy twin."""

from __future__ import annotations

import numpy as np

from mgslam.ops.native import core


def _check_depth(depth_m: np.ndarray) -> np.ndarray:
    depth = np.ascontiguousarray(depth_m, dtype=np.float32)
    if depth.ndim != 2:
        raise ValueError(f"depth must be H×W, got shape {depth.shape}")
    return depth


def backproject_depth(
    depth_m: np.ndarray, fx: float, fy: float, cx: float, cy: float, max_rel_jump: float = 0.05
) -> tuple[np.ndarray, np.ndarray, int]:
    """Back-projects a depth image into points and normals in the camera frame (native core).

    Args:
        depth_m: H×W float32 depth in metres, 0 (or NaN) = invalid.
        fx, fy, cx, cy: pinhole intrinsics in pixels.
        max_rel_jump: a neighbour whose depth differs by more than this fraction of the centre
            depth is a discontinuity; no normal is computed across it.

    Returns:
        ``(points_in_cam, normals_in_cam, n_valid)``: two H×W×3 float32 arrays (zeros where invalid;
        normals are unit length and face the camera) and the count of valid depth pixels.
    """
    depth = _check_depth(depth_m)
    points = np.empty((*depth.shape, 3), np.float32)
    normals = np.empty((*depth.shape, 3), np.float32)
    n_valid = core().backproject_depth(depth, fx, fy, cx, cy, max_rel_jump, points, normals)
    return points, normals, int(n_valid)


def backproject_depth_reference(
    depth_m: np.ndarray, fx: float, fy: float, cx: float, cy: float, max_rel_jump: float = 0.05
) -> tuple[np.ndarray, np.ndarray, int]:
    """Pure-numpy twin of :func:`backproject_depth` (tests only)."""
    depth = _check_depth(depth_m)
    depth = np.where(np.isfinite(depth) & (depth > 0), depth, 0).astype(np.float32)
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    points = np.stack([(u - cx) / fx * depth, (v - cy) / fy * depth, depth], axis=-1).astype(np.float32)
    normals = np.zeros_like(points)
    p = points[1:-1, 1:-1]
    left, right = points[1:-1, :-2], points[1:-1, 2:]
    top, bottom = points[:-2, 1:-1], points[2:, 1:-1]
    z = p[..., 2]
    ok = (z > 0) & (left[..., 2] > 0) & (right[..., 2] > 0) & (top[..., 2] > 0) & (bottom[..., 2] > 0)
    jump = 2 * max_rel_jump * z
    ok &= (np.abs(right[..., 2] - left[..., 2]) <= jump) & (np.abs(bottom[..., 2] - top[..., 2]) <= jump)
    n = np.cross(right - left, bottom - top)
    length = np.linalg.norm(n, axis=-1)
    ok &= length > 0
    n = n / np.where(length > 0, length, 1)[..., None]
    sign = np.where(np.sum(n * p, axis=-1) > 0, -1.0, 1.0)[..., None]
    normals[1:-1, 1:-1] = np.where(ok[..., None], sign * n, 0)
    return points, normals, int((depth > 0).sum())
