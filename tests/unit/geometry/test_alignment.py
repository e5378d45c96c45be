import numpy as np
import pytest

from mgslam.errors import EvaluationError
from mgslam.geometry import Similarity, exp_se3, umeyama_alignment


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
