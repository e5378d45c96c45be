"""``render()``: one differentiable view of a Gaussian map through a pinhole camera."""

from __future__ import annotations

import importlib.util
import logging

import numpy as np
import torch

from mgslam.ops.raster import project_gaussians, rasterize_gaussians
from mgslam.ops.raster_reference import project_reference, rasterize_reference
from mgslam.render.gaussians import GaussianParams, RenderOutput
from mgslam.render.pose import exp_se3_torch, rigid_inverse_torch
from mgslam.types import Camera

log = logging.getLogger(__name__)

BACKENDS = ("auto", "cpu", "gsplat", "torch")


def gsplat_available() -> bool:
    """True when ``gsplat`` is importable and torch sees a CUDA device."""
    return importlib.util.find_spec("gsplat") is not None and torch.cuda.is_available()


def resolve_backend(backend: str, device: torch.device) -> str:
    """The concrete backend ``render`` uses for tensors on ``device``.

    ``auto`` is ``gsplat`` for CUDA tensors when gsplat is installed, else ``cpu`` (the native core).
    """
    if backend not in BACKENDS:
        raise ValueError(f"render backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "auto":
        return "gsplat" if device.type == "cuda" and gsplat_available() else "cpu"
    if backend == "gsplat" and (device.type != "cuda" or not gsplat_available()):
        raise ValueError(
            "render backend 'gsplat' needs `import gsplat` to work and the Gaussians on a CUDA device"
        )
    if backend in ("cpu", "torch") and device.type != "cpu":
        raise ValueError(f"render backend {backend!r} needs CPU tensors, got device {device}")
    return backend


def camera_from_world_matrix(
    world_from_cam: torch.Tensor | np.ndarray, pose_delta: torch.Tensor | None, device: torch.device
) -> torch.Tensor:
    """The float64 4×4 ``exp(pose_delta) @ inverse(world_from_cam)`` (differentiable in both)."""
    wfc = torch.as_tensor(world_from_cam, dtype=torch.float64, device=device)
    if wfc.shape != (4, 4):
        raise ValueError(f"world_from_cam must be 4×4, got {tuple(wfc.shape)}")
    cam_from_world = rigid_inverse_torch(wfc)
    if pose_delta is not None:
        if pose_delta.numel() != 6:
            raise ValueError(f"pose_delta must be a 6-vector (rho, phi), got shape {tuple(pose_delta.shape)}")
        cam_from_world = exp_se3_torch(pose_delta.to(torch.float64)) @ cam_from_world
    return cam_from_world


def _background(background, n_feat: int, device: torch.device) -> torch.Tensor:
    bg = torch.zeros(3 + n_feat + 1, dtype=torch.float32, device=device)
    if background is not None:
        rgb = torch.as_tensor(background, dtype=torch.float32, device=device).reshape(-1)
        if rgb.numel() != 3:
            raise ValueError(f"background must be 3 RGB values, got {rgb.numel()}")
        bg[:3] = rgb
    return bg


def render(
    gaussians: GaussianParams,
    camera: Camera,
    world_from_cam: torch.Tensor | np.ndarray,
    *,
    pose_delta: torch.Tensor | None = None,
    background: torch.Tensor | np.ndarray | tuple[float, float, float] | None = None,
    backend: str = "auto",
    near_m: float = 0.01,
) -> RenderOutput:
    """Renders colour, features, depth and alpha of a Gaussian map (differentiable).

    Args:
        gaussians: the map (float32 tensors; any may require grad).
        camera: pinhole intrinsics and image size; distortion is ignored (render undistorted views).
        world_from_cam: 4×4 camera-to-world transform (tensor or array, metres).
        pose_delta: optional 6-vector twist ``(rho, phi)``; the camera used is
            ``exp(pose_delta) @ cam_from_world`` (left-multiplied, MonoGS style), so
            ``pose_delta.grad`` is the photometric pose gradient.
        background: RGB in 0..1 blended with weight ``1 - alpha`` (default black).
        backend: ``auto``, ``cpu`` (native core), ``gsplat`` (CUDA) or ``torch`` (pure-PyTorch
            reference, tests only).
        near_m: Gaussians whose centre is closer than this (camera z, metres) are culled.

    Returns:
        :class:`RenderOutput`; ``means2d.grad`` is filled by backward whenever grad is enabled.
    """
    device = gaussians.means.device
    name = resolve_backend(backend, device)
    cam_from_world = camera_from_world_matrix(world_from_cam, pose_delta, device)
    if name == "gsplat":
        from mgslam.render.gsplat_backend import render_gsplat

        return render_gsplat(
            gaussians, camera, cam_from_world, _background(background, 0, device)[:3], near_m
        )
    view = cam_from_world.to(torch.float32)
    intrinsics = (camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height)
    project, rasterize = (
        (project_gaussians, rasterize_gaussians)
        if name == "cpu"
        else (project_reference, rasterize_reference)
    )
    means2d, conics, depths, radii = project(
        gaussians.means, gaussians.log_scales, gaussians.quats_xyzw, view, *intrinsics, near_m
    )
    if means2d.requires_grad:
        means2d.retain_grad()
    elif torch.is_grad_enabled():
        means2d = means2d.detach().requires_grad_(True)
    n_feat = 0 if gaussians.features is None else int(gaussians.features.shape[1])
    parts = [gaussians.colors] + ([gaussians.features] if n_feat else []) + [depths[:, None]]
    channels = torch.cat(parts, dim=1).contiguous()
    image, transmittance, n_contrib = rasterize(
        means2d,
        conics,
        torch.sigmoid(gaussians.opacity_logits),
        channels,
        depths,
        radii,
        _background(background, n_feat, device),
        camera.width,
        camera.height,
    )
    return RenderOutput(
        color=image[..., :3],
        features=image[..., 3 : 3 + n_feat] if n_feat else None,
        depth=image[..., -1],
        alpha=1 - transmittance,
        radii_px=radii,
        visible=radii > 0,
        n_contrib=n_contrib,
        means2d=means2d,
    )
