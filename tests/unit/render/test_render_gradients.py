"""Native gradients against central finite differences of the float64 reference renderer."""

from __future__ import annotations

import pytest
import torch

from mgslam.ops.raster_reference import project_reference, rasterize_reference
from mgslam.render import render
from mgslam.render.pose import exp_se3_torch, rigid_inverse_torch
from mgslam.types import Camera

CAMERA = Camera(fx=48.0, fy=50.0, cx=23.6, cy=17.1, width=48, height=36)
WORLD_FROM_CAM = exp_se3_torch(torch.tensor([0.05, -0.02, 0.1, 0.03, 0.02, -0.04], dtype=torch.float64))
GROUPS = ("means", "log_scales", "quats_xyzw", "opacity_logits", "colors", "features", "pose_delta")


def _loss64(params: dict[str, torch.Tensor], weights: torch.Tensor) -> torch.Tensor:
    """The test loss through the reference renderer in float64."""
    cam_from_world = exp_se3_torch(params["pose_delta"]) @ rigid_inverse_torch(WORLD_FROM_CAM)
    intr = (CAMERA.fx, CAMERA.fy, CAMERA.cx, CAMERA.cy, CAMERA.width, CAMERA.height)
    m2d, conics, depths, radii = project_reference(
        params["means"], params["log_scales"], params["quats_xyzw"], cam_from_world, *intr, 0.01
    )
    channels = torch.cat([params["colors"], params["features"], depths[:, None]], 1)
    background = torch.tensor([0.3, 0.2, 0.1, 0, 0, 0, 0], dtype=torch.float64)
    opacities = torch.sigmoid(params["opacity_logits"])
    image, trans, _ = rasterize_reference(
        m2d, conics, opacities, channels, depths, radii, background, CAMERA.width, CAMERA.height
    )
    return (image * weights[..., :7]).sum() + (trans * weights[..., 7]).sum()


@pytest.mark.parametrize("seed", [0, 1])
def test_every_native_gradient_matches_float64_finite_differences(helpers, seed):
    g = helpers.make_gaussians(30, seed=seed, depth_m=3.0, spread=0.8, log_scale_range=(-2.8, -1.8))
    weights = torch.randn(CAMERA.height, CAMERA.width, 8, generator=torch.Generator().manual_seed(seed))
    delta = torch.zeros(6, requires_grad=True)
    out = render(g, CAMERA, WORLD_FROM_CAM, pose_delta=delta, background=(0.3, 0.2, 0.1), backend="cpu")
    image = torch.cat([out.color, out.features, out.depth[..., None]], -1)
    ((image * weights[..., :7]).sum() + ((1 - out.alpha) * weights[..., 7]).sum()).backward()
    native = {name: getattr(g, name).grad for name in GROUPS[:-1]} | {"pose_delta": delta.grad}

    base = {name: getattr(g, name).detach().double() for name in GROUPS[:-1]}
    base["pose_delta"] = torch.zeros(6, dtype=torch.float64)
    w64 = weights.double()
    gen = torch.Generator().manual_seed(100 + seed)
    eps = 1e-6
    for name in GROUPS:
        direction = torch.randn(base[name].shape, generator=gen, dtype=torch.float64)
        plus = dict(base, **{name: base[name] + eps * direction})
        minus = dict(base, **{name: base[name] - eps * direction})
        fd = float((_loss64(plus, w64) - _loss64(minus, w64)) / (2 * eps))
        analytic = float((native[name].double() * direction).sum())
        assert abs(fd - analytic) <= 1e-3 * abs(fd) + 1e-4, f"{name}: fd {fd:.6g} vs native {analytic:.6g}"
