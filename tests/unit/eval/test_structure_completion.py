"""Structure-completion figures: mesh sampling, axis error, completion / precision on known maps."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mgslam.eval.structure_completion import (
    THRESHOLD_M,
    _figures,
    _observed_floor_tilt_deg,
    axis_error_deg,
    est_from_gt_pose_alignment,
    rotation_angle_deg,
    sample_mesh,
)
from mgslam.eval.trajectory import evaluate_trajectory
from mgslam.geometry import exp_se3
from mgslam.io.ply_gaussians import GaussianArrays
from mgslam.mapping.semantics import SEMANTIC_CODES
from mgslam.types import SEMANTIC_CLASSES


def _gaussians(means: np.ndarray) -> GaussianArrays:
    n = len(means)
    return GaussianArrays(
        means=means.astype(np.float32),
        log_scales=np.full((n, 3), -4.0, np.float32),
        quats_xyzw=np.tile([0, 0, 0, 1.0], (n, 1)).astype(np.float32),
        opacity_logits=np.full(n, 2.0, np.float32),
        sh_dc=np.zeros((n, 3), np.float32),
    )


def test_mesh_samples_are_area_uniform_and_on_the_faces():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [3, 0, 0], [3, 3, 0], [0, 3, 0]], float)
    triangles = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])  # unit square, and a 4.5 m² triangle
    points, faces = sample_mesh(vertices, triangles, 20000, np.random.default_rng(0))
    assert np.mean(faces == 2) == pytest.approx(4.5 / 5.5, abs=0.01)
    square = points[faces < 2]
    assert square.min() >= 0 and square[:, :2].max() <= 1 and np.abs(points[:, 2]).max() == 0
    assert np.mean(square[:, 0] < 0.5) == pytest.approx(0.5, abs=0.02)


def test_axis_error_is_the_angle_to_the_nearest_axis_whatever_the_order_and_sign():
    truth = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    estimate = truth[:, [1, 2, 0]] * np.array([-1, 1, -1]) @ np.eye(3)
    assert axis_error_deg(estimate, truth) == pytest.approx(0.0, abs=1e-6)
    tilted = Rotation.from_euler("x", 1.5, degrees=True).as_matrix() @ truth
    assert axis_error_deg(tilted, truth) == pytest.approx(1.5, abs=1e-6)


def test_pose_alignment_of_a_trajectory_is_the_transform_between_its_poses():
    # A level path (every camera at 1.6 m) whose estimate is the truth moved by a known tilted
    # transform: the structure evaluation's alignment gives back exactly that transform.
    rng = np.random.default_rng(1)
    gt = np.stack([exp_se3(np.r_[rng.uniform(0, 1, 2), 1.6, 0, 0, rng.uniform(-3, 3)]) for _ in range(20)])
    est_from_gt = exp_se3(np.array([0.4, -1.0, 0.2, 0.02, -0.01, 0.8]))
    est = est_from_gt @ gt
    timestamps = np.arange(20) * 0.1
    found = est_from_gt_pose_alignment(evaluate_trajectory(timestamps, gt, timestamps, est))
    np.testing.assert_allclose(found, est_from_gt, atol=1e-10)


def test_rotation_angle_between_two_rotations():
    a = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    b = Rotation.from_rotvec(np.deg2rad(2.5) * np.array([0.6, 0.8, 0])).as_matrix() @ a
    assert rotation_angle_deg(a, b) == pytest.approx(2.5, abs=1e-9)
    assert rotation_angle_deg(a, a) == pytest.approx(0.0, abs=1e-6)


def test_observed_floor_tilt_is_the_angle_of_the_labelled_floor_to_the_true_up_axis():
    # A 4 m × 3 m floor tilted by 1.2° about x, and a vertical wall (labelled wall, ignored); the
    # estimate's world is the truth turned 30° about y, so the true up axis must be moved with it.
    rng = np.random.default_rng(2)
    xy = rng.uniform([0, 0], [4, 3], size=(500, 2))
    floor = np.column_stack([xy, xy[:, 1] * np.tan(np.deg2rad(1.2)) + rng.normal(0, 1e-4, 500)])
    wall = np.column_stack([np.zeros(200), rng.uniform(0, 3, (200, 2))])
    gaussians = _gaussians(np.vstack([floor, wall]))
    codes = np.array([SEMANTIC_CODES["floor"]] * 500 + [SEMANTIC_CODES["wall"]] * 200, np.float32)
    est_from_gt = np.eye(4)
    est_from_gt[:3, :3] = Rotation.from_euler("y", 30, degrees=True).as_matrix()
    means_in_est = floor @ est_from_gt[:3, :3].T
    gaussians = dataclasses.replace(
        gaussians, means=np.vstack([means_in_est, wall]).astype(np.float32), semantics=codes
    )
    tilt = _observed_floor_tilt_deg(gaussians, est_from_gt, np.array([0.0, 0, 1]))
    assert tilt == pytest.approx(1.2, abs=0.01)
    unlabelled = dataclasses.replace(gaussians, semantics=None)
    assert _observed_floor_tilt_deg(unlabelled, est_from_gt, np.array([0.0, 0, 1])) is None


def test_completion_and_precision_of_half_a_floor():
    rng = np.random.default_rng(0)
    samples = np.column_stack([rng.uniform(0, 2, 4000), rng.uniform(0, 1, 4000), np.zeros(4000)])
    labels = np.full(4000, SEMANTIC_CLASSES["floor"], np.uint8)
    grid = np.stack(np.meshgrid(np.arange(0, 1, 0.02), np.arange(0, 1, 0.02)), -1).reshape(-1, 2)
    half = np.column_stack([grid, np.zeros(len(grid))])
    outlier = np.array([[0.5, 0.5, 1.0]])  # 1 m above the floor
    figures = _figures(_gaussians(np.vstack([half, outlier])), samples, labels)
    assert figures.floor_completion == pytest.approx(0.5 + THRESHOLD_M / 2, abs=0.03)
    assert figures.precision == pytest.approx(len(half) / (len(half) + 1))
    assert figures.accuracy_cm < 1.5 + 100 / len(half)
