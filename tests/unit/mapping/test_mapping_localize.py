"""localize_frame recovers a perturbed pose against a map whose render is the frame itself."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from mgslam.geometry import make_transform
from mgslam.mapping.localize import localize_frame
from mgslam.render import GaussianParams, render
from mgslam.types import Camera

CAMERA = Camera(fx=90.0, fy=90.0, cx=47.5, cy=35.5, width=96, height=72)


def cloud_map(seed: int = 0, n: int = 4000) -> GaussianParams:
    """Random opaque Gaussians 1.5–3 m in front of the identity camera, random colours."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(1.5, 3.0, n)
    xy = rng.uniform(-0.6, 0.6, (n, 2)) * z[:, None]
    means = np.column_stack([xy, z])
    return GaussianParams(
        means=torch.tensor(means, dtype=torch.float32),
        log_scales=torch.full((n, 3), float(np.log(0.03)), dtype=torch.float32),
        quats_xyzw=torch.tensor(Rotation.random(n, random_state=seed).as_quat(), dtype=torch.float32),
        opacity_logits=torch.full((n,), 2.0, dtype=torch.float32),
        colors=torch.tensor(rng.uniform(0, 1, (n, 3)), dtype=torch.float32),
    )


def frame_of(gaussians: GaussianParams, world_from_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    with torch.no_grad():
        out = render(gaussians, CAMERA, world_from_cam)
    rgb = np.round(out.color.clamp(0, 1).numpy() * 255).astype(np.uint8)
    return rgb, out.expected_depth().numpy().astype(np.float32)


def perturbed(translation_m: np.ndarray, angle_deg: float, axis: np.ndarray) -> np.ndarray:
    rotation = Rotation.from_rotvec(np.radians(angle_deg) * axis / np.linalg.norm(axis)).as_matrix()
    return make_transform(rotation, translation_m)


def pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    angle = float(np.degrees(Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).magnitude()))
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), angle


def test_localize_recovers_a_centimetre_and_a_third_of_a_degree() -> None:
    gaussians = cloud_map()
    truth = np.eye(4)
    rgb, depth = frame_of(gaussians, truth)
    guess = perturbed(np.array([0.012, -0.008, 0.01]), 0.35, np.array([0.3, 1.0, -0.2]))
    start_m, start_deg = pose_error(guess, truth)
    result = localize_frame(gaussians, CAMERA, guess, rgb, depth, iters=120)
    end_m, end_deg = pose_error(result.world_from_cam, truth)
    assert end_m < 0.2 * start_m and end_deg < 0.25 * start_deg
    assert result.loss_end < 0.5 * result.loss_start
    correction = (result.correction_m, result.correction_deg)
    np.testing.assert_allclose(pose_error(result.world_from_cam, guess), correction, rtol=1e-9, atol=1e-12)


def test_localize_keeps_the_true_pose_and_leaves_the_map_alone() -> None:
    gaussians = cloud_map(seed=1)
    means = gaussians.means.clone()
    rgb, depth = frame_of(gaussians, np.eye(4))
    result = localize_frame(gaussians, CAMERA, np.eye(4), rgb, depth, iters=30)
    drift_m, drift_deg = pose_error(result.world_from_cam, np.eye(4))
    assert drift_m < 2e-3 and drift_deg < 0.05
    assert torch.equal(gaussians.means, means) and gaussians.means.grad is None


def test_zero_iterations_return_the_guess() -> None:
    gaussians = cloud_map(seed=2, n=200)
    rgb, depth = frame_of(gaussians, np.eye(4))
    guess = perturbed(np.array([0.01, 0.0, 0.0]), 0.0, np.array([0.0, 0.0, 1.0]))
    result = localize_frame(gaussians, CAMERA, guess, rgb, depth, iters=0)
    np.testing.assert_allclose(result.world_from_cam, guess, atol=1e-12)
    assert result.correction_m == pytest.approx(0.0, abs=1e-12) and np.isnan(result.loss_start)
