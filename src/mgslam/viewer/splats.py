"""3DGS parameters (as a PLY stores them) to what viser's Gaussian splat renderer takes (numpy)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.geometry.se3 import quat_xyzw_to_matrix
from mgslam.io.ply_gaussians import GaussianArrays, sh_dc_to_rgb

#: Colour that Gaussians added by structure completion are blended towards when highlighted (RGB 0..1).
HIGHLIGHT_RGB = (1.0, 0.1, 0.75)


@dataclass(frozen=True)
class Splats:
    """N Gaussians in the form of ``viser.SceneApi.add_gaussian_splats``.

    Attributes:
        centers: N×3 float32 world positions, metres.
        covariances: N×3×3 float32 world covariances ``R diag(s²) Rᵀ``, square metres.
        rgbs: N×3 float32 colours in [0, 1] (SH degree 0, clamped).
        opacities: N×1 float32 opacities in [0, 1].
    """

    centers: np.ndarray
    covariances: np.ndarray
    rgbs: np.ndarray
    opacities: np.ndarray

    def __len__(self) -> int:
        return len(self.centers)

    def subset(self, mask: np.ndarray) -> Splats:
        """The Gaussians where ``mask`` (N bool, or indices) holds."""
        return Splats(self.centers[mask], self.covariances[mask], self.rgbs[mask], self.opacities[mask])

    def tinted(self, rgb: tuple[float, float, float] = HIGHLIGHT_RGB, amount: float = 0.6) -> Splats:
        """The same Gaussians with colours blended ``amount`` of the way towards ``rgb``."""
        target = np.asarray(rgb, np.float32)
        rgbs = (1.0 - amount) * self.rgbs + amount * target
        return Splats(self.centers, self.covariances, rgbs.astype(np.float32), self.opacities)


def splats_from_arrays(arrays: GaussianArrays) -> Splats:
    """Covariances from log-scales and xyzw quaternions (normalised here), colours from SH DC,
    opacities from logits."""
    rotation = quat_xyzw_to_matrix(arrays.quats_xyzw) if len(arrays) else np.zeros((0, 3, 3))
    variance = np.exp(2.0 * arrays.log_scales.astype(np.float64))
    covariances = (rotation * variance[:, None, :]) @ rotation.transpose(0, 2, 1)
    opacity = 1.0 / (1.0 + np.exp(-arrays.opacity_logits.astype(np.float64)))
    return Splats(
        centers=np.ascontiguousarray(arrays.means, np.float32),
        covariances=covariances.astype(np.float32),
        rgbs=np.clip(sh_dc_to_rgb(arrays.sh_dc), 0.0, 1.0).astype(np.float32),
        opacities=opacity.astype(np.float32)[:, None],
    )
