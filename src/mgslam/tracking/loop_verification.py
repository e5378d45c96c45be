"""SE(3) verification of a loop (or relocalisation) candidate from 3D-3D matches (RGB-D: no scale).

Matched keypoints of the query keyframe and the candidate, both back-projected with their depth,
give points ``x_in_query[i] <-> x_in_candidate[i]``. RANSAC draws minimal samples of 3
non-collinear pairs, fits ``candidate_from_query`` in closed form (Umeyama without scale,
:func:`mgslam.geometry.umeyama_alignment`), counts the pairs whose residual
``|candidate_from_query x_q - x_c|`` is below their tolerance (``tolerance_m`` plus
``tolerance_per_depth2`` times the squared depth, as RGB-D depth noise grows with z²), stops
adaptively at the wanted confidence, then refits on the inliers until the inlier set is stable.
The candidate is accepted when at least ``min_inliers`` pairs agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.config.loop import VerificationConfig
from mgslam.errors import TrackingError
from mgslam.geometry import umeyama_alignment

#: A sample is degenerate when its triangle's area is below this (m²).
_MIN_SAMPLE_AREA_M2 = 1e-6


@dataclass(frozen=True)
class LoopVerification:
    """The result of :func:`verify_loop_candidate`.

    Attributes:
        accepted: at least ``min_inliers`` pairs agree with ``candidate_from_query``.
        candidate_from_query: 4×4 float64 rigid transform (identity when no sample was usable).
        inliers: N bool, the pairs within their tolerance.
        n_inliers: ``inliers.sum()``.
        rmse_m: RMS residual of the inliers (metres; inf without inliers).
        iterations: samples drawn.
    """

    accepted: bool
    candidate_from_query: np.ndarray
    inliers: np.ndarray
    n_inliers: int
    rmse_m: float
    iterations: int


def _residuals(candidate_from_query: np.ndarray, x_q: np.ndarray, x_c: np.ndarray) -> np.ndarray:
    moved = x_q @ candidate_from_query[:3, :3].T + candidate_from_query[:3, 3]
    return np.linalg.norm(moved - x_c, axis=1)


def _fit(x_q: np.ndarray, x_c: np.ndarray) -> np.ndarray:
    return umeyama_alignment(x_q, x_c, with_scale=False).matrix()


def verify_loop_candidate(
    points_in_query: np.ndarray,
    points_in_candidate: np.ndarray,
    settings: VerificationConfig | None = None,
) -> LoopVerification:
    """Estimates ``candidate_from_query`` from N matched 3D points and says whether it holds.

    Args:
        points_in_query: N×3 points in the query keyframe's camera frame (metres).
        points_in_candidate: N×3 matched points in the candidate keyframe's camera frame.
        settings: RANSAC settings.

    Raises:
        TrackingError: the arrays are not N×3 of equal length or hold NaN / inf.
    """
    settings = settings or VerificationConfig()
    x_q = np.asarray(points_in_query, np.float64)
    x_c = np.asarray(points_in_candidate, np.float64)
    if x_q.ndim != 2 or x_q.shape[1:] != (3,) or x_q.shape != x_c.shape:
        raise TrackingError(f"loop verification: need two N×3 point arrays, got {x_q.shape} and {x_c.shape}")
    if not (np.isfinite(x_q).all() and np.isfinite(x_c).all()):
        raise TrackingError("loop verification: matched points hold NaN or inf (points without depth?)")
    n = x_q.shape[0]
    tolerance = settings.tolerance_m + settings.tolerance_per_depth2 * x_c[:, 2] ** 2
    best = np.eye(4)
    best_inliers = np.zeros(n, bool)
    rng = np.random.default_rng(settings.seed)
    needed, it = settings.max_iterations, 0
    while n >= 3 and it < min(needed, settings.max_iterations):
        it += 1
        sample = rng.choice(n, 3, replace=False)
        a, b, c = x_q[sample]
        if 0.5 * np.linalg.norm(np.cross(b - a, c - a)) < _MIN_SAMPLE_AREA_M2:
            continue
        T = _fit(x_q[sample], x_c[sample])
        inliers = _residuals(T, x_q, x_c) < tolerance
        if inliers.sum() > best_inliers.sum():
            best, best_inliers = T, inliers
            ratio = inliers.mean()
            miss = 1.0 - ratio**3
            needed = 0 if miss <= 0 else int(np.ceil(np.log(1 - settings.confidence) / np.log(miss)))
    for _ in range(settings.refine_rounds):
        if best_inliers.sum() < 3:
            break
        T = _fit(x_q[best_inliers], x_c[best_inliers])
        inliers = _residuals(T, x_q, x_c) < tolerance
        if inliers.sum() < best_inliers.sum():
            break
        stable = np.array_equal(inliers, best_inliers)
        best, best_inliers = T, inliers
        if stable:
            break
    k = int(best_inliers.sum())
    rmse = float(np.sqrt(np.mean(_residuals(best, x_q, x_c)[best_inliers] ** 2))) if k else float("inf")
    return LoopVerification(k >= settings.min_inliers, best, best_inliers, k, rmse, it)
