"""The Gaussian map parameters a render reads and the outputs it returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from mgslam.io.ply_gaussians import GaussianArrays, sh_dc_to_rgb


@dataclass
class GaussianParams:
    """N 3D Gaussians as float32 tensors (any may require grad).

    Attributes:
        means: N×3 centres in the world frame, metres.
        log_scales: N×3 natural logs of the standard deviations along the local axes, metres.
        quats_xyzw: N×4 rotations, xyzw, unnormalised (normalised inside the renderer).
        opacity_logits: N logits; opacity = sigmoid(logit).
        colors: N×3 RGB in 0..1 (spherical harmonics degree 0).
        features: N×F extra channels blended like colour (the semantic feature, F >= 3), or None.
    """

    means: torch.Tensor
    log_scales: torch.Tensor
    quats_xyzw: torch.Tensor
    opacity_logits: torch.Tensor
    colors: torch.Tensor
    features: torch.Tensor | None = None

    def __post_init__(self) -> None:
        n = self.means.shape[0] if self.means.ndim == 2 else -1
        expected = {
            "means": (n, 3),
            "log_scales": (n, 3),
            "quats_xyzw": (n, 4),
            "opacity_logits": (n,),
            "colors": (n, 3),
        }
        for name, shape in expected.items():
            value = getattr(self, name)
            if not isinstance(value, torch.Tensor) or tuple(value.shape) != shape:
                got = tuple(value.shape) if isinstance(value, torch.Tensor) else type(value).__name__
                raise ValueError(f"GaussianParams.{name} must be a tensor of shape {shape}, got {got}")
        if self.features is not None and (self.features.ndim != 2 or self.features.shape[0] != n):
            raise ValueError(
                f"GaussianParams.features must be N×F with N={n}, got {tuple(self.features.shape)}"
            )
        for name in ("means", "log_scales", "quats_xyzw", "opacity_logits", "colors", "features"):
            value = getattr(self, name)
            if value is not None and value.dtype != torch.float32:
                raise ValueError(f"GaussianParams.{name} must be float32, got {value.dtype}")

    def __len__(self) -> int:
        return int(self.means.shape[0])


def params_from_arrays(arrays: GaussianArrays, *, semantics: bool = False) -> GaussianParams:
    """Render parameters of a map as stored (float32 CPU tensors, colours the SH degree-0 RGB clamped
    to 0..1 as the mapper renders them; the semantic channels as ``features`` when asked and present)."""

    def tensor(values: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(values, dtype=np.float32))

    return GaussianParams(
        means=tensor(arrays.means),
        log_scales=tensor(arrays.log_scales),
        quats_xyzw=tensor(arrays.quats_xyzw),
        opacity_logits=tensor(arrays.opacity_logits),
        colors=tensor(np.clip(sh_dc_to_rgb(arrays.sh_dc), 0.0, 1.0)),
        features=tensor(arrays.semantics) if semantics and arrays.semantics is not None else None,
    )


#: Pixels with less accumulated opacity have no expected depth (see RenderOutput.expected_depth).
EXPECTED_DEPTH_MIN_ALPHA = 0.5


@dataclass
class RenderOutput:
    """One rendered view (H×W images, per-Gaussian N vectors).

    Attributes:
        color: H×W×3 RGB, background blended with weight 1 - alpha.
        features: H×W×F blended features (background 0), or None when the map has none.
        depth: H×W alpha-blended camera depth ``sum_i w_i z_i``, metres (not divided by alpha; the
            expected depth of a covered pixel is ``depth / alpha``).
        alpha: H×W accumulated opacity ``1 - T_final``.
        radii_px: N int32 screen radii (0 = culled or off screen).
        visible: N bool, ``radii_px > 0``.
        n_contrib: H×W int32 number of Gaussians that contributed to each pixel.
        means2d: N×2 screen positions (pixel centres at integer coordinates); after backward its
            ``.grad`` holds dLoss/d(pixel position), the signal 3DGS densification accumulates.
    """

    color: torch.Tensor
    features: torch.Tensor | None
    depth: torch.Tensor
    alpha: torch.Tensor
    radii_px: torch.Tensor
    visible: torch.Tensor
    n_contrib: torch.Tensor
    means2d: torch.Tensor

    def expected_depth(self, min_alpha: float = EXPECTED_DEPTH_MIN_ALPHA) -> torch.Tensor:
        """H×W expected depth of the surface, ``depth / alpha`` (metres), 0 where ``alpha < min_alpha``.

        This is the depth the mapper's (alpha-weighted) depth loss fits to the observation; the raw
        blend ``depth`` falls short of the surface by ``(1 - alpha) z``.
        """
        covered = self.alpha >= min_alpha
        return torch.where(covered, self.depth / self.alpha.clamp_min(1e-6), torch.zeros_like(self.depth))
