"""Ground-truth poses at frame timestamps: interpolated between close samples, else the nearest one."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from mgslam.io.association import DEFAULT_MAX_DT_S


def sorted_by_time(timestamps_s: np.ndarray, world_from_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A trajectory (N timestamps, N×4×4) in increasing time order (stable), as :func:`poses_at` needs."""
    order = np.argsort(timestamps_s, kind="stable")
    return timestamps_s[order], world_from_cam[order]


def poses_at(
    gt_timestamps_s: np.ndarray,
    gt_world_from_cam: np.ndarray,
    query_s: np.ndarray,
    max_dt_s: float = DEFAULT_MAX_DT_S,
) -> list[np.ndarray | None]:
    """Ground-truth ``world_from_cam`` at each query time.

    A query that lies between two ground-truth samples both within ``max_dt_s`` of it gets the
    linear (translation) / slerp (rotation) interpolation of the two; otherwise the nearest sample
    when it is within ``max_dt_s`` (several queries may share it), else ``None``.

    Args:
        gt_timestamps_s: M sorted ground-truth timestamps, seconds.
        gt_world_from_cam: M×4×4 camera-to-world transforms.
        query_s: N timestamps, seconds.

    Returns:
        N entries: a 4×4 float64 transform or ``None`` where no ground truth is close enough.
    """
    gt_t = np.asarray(gt_timestamps_s, dtype=np.float64)
    query = np.asarray(query_s, dtype=np.float64)
    out: list[np.ndarray | None] = [None] * len(query)
    right = np.searchsorted(gt_t, query, side="left")
    for q, t in enumerate(query):
        j = right[q]
        if 0 < j < len(gt_t) and gt_t[j] != t and t - gt_t[j - 1] <= max_dt_s and gt_t[j] - t <= max_dt_s:
            out[q] = _interpolate(
                gt_world_from_cam[j - 1], gt_world_from_cam[j], (t - gt_t[j - 1]) / (gt_t[j] - gt_t[j - 1])
            )
            continue
        near = [k for k in (j - 1, j) if 0 <= k < len(gt_t) and abs(gt_t[k] - t) <= max_dt_s]
        if near:
            out[q] = gt_world_from_cam[min(near, key=lambda k: abs(gt_t[k] - t))].copy()
    return out


def _interpolate(a_world_from_cam: np.ndarray, b_world_from_cam: np.ndarray, fraction: float) -> np.ndarray:
    pose = np.eye(4)
    rotations = Rotation.from_matrix(np.stack([a_world_from_cam[:3, :3], b_world_from_cam[:3, :3]]))
    pose[:3, :3] = Slerp([0.0, 1.0], rotations)([fraction]).as_matrix()[0]
    pose[:3, 3] = (1 - fraction) * a_world_from_cam[:3, 3] + fraction * b_world_from_cam[:3, 3]
    return pose
