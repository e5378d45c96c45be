"""Measurement rows of the residuals: stereo coordinate, informations, segment orientation."""

from __future__ import annotations

import dataclasses

import numpy as np

from mgslam.config.tracking import TrackingConfig
from mgslam.features import FrameFeatures, LineFeatures, PointFeatures
from mgslam.tracking.observations import bf_of, frame_observations, orient_segments, solver_settings
from mgslam.types import Camera

CAMERA = Camera(500.0, 500.0, 319.5, 239.5, 640, 480)


def _features() -> FrameFeatures:
    points = PointFeatures(
        keypoints_px=np.array([[100.0, 50.0], [300.0, 200.0], [10.0, 10.0]], np.float32),
        octave=np.array([0, 2, 1], np.int32),
        response=np.zeros(3, np.float32),
        angle_deg=np.zeros(3, np.float32),
        descriptors=np.zeros((3, 32), np.uint8),
        depth_m=np.array([2.0, 0.0, 5.0], np.float32),
        points_in_cam=np.zeros((3, 3), np.float32),
    )
    lines = LineFeatures.from_segments(
        np.array([[0, 0, 100, 0], [0, 0, 0, 50]], np.float32),
        np.array([0, 1], np.int32),
        np.zeros((2, 32), np.uint8),
    )
    lines.valid_3d[0] = True
    lines.endpoints_in_cam[0] = [0, 0, 2, 1, 0, 2]
    lines.endpoint_sigma_m[0] = [0.001, 0.003]
    scale = (1.2 ** np.arange(8)).astype(np.float32)
    return FrameFeatures(points, lines, 640, 480, scale, np.array([1, 2], np.float32), {})


def test_point_rows_stereo_coordinate_and_information():
    config = TrackingConfig(use_stereo_coordinate=True)
    obs = frame_observations(_features(), CAMERA, config)
    assert (frame_observations(_features(), CAMERA, TrackingConfig()).point_obs[:, 2] < 0).all()
    bf = bf_of(CAMERA, config)
    assert bf == 0.08 * 500.0
    # Close point (2 m < 3.2 m): u_r = u - bf / z; no depth or far (5 m): mono.
    np.testing.assert_allclose(obs.point_obs[0], [100.0, 50.0, 100.0 - bf / 2.0])
    assert obs.point_obs[1, 2] < 0 and obs.point_obs[2, 2] < 0
    np.testing.assert_allclose(obs.point_info, [1.0, 1.2**-4, 1.2**-2], rtol=1e-6)


def test_line_rows():
    config = TrackingConfig()
    obs = frame_observations(_features(), CAMERA, config)
    np.testing.assert_allclose(obs.line_2d[0], [0.0, 1.0, 0.0], atol=1e-12)  # the line y = 0
    np.testing.assert_allclose(obs.line_info_2d, [1.0, 0.25])
    assert np.isnan(obs.line_3d[1]).all() and obs.line_info_3d[1] == 0
    # sigma = max(mean endpoint sigma, floor * z^2) = max(0.002, 0.003 * 4).
    np.testing.assert_allclose(obs.line_info_3d[0], 1 / 0.012**2)
    coarse = frame_observations(_features(), CAMERA, dataclasses.replace(config, line_sigma_3d_floor_m=1e-4))
    np.testing.assert_allclose(coarse.line_info_3d[0], 1 / 0.002**2)
    off = frame_observations(
        _features(),
        CAMERA,
        dataclasses.replace(config, use_line_reprojection=False, use_line_backprojection=False),
    )
    assert not off.line_info_2d.any() and not off.line_info_3d.any()


def test_orient_segments_pairs_endpoints_with_landmark_ends():
    landmark = np.array([[0.0, 0.0, 2.0, 1.0, 0.0, 2.0]])
    forward = np.array([[0.1, 0.0, 2.0, 0.9, 0.0, 2.0]])
    backward = forward[:, [3, 4, 5, 0, 1, 2]]
    np.testing.assert_array_equal(orient_segments(backward, landmark, np.eye(4)), forward)
    np.testing.assert_array_equal(orient_segments(forward, landmark, np.eye(4)), forward)
    nan = np.full((1, 6), np.nan)
    assert np.isnan(orient_segments(nan, landmark, np.eye(4))).all()


def test_solver_settings_follow_config():
    config = TrackingConfig(pose_rounds=3, ba_iterations=6, line_beta=0.2)
    pose = solver_settings(CAMERA, config)
    ba = solver_settings(CAMERA, config, bundle_adjustment=True)
    assert pose.rounds == 3 and pose.beta == 0.2 and pose.fx == 500.0
    assert ba.iterations == 6 and ba.rounds == config.ba_rounds
