"""Scenes for the renderer tests: random Gaussians in front of a small camera."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mgslam.render import GaussianParams
from mgslam.types import Camera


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
