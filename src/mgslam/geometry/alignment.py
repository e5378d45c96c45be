"""Umeyama alignment of corresponding 3D point sets: rigid SE(3) or similarity Sim(3).

Closed form of S. Umeyama, "Least-squares estimation of transformation parameters between two
point patterns", IEEE TPAMI 13(4), 1991: the transform ``b_from_a`` (rotation ``R``, translation
``t``, optional scale ``s``) that minimises ``sum_i ||x_in_b[i] - (s R x_in_a[i] + t)||^2``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from mgslam.errors import EvaluationError

logger = logging.getLogger(__name__)

#: Relative size under which a singular value of the cross-covariance counts as zero.
_RANK_TOLERANCE = 1e-10


@dataclass(frozen=True)
class Similarity:
    """A similarity transform ``x_in_b = scale * rotation @ x_in_a + translation``.

    Attributes:
        rotation: 3×3 float64 rotation matrix (det +1).
        translation: 3-vector float64, metres in frame ``b``.
        scale: positive scalar (1.0 for a rigid transform).
    """

    rotation: np.ndarray
    translation: np.ndarray
    scale: float = 1.0

    def matrix(self) -> np.ndarray:
        """4×4 float64 matrix ``[[s R, t], [0, 1]]`` acting on homogeneous points."""
        out = np.eye(4)
        out[:3, :3] = self.scale * self.rotation
        out[:3, 3] = self.translation
        return out

    def transform_points(self, points_in_a: np.ndarray) -> np.ndarray:
        """Maps N×3 points from frame ``a`` to frame ``b``."""
        return self.scale * (np.asarray(points_in_a, dtype=np.float64) @ self.rotation.T) + self.translation

    def transform_poses(self, a_from_cam: np.ndarray) -> np.ndarray:
        """Maps N×4×4 camera poses ``a_from_cam`` to ``b_from_cam``.

        The rotation part of each pose is rotated by ``rotation``; its position is mapped like a
        point (scaled). The result stays a rigid transform per pose.
        """
        poses = np.asarray(a_from_cam, dtype=np.float64)
        out = poses.copy()
        out[..., :3, :3] = np.einsum("ij,...jk->...ik", self.rotation, poses[..., :3, :3])
        out[..., :3, 3] = self.transform_points(poses[..., :3, 3])
        return out


def umeyama_alignment(
    points_in_a: np.ndarray, points_in_b: np.ndarray, *, with_scale: bool = False
) -> Similarity:
    """Least-squares ``b_from_a`` between corresponding point sets (Umeyama 1991).

    Args:
        points_in_a: N×3 points in frame ``a`` (for trajectory evaluation: estimated positions).
        points_in_b: N×3 corresponding points in frame ``b`` (ground-truth positions).
        with_scale: also estimate the scale (Sim(3)); otherwise the scale is 1 (SE(3)).

    Returns:
        The :class:`Similarity` ``b_from_a``. When the points of ``a`` are collinear the rotation
        about their line is not determined; one of the optimal rotations is returned and a warning
        logged.

    Raises:
        EvaluationError: shapes differ or are not N×3, fewer than 3 pairs, values not finite, or
            (with scale) all points of ``a`` coincide.
    """
    a = np.asarray(points_in_a, dtype=np.float64)
    b = np.asarray(points_in_b, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape != b.shape:
        raise EvaluationError(
            f"Umeyama alignment needs two N×3 arrays of equal shape, got {a.shape} and {b.shape}"
        )
    if len(a) < 3:
        raise EvaluationError(f"Umeyama alignment needs at least 3 point pairs, got {len(a)}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise EvaluationError("Umeyama alignment got NaN or infinite coordinates")
    mean_a = a.mean(axis=0)
    mean_b = b.mean(axis=0)
    centred_a = a - mean_a
    centred_b = b - mean_b
    covariance = centred_b.T @ centred_a / len(a)
    U, singular, Vt = np.linalg.svd(covariance)
    sign = np.ones(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        sign[2] = -1.0
    rotation = U @ np.diag(sign) @ Vt
    if singular[1] <= _RANK_TOLERANCE * max(singular[0], np.finfo(float).tiny):
        logger.warning("Umeyama alignment: points are collinear or coincide; the rotation is not unique")
    scale = 1.0
    if with_scale:
        variance_a = float(np.mean(np.sum(centred_a**2, axis=1)))
        if variance_a <= np.finfo(float).eps * max(1.0, float(np.abs(mean_a).max())) ** 2:
            raise EvaluationError("Sim(3) alignment: all source points coincide, the scale is undefined")
        scale = float(np.dot(singular, sign) / variance_a)
    translation = mean_b - scale * rotation @ mean_a
    return Similarity(rotation=rotation, translation=translation, scale=scale)


def pose_alignment(a_from_cam: np.ndarray, b_from_cam: np.ndarray) -> Similarity:
    """Rigid ``b_from_a`` between corresponding camera poses, its rotation from their orientations.

    The rotation is the chordal L2 mean of the per-pose rotations ``R_b,i R_a,iᵀ`` (the rotation
    ``R`` that maximises ``Σ_i tr(R_b,iᵀ R R_a,i)``, i.e. minimises ``Σ_i ||R_b,i − R R_a,i||_F²``:
    the nearest rotation to ``Σ_i R_b,i R_a,iᵀ``); the translation then moves the centroid of the
    positions onto the other's. Unlike :func:`umeyama_alignment` of the positions alone, whose
    rotation about the horizontal axes is weakly determined when the camera stays at one height
    (a tilt of a planar path moves the positions only by the tilt times the path's extent), every
    camera's orientation constrains all three rotation axes.

    Args:
        a_from_cam: N×4×4 poses in frame ``a`` (for evaluation: the estimate).
        b_from_cam: N×4×4 corresponding poses in frame ``b`` (the ground truth); N >= 1.

    Raises:
        EvaluationError: shapes differ or are not N×4×4, no pose, or values not finite.
    """
    a = np.asarray(a_from_cam, dtype=np.float64)
    b = np.asarray(b_from_cam, dtype=np.float64)
    if a.ndim != 3 or a.shape[1:] != (4, 4) or a.shape != b.shape or len(a) == 0:
        raise EvaluationError(
            f"pose alignment needs two non-empty N×4×4 arrays of equal shape, got {a.shape} and {b.shape}"
        )
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise EvaluationError("pose alignment got NaN or infinite poses")
    U, _, Vt = np.linalg.svd(np.einsum("nij,nkj->ik", b[:, :3, :3], a[:, :3, :3]))
    rotation = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0]) @ Vt
    translation = b[:, :3, 3].mean(axis=0) - rotation @ a[:, :3, 3].mean(axis=0)
    return Similarity(rotation=rotation, translation=translation)
