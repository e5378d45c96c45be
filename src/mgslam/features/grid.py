"""Vectorised fixed-radius neighbour search in the image plane (uniform grid, no Python loops per point)."""

from __future__ import annotations

import numpy as np


def pairs_within_radius(
    query_xy: np.ndarray, radius_px: np.ndarray, ref_xy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """All (query, ref) index pairs with ``|query - ref| <= radius`` (vectorised grid search).

    Args:
        query_xy: Q×2 positions; radius_px: Q radii (or a scalar); ref_xy: R×2 positions.

    Returns:
        (query_index K int64, ref_index K int64), sorted by query.
    """
    q = query_xy.shape[0]
    radius = np.broadcast_to(np.asarray(radius_px, np.float64), (q,))
    if q == 0 or ref_xy.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    cell = max(float(radius.max()), 1.0)
    origin = ref_xy.min(axis=0).astype(np.float64) - cell
    ref_cell = np.floor((ref_xy - origin) / cell).astype(np.int64)
    n_cx = int(ref_cell[:, 0].max()) + 3
    n_cy = int(ref_cell[:, 1].max()) + 3
    ref_key = ref_cell[:, 1] * n_cx + ref_cell[:, 0]
    order = np.argsort(ref_key, kind="stable")
    starts = np.searchsorted(ref_key[order], np.arange(n_cx * n_cy + 1))
    q_cell = np.floor((query_xy - origin) / cell).astype(np.int64)
    qi_all, ri_all = [], []
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            cx = q_cell[:, 0] + dx
            cy = q_cell[:, 1] + dy
            inside = (cx >= 0) & (cx < n_cx) & (cy >= 0) & (cy < n_cy)
            key = np.where(inside, cy * n_cx + cx, 0)
            lo = np.where(inside, starts[key], 0)
            hi = np.where(inside, starts[key + 1], 0)
            counts = hi - lo
            total = int(counts.sum())
            if total == 0:
                continue
            qi = np.repeat(np.arange(q), counts)
            offset = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
            ri = order[np.repeat(lo, counts) + offset]
            qi_all.append(qi)
            ri_all.append(ri)
    if not qi_all:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    qi = np.concatenate(qi_all)
    ri = np.concatenate(ri_all)
    d2 = ((query_xy[qi] - ref_xy[ri]) ** 2).sum(axis=1)
    keep = d2 <= radius[qi] ** 2
    qi, ri = qi[keep], ri[keep]
    order = np.argsort(qi, kind="stable")
    return qi[order], ri[order]
