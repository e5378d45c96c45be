"""Manhattan axes from undirected 3D directions (paper Algorithm 1, lines 1–8).

Directions are clustered with k-means (k = 3, scikit-learn) on their outer products
``d dᵀ`` — a sign-invariant embedding (``d`` and ``-d`` map to the same point, and the Euclidean
distance between two embeddings is ``sqrt(2 (1 - cos² θ))``). Each cluster's axis is the principal
eigenvector of its weighted scatter; the three axes are orthogonalised to the nearest rotation
(SVD). A few refinement rounds then re-assign every direction to its nearest axis of the rotation,
drop those farther than ``inlier_deg``, and re-fit, so clutter off the three axes does not bias them.
"""

from __future__ import annotations

import numpy as np
from sklearn.cluster import KMeans

_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _embed(directions: np.ndarray) -> np.ndarray:
    """N×6 sign-invariant embedding of N×3 unit vectors (upper triangle of d dᵀ, off-diagonals × √2)."""
    scale = np.array([1, 1, 1, np.sqrt(2), np.sqrt(2), np.sqrt(2)])
    return np.stack([directions[:, i] * directions[:, j] for i, j in _PAIRS], axis=1) * scale


def _principal(directions: np.ndarray, weights: np.ndarray) -> np.ndarray:
    scatter = (directions * weights[:, None]).T @ directions
    return np.linalg.eigh(scatter)[1][:, -1]


def nearest_rotation(columns: np.ndarray) -> np.ndarray:
    """The rotation closest (Frobenius) to the 3×3 ``columns``, with det +1."""
    u, _, vt = np.linalg.svd(columns)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    return u @ np.diag([1.0, 1.0, d]) @ vt


def _right_handed(axes: np.ndarray) -> np.ndarray:
    """``axes`` with its last column negated when it is a reflection (the signs of axes are free)."""
    return axes * np.array([1.0, 1.0, -1.0]) if np.linalg.det(axes) < 0 else axes


def fit_manhattan_axes(
    directions: np.ndarray,
    weights: np.ndarray | None = None,
    *,
    inlier_deg: float = 10.0,
    refine_rounds: int = 3,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Three orthogonal axes that best explain undirected ``directions``.

    Args:
        directions: N×3 directions (any length, any sign; N >= 3), world frame.
        weights: N non-negative weights (e.g. segment length × observations), default 1.
        inlier_deg: a direction farther than this from every axis does not vote in the refinement.
        refine_rounds: assign-and-refit rounds after k-means.
        seed: k-means seed (deterministic).

    Returns:
        ``(R, inliers)``: R 3×3 rotation whose columns are the axes (world frame; order and signs
        arbitrary, see :func:`mgslam.structure.calibration.orient_axes`), and N bool, the directions
        within ``inlier_deg`` of an axis at the end.
    """
    d = np.asarray(directions, dtype=np.float64)
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    w = np.ones(len(d)) if weights is None else np.asarray(weights, dtype=np.float64)
    labels = KMeans(n_clusters=3, n_init=10, random_state=seed).fit(_embed(d), sample_weight=w).labels_
    axes = np.stack([_principal(d[labels == k], w[labels == k]) for k in range(3)], axis=1)
    R = nearest_rotation(_right_handed(axes))
    cos_min = np.cos(np.deg2rad(inlier_deg))
    inliers = np.ones(len(d), bool)
    for _ in range(refine_rounds):
        cosines = np.abs(d @ R)
        labels, inliers = np.argmax(cosines, axis=1), cosines.max(axis=1) >= cos_min
        axes = R.copy()
        for k in range(3):
            members = inliers & (labels == k)
            if members.sum() >= 2:
                axis = _principal(d[members], w[members])
                axes[:, k] = axis * np.sign(axis @ R[:, k] or 1.0)
        R = nearest_rotation(axes)
    return R, inliers
