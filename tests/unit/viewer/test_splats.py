"""3DGS PLY parameters to viser splats: closed-form covariances, colours and opacities."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mgslam.io.ply_gaussians import GaussianArrays, rgb_to_sh_dc
from mgslam.viewer.splats import splats_from_arrays


def _arrays(quats_xyzw, log_scales, logits, rgb):
    n = len(quats_xyzw)
    return GaussianArrays(
        means=np.arange(3 * n, dtype=np.float32).reshape(n, 3),
        log_scales=np.asarray(log_scales, np.float32),
        quats_xyzw=np.asarray(quats_xyzw, np.float32),
        opacity_logits=np.asarray(logits, np.float32),
        sh_dc=rgb_to_sh_dc(np.asarray(rgb, np.float32)),
    )


def test_covariance_is_rotated_diagonal_of_variances():
    # 90 degrees about z swaps the x and y standard deviations; the quaternion is left unnormalised.
    quat = 3.0 * Rotation.from_euler("z", 90, degrees=True).as_quat()
    splats = splats_from_arrays(_arrays([quat, [0, 0, 0, 1]], np.log([[1, 2, 3], [0.1, 0.2, 0.3]]), [0, 0],
                                        [[0.2, 0.4, 0.6]] * 2))
    np.testing.assert_allclose(splats.covariances[0], np.diag([4.0, 1.0, 9.0]), atol=1e-5)
    np.testing.assert_allclose(splats.covariances[1], np.diag([0.01, 0.04, 0.09]), atol=1e-7)


def test_covariance_matches_sampled_points(rng):
    """The second moment of points x = R S z (z standard normal) is the returned covariance."""
    quat = Rotation.from_rotvec([0.3, -0.7, 0.4]).as_quat()
    log_scales = np.log([[0.5, 0.2, 0.05]])
    splats = splats_from_arrays(_arrays([quat], log_scales, [0.0], [[0.5, 0.5, 0.5]]))
    samples = rng.standard_normal((200_000, 3)) * np.exp(log_scales) @ Rotation.from_quat(quat).as_matrix().T
    np.testing.assert_allclose(splats.covariances[0], samples.T @ samples / len(samples), atol=2e-3)


def test_colours_opacities_and_clamping():
    splats = splats_from_arrays(_arrays([[0, 0, 0, 1]] * 2, np.zeros((2, 3)), [0.0, np.log(3.0)],
                                        [[0.25, 0.5, 1.0], [-0.5, 1.5, 0.75]]))
    np.testing.assert_allclose(splats.rgbs, [[0.25, 0.5, 1.0], [0.0, 1.0, 0.75]], atol=1e-6)
    np.testing.assert_allclose(splats.opacities[:, 0], [0.5, 0.75], atol=1e-6)
    assert splats.opacities.shape == (2, 1) and splats.centers.dtype == np.float32


def test_subset_and_tint():
    splats = splats_from_arrays(_arrays([[0, 0, 0, 1]] * 3, np.zeros((3, 3)), [0, 0, 0], np.zeros((3, 3))))
    part = splats.subset(np.array([False, True, True]))
    assert len(part) == 2
    np.testing.assert_array_equal(part.centers, splats.centers[1:])
    np.testing.assert_allclose(part.tinted((1.0, 0.5, 0.0), amount=0.5).rgbs, [[0.5, 0.25, 0.0]] * 2)


def test_empty_map():
    empty = splats_from_arrays(_arrays(np.zeros((0, 4)), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3))))
    assert len(empty) == 0 and empty.covariances.shape == (0, 3, 3)


@pytest.mark.parametrize("angle_deg", [0, 45, 180])
def test_covariances_are_symmetric_positive_definite(angle_deg):
    quat = Rotation.from_euler("xyz", [angle_deg, 10, -20], degrees=True).as_quat()
    cov = splats_from_arrays(_arrays([quat], np.log([[0.3, 0.1, 0.02]]), [0], [[0, 0, 0]])).covariances[0]
    np.testing.assert_allclose(cov, cov.T, atol=1e-7)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(cov)), [0.02**2, 0.1**2, 0.3**2], rtol=1e-4)
