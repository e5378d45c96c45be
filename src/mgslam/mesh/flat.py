"""Flat, opaque Gaussians (SuGaR; paper §III-D): the smallest scale fixed near zero, opacity 1.

Each Gaussian keeps its two larger scales, rotation, colour and position as optimisable torch
tensors; its smallest axis (chosen once, from the map) is pinned to ``flat_scale_m`` and becomes
the Gaussian's normal. Opacity is not optimised: every Gaussian is (almost) opaque, so the map's
density near a Gaussian reduces to SuGaR's ``nu(p) = exp(-<p - mu, n>^2 / (2 s^2))``.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from mgslam.io.ply_gaussians import GaussianArrays, sh_dc_to_rgb
from mgslam.ops.raster_reference import quat_xyzw_to_rotmat
from mgslam.render import GaussianParams


class FlatGaussians:
    """N flat Gaussians as torch tensors (float32, CPU).

    Attributes:
        means: N×3 world positions, metres (requires grad).
        log_scales_free: N×3 log standard deviations; the entry of ``flat_axis`` is ignored.
        quats_xyzw: N×4 unnormalised rotations (requires grad).
        colors: N×3 RGB in [0, 1] (requires grad).
        semantics: N×F semantic features or None (fixed).
        flat_axis: N int64 index (0..2) of each Gaussian's pinned, smallest local axis.
        source_index: N int64 row of each Gaussian in the map it was made from.
    """

    def __init__(
        self, arrays: GaussianArrays, prune_opacity: float, opaque_opacity: float, flat_scale_m: float
    ) -> None:
        opacity = 1.0 / (1.0 + np.exp(-arrays.opacity_logits.astype(np.float64)))
        keep = np.flatnonzero(opacity >= prune_opacity)
        self.source_index = torch.from_numpy(keep.astype(np.int64))

        def tensor(values: np.ndarray, grad: bool) -> torch.Tensor:
            t = torch.from_numpy(np.ascontiguousarray(values[keep], dtype=np.float32))
            return t.requires_grad_(grad)

        self.means = tensor(arrays.means, True)
        self.log_scales_free = tensor(arrays.log_scales, True)
        self.quats_xyzw = tensor(arrays.quats_xyzw, True)
        self.colors = tensor(np.clip(sh_dc_to_rgb(arrays.sh_dc), 0.0, 1.0), True)
        self.semantics = None if arrays.semantics is None else tensor(arrays.semantics, False)
        self.flat_axis = torch.from_numpy(np.argmin(arrays.log_scales[keep], axis=1).astype(np.int64))
        self._flat_log = math.log(flat_scale_m)
        self._opacity_logit = math.log(opaque_opacity / (1.0 - opaque_opacity))

    def __len__(self) -> int:
        return int(self.means.shape[0])

    def optimised(self) -> dict[str, torch.Tensor]:
        """The tensors the refinement optimises, by name."""
        return {
            "means": self.means,
            "log_scales": self.log_scales_free,
            "quats_xyzw": self.quats_xyzw,
            "colors": self.colors,
        }

    def flat_mask(self) -> torch.Tensor:
        """N×3 bool, true at each Gaussian's flat axis."""
        return torch.nn.functional.one_hot(self.flat_axis, 3).bool()

    def log_scales(self) -> torch.Tensor:
        """N×3 log-scales with the flat axis pinned to ``log(flat_scale_m)`` (differentiable elsewhere)."""
        return torch.where(
            self.flat_mask(), torch.full_like(self.log_scales_free, self._flat_log), self.log_scales_free
        )

    def rotations(self) -> torch.Tensor:
        """N×3×3 local-to-world rotations (columns are the local axes in world)."""
        return quat_xyzw_to_rotmat(self.quats_xyzw)

    def normals(self) -> torch.Tensor:
        """N×3 unit normals in world (the flat axis; sign arbitrary)."""
        rot = self.rotations()
        return torch.gather(rot, 2, self.flat_axis.view(-1, 1, 1).expand(-1, 3, 1))[..., 0]

    def render_params(self, features: torch.Tensor | None = None) -> GaussianParams:
        """The flat map for :func:`mgslam.render.render` (opacity fixed; ``features`` N×F or None)."""
        return GaussianParams(
            means=self.means,
            log_scales=self.log_scales(),
            quats_xyzw=self.quats_xyzw,
            opacity_logits=torch.full((len(self),), self._opacity_logit),
            colors=self.colors,
            features=features,
        )


def facing_normals(normals: torch.Tensor, means: torch.Tensor, camera_centre: torch.Tensor) -> torch.Tensor:
    """N×3 normals flipped to face a camera centre (3,): ``n · (c - mu) >= 0`` (the flip has no grad)."""
    sign = torch.where(((camera_centre - means.detach()) * normals.detach()).sum(-1) >= 0, 1.0, -1.0)
    return normals * sign[:, None]
