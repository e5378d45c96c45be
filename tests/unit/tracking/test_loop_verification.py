"""RANSAC + Umeyama (no scale) verification on known transforms with outliers."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.config.loop import VerificationConfig
from mgslam.errors import TrackingError
from mgslam.geometry import exp_se3, log_se3
from mgslam.geometry.se3 import invert
from mgslam.tracking.loop_verification import verify_loop_candidate


def _scene(rng, n=200, outlier_share=0.4, noise_m=0.005):
    candidate_from_query = exp_se3(np.r_[0.8, -0.3, 0.5, 0.2, -0.6, 0.4])
    x_q = rng.uniform([-2, -1.5, 0.5], [2, 1.5, 5.0], (n, 3))
    x_c = x_q @ candidate_from_query[:3, :3].T + candidate_from_query[:3, 3] + rng.normal(0, noise_m, (n, 3))
    outliers = rng.random(n) < outlier_share
    x_c[outliers] = rng.uniform([-2, -1.5, 0.5], [2, 1.5, 5.0], (outliers.sum(), 3))
    return candidate_from_query, x_q, x_c, outliers


@pytest.mark.parametrize("outlier_share", [0.0, 0.4, 0.7])
def test_recovers_the_known_transform_and_its_inliers(rng, outlier_share):
    truth, x_q, x_c, outliers = _scene(rng, outlier_share=outlier_share)
    result = verify_loop_candidate(x_q, x_c)
    assert result.accepted
    err = log_se3(invert(truth) @ result.candidate_from_query)
    assert np.linalg.norm(err[:3]) < 0.01 and np.linalg.norm(err[3:]) < np.deg2rad(0.3)
    # every true inlier is found; an outlier is accepted only when it happens to land within tolerance
    assert np.all(result.inliers[~outliers])
    moved = x_q @ truth[:3, :3].T + truth[:3, 3]
    near = np.linalg.norm(moved - x_c, axis=1) < 0.03 + 0.005 * x_c[:, 2] ** 2 + 0.02
    assert not np.any(result.inliers & outliers & ~near)
    assert result.rmse_m < 0.015
    np.testing.assert_allclose(
        result.candidate_from_query[:3, :3] @ result.candidate_from_query[:3, :3].T, np.eye(3), atol=1e-12
    )


def test_unrelated_matches_are_rejected(rng):
    x_q = rng.uniform([-2, -1.5, 0.5], [2, 1.5, 5.0], (150, 3))
    x_c = rng.uniform([-2, -1.5, 0.5], [2, 1.5, 5.0], (150, 3))
    result = verify_loop_candidate(x_q, x_c)
    assert not result.accepted and result.n_inliers < VerificationConfig().min_inliers


def test_is_deterministic_and_checks_its_input(rng):
    _, x_q, x_c, _ = _scene(rng)
    a, b = verify_loop_candidate(x_q, x_c), verify_loop_candidate(x_q, x_c)
    np.testing.assert_array_equal(a.candidate_from_query, b.candidate_from_query)
    assert verify_loop_candidate(x_q[:2], x_c[:2]).n_inliers == 0
    with pytest.raises(TrackingError, match="N×3"):
        verify_loop_candidate(x_q, x_c[:10])
    x_c[3, 1] = np.nan
    with pytest.raises(TrackingError, match="NaN"):
        verify_loop_candidate(x_q, x_c)
