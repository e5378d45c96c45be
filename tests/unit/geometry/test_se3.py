import numpy as np

from mgslam.geometry import exp_se3, invert, log_se3, matrix_to_quat_xyzw, quat_xyzw_to_matrix


def test_exp_log_round_trip(rng):
    for _ in range(20):
        twist = rng.normal(size=6) * np.array([1, 1, 1, 0.8, 0.8, 0.8])
        np.testing.assert_allclose(log_se3(exp_se3(twist)), twist, atol=1e-9)


def test_exp_of_pure_rotation_about_z_is_closed_form():
    T = exp_se3([0, 0, 0, 0, 0, np.pi / 2])
    np.testing.assert_allclose(T[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)


def test_invert_composes_to_identity(rng):
    T = exp_se3(rng.normal(size=6))
    np.testing.assert_allclose(T @ invert(T), np.eye(4), atol=1e-12)
    many = np.stack([exp_se3(rng.normal(size=6)) for _ in range(5)])
    products = np.einsum("nij,njk->nik", many, invert(many))
    np.testing.assert_allclose(products, np.broadcast_to(np.eye(4), (5, 4, 4)), atol=1e-12)


def test_quaternion_xyzw_convention():
    # 90 degrees about x: q = (sin 45, 0, 0, cos 45) in xyzw.
    q = np.array([np.sqrt(0.5), 0, 0, np.sqrt(0.5)])
    R = quat_xyzw_to_matrix(q)
    np.testing.assert_allclose(R @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(matrix_to_quat_xyzw(R), q, atol=1e-12)
