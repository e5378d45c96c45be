"""The gsplat (CUDA) backend against the native CPU backend on one scene: PSNR and gradient cosine."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from mgslam.geometry import exp_se3
from mgslam.render import GaussianParams, gsplat_available, render
from mgslam.types import Camera

pytestmark = pytest.mark.skipif(
    not gsplat_available(), reason="needs `import gsplat` and a CUDA device; this machine has neither"
)

CAMERA = Camera(fx=150.0, fy=150.0, cx=79.5, cy=59.5, width=160, height=120)


def _on(g: GaussianParams, device: str) -> GaussianParams:
    names = ("means", "log_scales", "quats_xyzw", "opacity_logits", "colors", "features")
    return GaussianParams(**{k: getattr(g, k).detach().to(device).requires_grad_() for k in names})


def _render_grads(g: GaussianParams, backend: str):
    delta = torch.zeros(6, device=g.means.device, requires_grad=True)
    world_from_cam = torch.as_tensor(
        exp_se3(np.array([0.05, 0.0, -0.1, 0.02, 0.03, 0.0])), device=g.means.device
    )
    out = render(g, CAMERA, world_from_cam, pose_delta=delta, background=(0.2, 0.2, 0.2), backend=backend)
    weights = torch.linspace(-1, 1, out.color.numel(), device=g.means.device).reshape(out.color.shape)
    ((out.color * weights).sum() + out.depth.mean() + out.features.sum() * 0.1).backward()
    grads = {
        k: getattr(g, k).grad.cpu() for k in ("means", "log_scales", "quats_xyzw", "opacity_logits", "colors")
    }
    grads["pose_delta"] = delta.grad.cpu()
    return out.color.detach().cpu(), grads


def test_gsplat_matches_the_cpu_backend(helpers):
    g = helpers.make_wall(24, 32, seed=7, layers=2)
    color_cpu, grads_cpu = _render_grads(_on(g, "cpu"), "cpu")
    color_gpu, grads_gpu = _render_grads(_on(g, "cuda"), "gsplat")
    mse = float((color_cpu - color_gpu).square().mean())
    psnr = 10 * math.log10(1.0 / max(mse, 1e-20))
    assert psnr > 45.0, f"PSNR cpu vs gsplat {psnr:.1f} dB"
    for name, ref in grads_cpu.items():
        cosine = float(torch.nn.functional.cosine_similarity(ref.flatten(), grads_gpu[name].flatten(), dim=0))
        assert cosine > 0.999, f"{name}: gradient cosine {cosine:.5f}"
