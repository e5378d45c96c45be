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
from mgslam.geometry import matrix_to_quat_xyzw
from mgslam.io.ply_gaussians import SH_C0
from mgslam.mapping.gaussian_map import quat_multiply_xyzw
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


def surface_quats_xyzw(normals: torch.Tensor) -> torch.Tensor:
    """M×4 xyzw rotations taking the local z axis to each unit normal (M×3; either sign).

    A zero normal gives the identity. The normal is first flipped to ``n_z >= 0`` (a flat Gaussian
    is symmetric), which keeps the half-way construction ``(z × n, 1 + z·n)`` away from its
    singularity.
    """
    n = torch.where(normals[:, 2:3] < 0, -normals, normals).double()
    quats = torch.stack([-n[:, 1], n[:, 0], torch.zeros_like(n[:, 0]), 1.0 + n[:, 2]], dim=1)
    length = quats.norm(dim=1, keepdim=True)
    identity = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=torch.float64)
    ok = (normals.abs().sum(dim=1, keepdim=True) > 0) & (length > 1e-9)
    return torch.where(ok, quats / length.clamp_min(1e-12), identity)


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
    normals_in_cam: torch.Tensor | None = None,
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
        normals_in_cam: H×W×3 unit surface normals (zeros where unknown), or ``None``. Where a normal
            is known the Gaussian is flat: its third axis lies along the normal with
            ``init_flatness`` times the in-plane scale; elsewhere it is isotropic.

    Returns:
        ``{"means": M×3 (world), "log_scales": M×3, "quats_xyzw": M×4,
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
    log_scales = torch.log(scale)[:, None].repeat(1, 3)
    quats = torch.zeros((m, 4), dtype=torch.float64)
    quats[:, 3] = 1.0
    if normals_in_cam is not None:
        normals = normals_in_cam[v, u].double()
        has_normal = normals.abs().sum(dim=1) > 0
        log_scales[has_normal, 2] += math.log(config.init_flatness)
        pose_quat = torch.from_numpy(matrix_to_quat_xyzw(pose[:3, :3].numpy()))
        quats = torch.from_numpy(quat_multiply_xyzw(pose_quat[None].numpy(),
                                                    surface_quats_xyzw(normals).numpy()))
    logit = math.log(config.init_opacity / (1.0 - config.init_opacity))
    if semantic_code is not None:
        semantics = semantic_code[v, u].to(torch.float32)
    else:
        semantics = torch.zeros((m, semantic_dim), dtype=torch.float32)
    return {
        "means": means.to(torch.float32),
        "log_scales": log_scales.to(torch.float32),
        "quats_xyzw": quats.to(torch.float32),
        "opacity_logits": torch.full((m,), logit, dtype=torch.float32),
        "sh_dc": ((rgb[v, u].to(torch.float32) - 0.5) / SH_C0),
        "semantics": semantics,
    }
