"""Insertion of new Gaussians from a keyframe's depth where the map does not yet explain it.

Paper (§IV implementation details): new means are drawn along each pixel's ray at depth
``N(D, 0.2 sigma_D)``; pixels without depth ("uninitialised areas") get ``N(mean D, 0.5 sigma_D)``;
one pixel in ``r_d`` is used. Here ``sigma_D`` of a valid pixel is the depth noise model
``depth_sigma_rel * D`` and for invalid pixels the standard deviation of the frame's valid depth.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from mgslam.config.mapping import MappingConfig
from mgslam.io.ply_gaussians import SH_C0
from mgslam.types import Camera


def uncovered_mask(
    depth_m: torch.Tensor,
    rendered_alpha: torch.Tensor | None,
    rendered_depth_m: torch.Tensor | None,
    config: MappingConfig,
) -> torch.Tensor:
    """H×W bool: pixels the current map does not cover, which receive new Gaussians.

    A pixel is uncovered where the rendered alpha is below ``insert_alpha_threshold``, or where its
    observed depth lies more than ``insert_depth_margin_rel`` in front of the rendered surface
    (``rendered_depth / alpha``: the map shows something behind what the camera sees). Without a
    rendering (empty map) every pixel is uncovered.

    Args:
        depth_m: H×W observed depth, metres, 0 = invalid.
        rendered_alpha: H×W accumulated alpha of the map at this view, or ``None``.
        rendered_depth_m: H×W alpha-blended rendered depth (not divided by alpha), or ``None``.
    """
    if rendered_alpha is None or rendered_depth_m is None:
        return torch.ones_like(depth_m, dtype=torch.bool)
    alpha = rendered_alpha.detach()
    low_alpha = alpha < config.insert_alpha_threshold
    surface = rendered_depth_m.detach() / alpha.clamp_min(1e-6)
    in_front = (depth_m > 0) & (depth_m < surface * (1.0 - config.insert_depth_margin_rel))
    return low_alpha | in_front


def new_gaussians(
    rgb: torch.Tensor,
    depth_m: torch.Tensor,
    semantic_code: torch.Tensor | None,
    uncovered: torch.Tensor,
    camera: Camera,
    world_from_cam: np.ndarray,
    config: MappingConfig,
    generator: torch.Generator,
    semantic_dim: int = 3,
) -> dict[str, torch.Tensor]:
    """Rows of new Gaussians (see :data:`mgslam.mapping.gaussian_map.PARAM_NAMES`) for one keyframe.

    Args:
        rgb: H×W×3 float32 colours in [0, 1] at ``camera``'s resolution.
        depth_m: H×W float32 depth, metres, 0 = invalid.
        semantic_code: H×W×F target semantic feature, or ``None`` (features start at 0).
        uncovered: H×W bool from :func:`uncovered_mask`.
        camera: intrinsics of these images.
        world_from_cam: 4×4 float64 pose of the keyframe.
        config: insertion settings (``downsample_ratio``, jitters, initial opacity and scale).
        generator: the CPU torch generator all random draws use (determinism).
        semantic_dim: width F of the semantic feature.

    Returns:
        ``{"means": M×3 (world), "log_scales": M×3, "quats_xyzw": M×4 (identity),
        "opacity_logits": M, "sh_dc": M×3, "semantics": M×F}``.
    """
    h, w = depth_m.shape
    keep = uncovered & (torch.rand((h, w), generator=generator) < 1.0 / config.downsample_ratio)
    valid = depth_m > 0
    chosen_valid = keep & valid
    fill = config.fill_invalid_depth and bool(valid.any())
    chosen_invalid = keep & ~valid if fill else torch.zeros_like(keep)
    noise = torch.randn((h, w), generator=generator)
    depth = depth_m * (1.0 + config.depth_jitter * config.depth_sigma_rel * noise)
    if bool(chosen_invalid.any()):
        observed = depth_m[valid].double()
        mean, std = float(observed.mean()), float(observed.std(unbiased=False))
        filled = (mean + config.invalid_depth_jitter * std * noise).clamp_min(0.1 * mean)
        depth = torch.where(chosen_invalid, filled.to(depth.dtype), depth)
    chosen = chosen_valid | chosen_invalid
    v, u = torch.nonzero(chosen, as_tuple=True)
    z = depth[v, u].double()
    x = (u.double() - camera.cx) / camera.fx * z
    y = (v.double() - camera.cy) / camera.fy * z
    pose = torch.as_tensor(np.asarray(world_from_cam, dtype=np.float64))
    means = torch.stack([x, y, z], dim=1) @ pose[:3, :3].T + pose[:3, 3]
    focal = 0.5 * (camera.fx + camera.fy)
    scale = config.init_scale_factor * math.sqrt(config.downsample_ratio) * z / focal
    m = int(z.shape[0])
    quats = torch.zeros((m, 4), dtype=torch.float32)
    quats[:, 3] = 1.0
    logit = math.log(config.init_opacity / (1.0 - config.init_opacity))
    if semantic_code is not None:
        semantics = semantic_code[v, u].to(torch.float32)
    else:
        semantics = torch.zeros((m, semantic_dim), dtype=torch.float32)
    return {
        "means": means.to(torch.float32),
        "log_scales": torch.log(scale).to(torch.float32)[:, None].expand(m, 3).contiguous(),
        "quats_xyzw": quats,
        "opacity_logits": torch.full((m,), logit, dtype=torch.float32),
        "sh_dc": ((rgb[v, u].to(torch.float32) - 0.5) / SH_C0),
        "semantics": semantics,
    }
