"""The two regularisers of the paper's mesh refinement (§III-D), in torch.

``L_sdf`` (SuGaR): for points ``x`` drawn from flat Gaussians, the ideal signed distance of the
flat density, ``sdf(x) = ±s sqrt(-2 log nu(x)) = <x - mu, n>`` (with ``n`` facing the camera and
opacity 1), is compared with its estimate from the rendered depth, ``sdf^(x) = D(pi(x)) - z(x)``
(positive in front of the rendered surface). ``L_normal``: on floor pixels the rendered surface
normal is pulled onto the up axis, ``|1 - n^ · n / |n||``.
"""

from __future__ import annotations

import torch

from mgslam.types import Camera


def sample_depth(depth: torch.Tensor, u_px: torch.Tensor, v_px: torch.Tensor) -> torch.Tensor:
    """Bilinear samples of an H×W image at pixel coordinates (centres at integers; differentiable in
    the image and the coordinates). Coordinates outside the image clamp to its border."""
    h, w = depth.shape
    grid = torch.stack([2 * u_px / max(w - 1, 1) - 1, 2 * v_px / max(h - 1, 1) - 1], dim=-1)
    out = torch.nn.functional.grid_sample(
        depth[None, None],
        grid.view(1, 1, -1, 2).to(depth.dtype),
        mode="bilinear",
        padding_mode="border",
        align_corners=True,
    )
    return out.view(-1)


def sdf_residuals(
    points: torch.Tensor,
    means: torch.Tensor,
    normals: torch.Tensor,
    expected_depth: torch.Tensor,
    cam_from_world: torch.Tensor,
    camera: Camera,
    band_m: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``sdf^(x) - sdf(x)`` for K points and the mask of those that count.

    Args:
        points: K×3 samples in world (metres), each drawn from the Gaussian of the same row.
        means, normals: K×3 centre and camera-facing unit normal of each sample's Gaussian.
        expected_depth: H×W rendered surface depth (metres, 0 = no surface).
        cam_from_world: 4×4 view matrix.
        camera: intrinsics of ``expected_depth``.
        band_m: samples whose estimated SDF exceeds this in magnitude are occluded or off the surface
            of this view and are left out.

    Returns:
        ``(residual K, valid K bool)``; a sample is valid when it projects inside the image, in front
        of the camera, onto a pixel with a surface, within the band.
    """
    rot, trans = cam_from_world[:3, :3].to(points.dtype), cam_from_world[:3, 3].to(points.dtype)
    in_cam = points @ rot.T + trans
    z = in_cam[:, 2]
    z_safe = torch.where(z > 1e-3, z, torch.ones_like(z))
    u = camera.fx * in_cam[:, 0] / z_safe + camera.cx
    v = camera.fy * in_cam[:, 1] / z_safe + camera.cy
    inside = (z > 1e-3) & (u >= 0) & (u <= camera.width - 1) & (v >= 0) & (v <= camera.height - 1)
    surface = sample_depth(expected_depth, u, v)
    covered = sample_depth((expected_depth > 0).to(expected_depth.dtype), u.detach(), v.detach()) > 0.999
    estimated = surface - z
    ideal = ((points - means) * normals).sum(-1)
    valid = inside & covered & (estimated.detach().abs() <= band_m)
    return estimated - ideal, valid


def sdf_loss(residual: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Paper L_sdf: mean absolute residual over the valid samples (0 when none is valid)."""
    if not bool(valid.any()):
        return residual.sum() * 0.0
    return residual[valid].abs().mean()


def floor_normal_loss(
    rendered_normals: torch.Tensor, floor_mask: torch.Tensor, up: torch.Tensor
) -> torch.Tensor:
    """Paper L_normal: mean ``|1 - up · n / |n||`` over the H×W ``floor_mask`` pixels.

    Args:
        rendered_normals: H×W×3 alpha-blended camera-facing normals of the flat Gaussians.
        floor_mask: H×W bool floor pixels.
        up: (3,) unit up axis in world.
    """
    if not bool(floor_mask.any()):
        return rendered_normals.sum() * 0.0
    n = rendered_normals[floor_mask]
    unit = n / torch.linalg.vector_norm(n, dim=-1, keepdim=True).clamp_min(1e-8)
    return (1.0 - unit @ up.to(n.dtype)).abs().mean()
