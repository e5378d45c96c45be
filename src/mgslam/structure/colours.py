"""Colours of the new Gaussians from the observed ones on the same surface.

Three predictors share one signature ``predict(observed_xy, observed_rgb, query_xy, grid) -> rgb``
(in-plane Manhattan coordinates in metres, RGB in [0, 1]):

- ``knn``: inverse-distance-weighted mean of the ``k`` nearest observed Gaussians (the baseline);
- ``pointnet``: the paper's PointNet++ regressor trained per surface (:mod:`.pointnet`);
- ``patch``: exemplar-based inpainting of the surface's orthographic texture (:mod:`.inpaint`).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def knn_colours(
    observed_xy: np.ndarray, observed_rgb: np.ndarray, query_xy: np.ndarray, k: int
) -> np.ndarray:
    """K×3 inverse-distance-weighted mean colour of the ``k`` nearest observed points."""
    if len(query_xy) == 0:
        return np.zeros((0, 3))
    k = min(k, len(observed_xy))
    dist, idx = cKDTree(observed_xy).query(query_xy, k=k)
    dist, idx = dist.reshape(len(query_xy), k), idx.reshape(len(query_xy), k)
    weights = 1.0 / np.maximum(dist, 1e-4)
    return np.einsum("nk,nkc->nc", weights, observed_rgb[idx]) / weights.sum(axis=1, keepdims=True)


def rasterise(
    xy_m: np.ndarray, rgb: np.ndarray, weights: np.ndarray, lo_m: np.ndarray, spacing_m: float, shape: tuple
) -> tuple[np.ndarray, np.ndarray]:
    """The weighted mean colour per grid cell: ``(H×W×3 texture, H×W bool known)``.

    Cells are ``spacing_m`` squares from ``lo_m`` (row = y, column = x); points outside are dropped.
    """
    h, w = shape
    cols = np.floor((xy_m[:, 0] - lo_m[0]) / spacing_m).astype(np.int64)
    rows = np.floor((xy_m[:, 1] - lo_m[1]) / spacing_m).astype(np.int64)
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    flat = rows[inside] * w + cols[inside]
    total = np.bincount(flat, weights=weights[inside], minlength=h * w)
    texture = np.stack(
        [np.bincount(flat, weights=weights[inside] * rgb[inside, c], minlength=h * w) for c in range(3)],
        axis=1,
    )
    known = total > 0
    texture[known] /= total[known, None]
    return texture.reshape(h, w, 3), known.reshape(h, w)
