"""The Gaussians of a map expressed in the Manhattan frame: centres, 2D footprints, normals, classes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.geometry import quat_xyzw_to_matrix
from mgslam.io.ply_gaussians import GaussianArrays
from mgslam.mapping.semantics import decode_semantics


@dataclass(frozen=True)
class ManhattanGaussians:
    """N Gaussians in the Manhattan frame (z up).

    Attributes:
        means_m: N×3 centres, metres.
        covariances: N×3×3 covariances (Manhattan frame, m²).
        normals: N×3 unit axis of the smallest scale (the surface normal of a flat Gaussian).
        flat: N bool, smallest scale < ``flat_ratio`` × middle scale.
        opacity: N opacities in (0, 1).
        classes: N uint8 semantic class ids decoded from the semantic channels, or None.
    """

    means_m: np.ndarray
    covariances: np.ndarray
    normals: np.ndarray
    flat: np.ndarray
    opacity: np.ndarray
    classes: np.ndarray | None

    def __len__(self) -> int:
        return len(self.means_m)


def to_manhattan(
    gaussians: GaussianArrays, R_world_from_manhattan: np.ndarray, flat_ratio: float
) -> ManhattanGaussians:
    """Rotates ``gaussians`` (world frame) into the Manhattan frame (rotation only, as Algorithm 1's K)."""
    R_mw = np.asarray(R_world_from_manhattan, dtype=np.float64).T
    rotations = R_mw @ quat_xyzw_to_matrix(gaussians.quats_xyzw).reshape(-1, 3, 3)
    scales = np.exp(gaussians.log_scales.astype(np.float64))
    covariances = (rotations * scales[:, None, :] ** 2) @ rotations.transpose(0, 2, 1)
    order = np.argsort(scales, axis=1)
    smallest = np.take_along_axis(scales, order[:, :1], axis=1)[:, 0]
    middle = np.take_along_axis(scales, order[:, 1:2], axis=1)[:, 0]
    normals = np.take_along_axis(rotations, order[:, None, :1], axis=2)[:, :, 0]
    classes = None if gaussians.semantics is None else decode_semantics(gaussians.semantics)
    return ManhattanGaussians(
        means_m=gaussians.means.astype(np.float64) @ R_mw.T,
        covariances=covariances,
        normals=normals,
        flat=smallest < flat_ratio * middle,
        opacity=1.0 / (1.0 + np.exp(-gaussians.opacity_logits.astype(np.float64))),
        classes=classes,
    )
