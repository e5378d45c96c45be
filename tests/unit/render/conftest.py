"""Scenes and comparison helpers for the renderer tests."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from mgslam.render import GaussianParams, render
from mgslam.types import Camera

PARAM_NAMES = ("means", "log_scales", "quats_xyzw", "opacity_logits", "colors", "features")


def make_gaussians(
    n: int,
    seed: int = 0,
    n_feat: int = 3,
    depth_m: float = 4.0,
    spread: float = 1.0,
    log_scale_range: tuple[float, float] = (-3.0, -1.5),
) -> GaussianParams:
    """``n`` random Gaussians around ``(0, 0, depth_m)`` (leaf tensors requiring grad)."""
    g = torch.Generator().manual_seed(seed)
    lo, hi = log_scale_range
    tensors = dict(
        means=torch.randn(n, 3, generator=g) * torch.tensor([spread, 0.75 * spread, 0.5 * spread])
        + torch.tensor([0.0, 0.0, depth_m]),
        log_scales=lo + (hi - lo) * torch.rand(n, 3, generator=g),
        quats_xyzw=torch.randn(n, 4, generator=g),
        opacity_logits=2 * torch.randn(n, generator=g),
        colors=torch.rand(n, 3, generator=g),
        features=torch.rand(n, n_feat, generator=g) if n_feat else None,
    )
    return GaussianParams(**{k: (v.requires_grad_() if v is not None else None) for k, v in tensors.items()})


def make_wall(rows: int, cols: int, seed: int = 0, layers: int = 3) -> GaussianParams:
    """A structured scene: ``layers`` tilted planes of gridded, mostly opaque flat Gaussians."""
    g = torch.Generator().manual_seed(seed)
    v, u = torch.meshgrid(torch.linspace(-1.2, 1.2, rows), torch.linspace(-1.6, 1.6, cols), indexing="ij")
    chunks = []
    for k in range(layers):
        z = 3.0 + 0.4 * k + 0.3 * u + 0.1 * v
        p = torch.stack([u + 0.05 * k, v, z], -1).reshape(-1, 3)
        n = p.shape[0]
        chunks.append(
            dict(
                means=p + 0.01 * torch.randn(n, 3, generator=g),
                log_scales=torch.log(torch.tensor([0.06, 0.05, 0.004])).expand(n, 3)
                + 0.2 * torch.randn(n, 3, generator=g),
                quats_xyzw=torch.tensor([0.0, math.sin(0.15), 0.0, math.cos(0.15)]).expand(n, 4)
                + 0.05 * torch.randn(n, 4, generator=g),
                opacity_logits=2.5 + torch.randn(n, generator=g),
                colors=torch.rand(n, 3, generator=g),
                features=torch.rand(n, 3, generator=g),
            )
        )
    merged = {k: torch.cat([c[k] for c in chunks]).contiguous().requires_grad_() for k in chunks[0]}
    return GaussianParams(**merged)


def clone_params(g: GaussianParams) -> GaussianParams:
    """Fresh leaf copies (grads start empty)."""
    return GaussianParams(
        **{
            k: (getattr(g, k).detach().clone().requires_grad_() if getattr(g, k) is not None else None)
            for k in PARAM_NAMES
        }
    )


def render_and_grads(g: GaussianParams, camera: Camera, world_from_cam, backend: str, seed: int = 0, **kw):
    """Renders, backpropagates a fixed random linear loss of every output, returns outputs and grads."""
    g = clone_params(g)
    delta = torch.zeros(6, requires_grad=True)
    out = render(g, camera, world_from_cam, pose_delta=delta, backend=backend, **kw)
    gen = torch.Generator().manual_seed(seed)
    h, w = camera.height, camera.width
    loss = (out.color * torch.randn(h, w, 3, generator=gen)).sum()
    loss = (
        loss
        + (out.depth * torch.randn(h, w, generator=gen)).sum()
        + (out.alpha * torch.randn(h, w, generator=gen)).sum()
    )
    if out.features is not None:
        loss = loss + (out.features * torch.randn(out.features.shape, generator=gen)).sum()
    loss.backward()
    grads = {k: getattr(g, k).grad for k in PARAM_NAMES if getattr(g, k) is not None}
    grads["pose_delta"] = delta.grad
    grads["means2d"] = out.means2d.grad
    return out, grads


def rel_err(a: torch.Tensor, b: torch.Tensor) -> float:
    """Norm-wise relative error of ``a`` against the reference ``b``."""
    return float((a - b).norm() / b.norm().clamp_min(1e-20))


@pytest.fixture
def gaussians():
    """The :func:`make_gaussians` factory."""
    return make_gaussians


@pytest.fixture
def small_camera() -> Camera:
    return Camera(fx=70.0, fy=72.0, cx=39.3, cy=30.2, width=80, height=60)


@pytest.fixture
def identity_pose() -> np.ndarray:
    return np.eye(4)


@pytest.fixture
def helpers():
    """Scene factories and comparison helpers, for tests that need more than one."""

    class Helpers:
        make_gaussians = staticmethod(make_gaussians)
        make_wall = staticmethod(make_wall)
        clone = staticmethod(clone_params)
        render_and_grads = staticmethod(render_and_grads)
        rel_err = staticmethod(rel_err)
        param_names = PARAM_NAMES

    return Helpers
