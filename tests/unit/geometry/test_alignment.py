import numpy as np
import pytest

from mgslam.errors import EvaluationError
from mgslam.geometry import Similarity, exp_se3, pose_alignment, umeyama_alignment


def _random_similarity(rng, scale=1.0):
    T = exp_se3(rng.normal(size=6) * np.array([2, 2, 2, 1, 1, 1]))
    return Similarity(rotation=T[:3, :3], translation=T[:3, 3], scale=scale)


def _sum_squared_error(sim, points_in_a, points_in_b):
    return float(np.sum((sim.transform_points(points_in_a) - points_in_b) ** 2))


def test_recovers_rigid_transform_exactly(rng):
    true = _random_similarity(rng)
    points_in_a = rng.normal(size=(50, 3))
    found = umeyama_alignment(points_in_a, true.transform_points(points_in_a))
    np.testing.assert_allclose(found.rotation, true.rotation, atol=1e-12)
    np.testing.assert_allclose(found.translation, true.translation, atol=1e-12)
    assert found.scale == 1.0
    assert np.linalg.det(found.rotation) == pytest.approx(1.0, abs=1e-12)


def test_recovers_similarity_transform_exactly(rng):
    true = _random_similarity(rng, scale=2.7)
    points_in_a = rng.normal(size=(20, 3))
    found = umeyama_alignment(points_in_a, true.transform_points(points_in_a), with_scale=True)
    assert found.scale == pytest.approx(2.7, rel=1e-12)
    np.testing.assert_allclose(found.matrix(), true.matrix(), atol=1e-11)


def test_minimal_three_points_and_reflection_case(rng):
    # Three points are coplanar: the cross-covariance has rank 2 and the determinant correction must
    # pick a rotation, never a reflection.
    true = _random_similarity(rng)
    points_in_a = np.array([[0.0, 0, 0], [1, 0, 0], [0, 2, 0]])
    found = umeyama_alignment(points_in_a, true.transform_points(points_in_a))
    np.testing.assert_allclose(found.matrix(), true.matrix(), atol=1e-12)
    # Mirror images cannot be aligned by a rotation: the result is still a proper rotation.
    mirrored = points_in_a * np.array([1, 1, -1]) + rng.normal(size=(3, 3))
    assert np.linalg.det(umeyama_alignment(points_in_a, mirrored).rotation) == pytest.approx(1.0)


def test_with_noise_is_close_and_least_squares_optimal(rng):
    true = _random_similarity(rng, scale=0.5)
    points_in_a = rng.uniform(-3, 3, size=(400, 3))
    points_in_b = true.transform_points(points_in_a) + rng.normal(scale=0.01, size=(400, 3))
    for with_scale in (False, True):
        found = umeyama_alignment(points_in_a, points_in_b, with_scale=with_scale)
        if with_scale:
            assert found.scale == pytest.approx(0.5, rel=1e-3)
            np.testing.assert_allclose(found.rotation, true.rotation, atol=2e-3)
            np.testing.assert_allclose(found.translation, true.translation, atol=2e-3)
        best = _sum_squared_error(found, points_in_a, points_in_b)
        # No small perturbation of the answer (rotation, translation, scale) does better.
        for _ in range(30):
            delta = exp_se3(rng.normal(scale=1e-4, size=6))
            scale = found.scale * (1 + rng.normal(scale=1e-4)) if with_scale else 1.0
            moved = Similarity(delta[:3, :3] @ found.rotation, found.translation + delta[:3, 3], scale)
            assert _sum_squared_error(moved, points_in_a, points_in_b) >= best


def test_transform_poses_keeps_them_rigid(rng):
    sim = _random_similarity(rng, scale=3.0)
    poses = np.stack([exp_se3(rng.normal(size=6)) for _ in range(4)])
    moved = sim.transform_poses(poses)
    np.testing.assert_allclose(moved[:, :3, 3], sim.transform_points(poses[:, :3, 3]), atol=1e-12)
    np.testing.assert_allclose(moved[:, :3, :3], sim.rotation @ poses[:, :3, :3], atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(moved[:, :3, :3]), 1.0, atol=1e-12)


@pytest.mark.parametrize(
    ("a", "b", "message"),
    [
        (np.zeros((2, 3)), np.zeros((2, 3)), "at least 3"),
        (np.zeros((5, 3)), np.zeros((4, 3)), "equal shape"),
        (np.full((5, 3), np.nan), np.zeros((5, 3)), "NaN"),
    ],
)
def test_bad_input_raises(a, b, message):
    with pytest.raises(EvaluationError, match=message):
        umeyama_alignment(a, b)


def test_scale_of_coincident_points_is_an_error():
    with pytest.raises(EvaluationError, match="coincide"):
        umeyama_alignment(np.ones((4, 3)), np.zeros((4, 3)), with_scale=True)


def _rotation(axis, angle_rad: float) -> np.ndarray:
    """Rotation by ``angle_rad`` about ``axis`` (any length)."""
    axis = np.asarray(axis, float)
    return exp_se3(np.r_[0.0, 0.0, 0.0, angle_rad * axis / np.linalg.norm(axis)])[:3, :3]


def _poses(rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
    poses = np.tile(np.eye(4), (len(positions), 1, 1))
    poses[:, :3, :3], poses[:, :3, 3] = rotations, positions
    return poses


def test_pose_alignment_recovers_a_rigid_transform_exactly(rng):
    true = _random_similarity(rng)
    a = np.stack([exp_se3(rng.normal(size=6)) for _ in range(7)])
    found = pose_alignment(a, true.transform_poses(a))
    np.testing.assert_allclose(found.matrix(), true.matrix(), atol=1e-12)


def test_pose_alignment_rotation_is_the_circular_mean_about_a_common_axis(rng):
    # R_b,i = Rz(θ_i) R_a,i: Σ R_b,i R_a,iᵀ = Σ Rz(θ_i), whose nearest rotation is Rz(atan2(Σ sin, Σ cos)).
    angles = np.array([0.10, 0.25, -0.05, 0.40])
    a = np.stack([exp_se3(rng.normal(size=6)) for _ in angles])
    b = a.copy()
    b[:, :3, :3] = np.stack([_rotation([0, 0, 1], t) for t in angles]) @ a[:, :3, :3]
    found = pose_alignment(a, b)
    mean = np.arctan2(np.sin(angles).sum(), np.cos(angles).sum())
    np.testing.assert_allclose(found.rotation, _rotation([0, 0, 1], mean), atol=1e-12)
    np.testing.assert_allclose(found.translation, b[:, :3, 3].mean(0) - found.rotation @ a[:, :3, 3].mean(0))


def test_pose_alignment_fixes_the_tilt_that_positions_of_a_level_path_leave_loose():
    # Cameras at one height over a 0.6 m × 0.4 m patch, positions noisy by 1 cm, orientations by
    # 0.05°: the positions' Umeyama fit tilts by ~σ/extent (about a degree), the orientations' mean
    # by about 0.05° / sqrt(N).
    rng = np.random.default_rng(3)
    n = 60
    positions = np.column_stack([rng.uniform(0, 0.6, n), rng.uniform(0, 0.4, n), np.full(n, 1.6)])
    headings = rng.uniform(-3, 3, n)
    gt = _poses(np.stack([_rotation([0, 0, 1], h) @ _rotation([1, 0, 0], -1.8) for h in headings]), positions)
    tilt = _rotation([1, 0.3, 0], np.deg2rad(1.0))
    true = Similarity(tilt @ _rotation([0, 0, 1], 0.7), np.array([1.0, -2, 0.5]))  # est_from_gt
    est = true.transform_poses(gt)
    est[:, :3, 3] += rng.normal(scale=0.01, size=(n, 3))
    noise = np.stack([_rotation(rng.normal(size=3), np.deg2rad(0.05)) for _ in range(n)])
    est[:, :3, :3] = noise @ est[:, :3, :3]

    def tilt_deg(gt_from_est: Similarity) -> float:
        up = gt_from_est.rotation @ true.rotation @ np.array([0.0, 0, 1])
        return float(np.rad2deg(np.arccos(np.clip(up[2], -1, 1))))

    assert tilt_deg(pose_alignment(est, gt)) < 0.05
    assert tilt_deg(umeyama_alignment(est[:, :3, 3], gt[:, :3, 3])) > 0.3


@pytest.mark.parametrize(
    "a, b, message",
    [
        (np.zeros((0, 4, 4)), np.zeros((0, 4, 4)), "non-empty"),
        (np.tile(np.eye(4), (2, 1, 1)), np.tile(np.eye(4), (3, 1, 1)), "equal shape"),
        (np.full((2, 4, 4), np.nan), np.tile(np.eye(4), (2, 1, 1)), "NaN"),
    ],
)
def test_pose_alignment_bad_input_raises(a, b, message):
    with pytest.raises(EvaluationError, match=message):
        pose_alignment(a, b)
