"""Ground-truth poses at frame timestamps: interpolated between close samples, else the nearest one."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from mgslam.io.association import DEFAULT_MAX_DT_S, associate_timestamps


def poses_at(
    gt_timestamps_s: np.ndarray,
    gt_world_from_cam: np.ndarray,
    query_s: np.ndarray,
    max_dt_s: float = DEFAULT_MAX_DT_S,
) -> list[np.ndarray | None]:
    """Ground-truth ``world_from_cam`` at each query time.

    A query that lies between two ground-truth samples both within ``max_dt_s`` of it gets the
    linear (translation) / slerp (rotation) interpolation of the two; one that matches a sample
    exactly gets that sample; otherwise the sample associated with it by
    :func:`~mgslam.io.association.associate_timestamps` (within ``max_dt_s``), or ``None``.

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
    matched_query, matched_gt = associate_timestamps(query, gt_t, max_dt_s=max_dt_s)
    for q, g in zip(matched_query, matched_gt, strict=True):
        out[q] = gt_world_from_cam[g].copy()
    right = np.searchsorted(gt_t, query, side="left")
    inside = (right > 0) & (right < len(gt_t))
    for q in np.flatnonzero(inside):
        j = right[q]
        t0, t1 = gt_t[j - 1], gt_t[j]
        if query[q] == t1 or query[q] - t0 > max_dt_s or t1 - query[q] > max_dt_s or t1 <= t0:
            continue
        a = (query[q] - t0) / (t1 - t0)
        pose = np.eye(4)
        rotations = Rotation.from_matrix(gt_world_from_cam[[j - 1, j], :3, :3])
        pose[:3, :3] = Slerp([0.0, 1.0], rotations)([a]).as_matrix()[0]
        pose[:3, 3] = (1 - a) * gt_world_from_cam[j - 1, :3, 3] + a * gt_world_from_cam[j, :3, 3]
        out[q] = pose
    return out
