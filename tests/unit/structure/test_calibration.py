"""Manhattan axes and calibration: sign-invariant clustering, nearest rotation, up axis, fallback."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from tests.unit.structure.synthetic_room import room_cameras, room_lines, room_map

from mgslam.config.structure import StructureConfig
from mgslam.io.line_landmarks import LineLandmarks
from mgslam.structure.axes import fit_manhattan_axes, nearest_rotation
from mgslam.structure.calibration import CalibrationError, calibrate, orient_axes

TILT = Rotation.from_euler("xyz", [23.0, -11.0, 37.0], degrees=True).as_matrix()


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.rad2deg(Rotation.from_matrix(a.T @ b).magnitude()))


def test_nearest_rotation_is_a_rotation_and_fixes_a_rotation():
    R = nearest_rotation(TILT + 0.05 * np.random.default_rng(0).normal(size=(3, 3)))
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(nearest_rotation(TILT), TILT, atol=1e-12)


def test_axes_from_noisy_signed_directions_with_clutter():
    rng = np.random.default_rng(1)
    axis = rng.integers(0, 3, 600)
    directions = TILT[:, axis].T * rng.choice([-1.0, 1.0], (600, 1))  # both signs of each axis
    directions = directions + rng.normal(0, np.deg2rad(1.0), directions.shape)
    clutter = rng.normal(size=(60, 3))
    R, inliers = fit_manhattan_axes(np.vstack([directions, clutter]))
    # Same axes up to order and sign: every column of R is parallel to one column of TILT.
    assert np.abs(R.T @ TILT).max(axis=1).min() > np.cos(np.deg2rad(0.3))
    assert inliers[:600].mean() > 0.99 and inliers[600:].mean() < 0.5


def test_orient_axes_puts_up_last_and_x_along_world_x():
    shuffled = TILT[:, [2, 0, 1]] * np.array([-1.0, 1.0, -1.0])
    R = orient_axes(nearest_rotation(shuffled), up_hint_in_world=TILT[:, 2] + 0.1 * TILT[:, 0])
    np.testing.assert_allclose(R, TILT, atol=1e-9)


def test_tilted_room_is_calibrated_back_to_axis():
    lines = room_lines(TILT, noise_deg=0.5)
    calib = calibrate(lines, room_map(TILT), room_cameras(TILT), StructureConfig())
    assert calib.source == "lines"
    assert _angle_deg(calib.R_world_from_manhattan, TILT) < 0.3


def test_short_lines_fall_back_to_flat_gaussian_normals():
    lines = room_lines(TILT)
    short = LineLandmarks(
        lines.endpoints_in_world[:, :1].repeat(2, axis=1) + np.array([[0, 0, 0], [0.01, 0, 0]]), lines.n_obs
    )
    calib = calibrate(short, room_map(TILT), room_cameras(TILT), StructureConfig())
    assert calib.source == "gaussian_normals"
    assert _angle_deg(calib.R_world_from_manhattan, TILT) < 0.1


def test_no_lines_and_no_flat_gaussians_is_an_error():
    gaussians = room_map(TILT)
    gaussians.log_scales[:] = np.log(0.01)  # isotropic: no normals
    empty = LineLandmarks(np.zeros((0, 2, 3)), np.zeros(0, np.int64))
    with pytest.raises(CalibrationError, match="too few"):
        calibrate(empty, gaussians, room_cameras(TILT), StructureConfig())
