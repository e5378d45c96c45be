"""SE(3) on 4×4 float64 matrices; twists are ``(rho, phi)``: translation part first, metres/radians.

Naming: ``b_from_a`` maps coordinates in frame ``a`` to frame ``b``; ``b_from_a @ a_from_c = b_from_c``.
Quaternions are ``xyzw`` (Hamilton, as SciPy and TUM).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def make_transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """4×4 transform from a 3×3 rotation and a 3-vector translation (metres)."""
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = np.asarray(translation).reshape(3)
    return out


def invert(b_from_a: np.ndarray) -> np.ndarray:
    """``a_from_b`` of one (4×4) or many (N×4×4) rigid transforms."""
    rot = b_from_a[..., :3, :3]
    t = b_from_a[..., :3, 3]
    out = np.zeros_like(b_from_a, dtype=np.float64)
    rot_t = np.swapaxes(rot, -1, -2)
    out[..., :3, :3] = rot_t
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rot_t, t)
    out[..., 3, 3] = 1.0
    return out


def transform_points(b_from_a: np.ndarray, points_in_a: np.ndarray) -> np.ndarray:
    """Applies a 4×4 transform to N×3 points."""
    return points_in_a @ b_from_a[:3, :3].T + b_from_a[:3, 3]


def quat_xyzw_to_matrix(quat_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrices (…×3×3) from quaternions (…×4, xyzw; normalised here)."""
    return Rotation.from_quat(np.asarray(quat_xyzw, dtype=np.float64)).as_matrix()


def matrix_to_quat_xyzw(rotation: np.ndarray) -> np.ndarray:
    """Quaternions (…×4, xyzw, w >= 0) from rotation matrices (…×3×3)."""
    quat = Rotation.from_matrix(np.asarray(rotation, dtype=np.float64)).as_quat()
    return np.where(quat[..., 3:4] < 0, -quat, quat)


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def exp_se3(twist: np.ndarray) -> np.ndarray:
    """Exponential map of a 6-vector twist ``(rho, phi)`` to a 4×4 transform."""
    twist = np.asarray(twist, dtype=np.float64).reshape(6)
    rho, phi = twist[:3], twist[3:]
    theta = np.linalg.norm(phi)
    W = _skew(phi)
    if theta < 1e-8:
        R = np.eye(3) + W
        V = np.eye(3) + 0.5 * W
    else:
        a = np.sin(theta) / theta
        b = (1 - np.cos(theta)) / theta**2
        c = (1 - a) / theta**2
        R = np.eye(3) + a * W + b * W @ W
        V = np.eye(3) + b * W + c * W @ W
    return make_transform(R, V @ rho)


def log_se3(transform: np.ndarray) -> np.ndarray:
    """Logarithm of a 4×4 rigid transform as a twist ``(rho, phi)``."""
    R = transform[:3, :3]
    phi = Rotation.from_matrix(R).as_rotvec()
    theta = np.linalg.norm(phi)
    W = _skew(phi)
    if theta < 1e-8:
        V_inv = np.eye(3) - 0.5 * W
    else:
        half = theta / 2
        V_inv = np.eye(3) - 0.5 * W + (1 - half / np.tan(half)) / theta**2 * W @ W
    return np.concatenate([V_inv @ transform[:3, 3], phi])
