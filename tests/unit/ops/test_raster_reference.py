"""Finite-difference checks (float64) of the pure-PyTorch rasteriser twin, pose twist included."""

from __future__ import annotations

import torch

from mgslam.ops.raster_reference import project_reference, rasterize_reference
from mgslam.render.pose import exp_se3_torch

W, H = 40, 28
INTRINSICS = (45.0, 47.0, 19.6, 13.2, W, H)


def _scene(n: int, seed: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    d = torch.float64
    return dict(
        means=torch.randn(n, 3, generator=g, dtype=d) * torch.tensor([0.6, 0.45, 0.3], dtype=d)
        + torch.tensor([0.0, 0.0, 2.5], dtype=d),
        log_scales=-2.6 + 0.8 * torch.rand(n, 3, generator=g, dtype=d),
        quats=torch.randn(n, 4, generator=g, dtype=d),
        opacities=0.05 + 0.9 * torch.rand(n, generator=g, dtype=d),
        channels=torch.rand(n, 5, generator=g, dtype=d),
    )


def _loss_fn(weights: torch.Tensor, view: torch.Tensor, background: torch.Tensor):
    def loss(means, log_scales, quats, opacities, channels, delta):
        cam = exp_se3_torch(delta) @ view
        m2d, conics, depths, radii = project_reference(means, log_scales, quats, cam, *INTRINSICS, 0.01)
        ch = torch.cat([channels, depths[:, None]], dim=1)
        image, trans, _ = rasterize_reference(m2d, conics, opacities, ch, depths, radii, background, W, H)
        return (image * weights).sum() + (trans * weights[..., 0]).sum()

    return loss


def test_reference_gradients_match_finite_differences():
    s = _scene(12, seed=3)
    gen = torch.Generator().manual_seed(7)
    weights = torch.randn(H, W, 6, generator=gen, dtype=torch.float64)
    view = exp_se3_torch(torch.tensor([0.05, -0.03, 0.1, 0.02, -0.04, 0.03], dtype=torch.float64))
    background = torch.tensor([0.3, 0.2, 0.1, 0.0, 0.0, 0.0], dtype=torch.float64)
    inputs = [s[k].requires_grad_() for k in ("means", "log_scales", "quats", "opacities", "channels")]
    inputs.append(torch.zeros(6, dtype=torch.float64, requires_grad=True))
    assert torch.autograd.gradcheck(
        _loss_fn(weights, view, background), inputs, eps=1e-6, atol=1e-5, rtol=1e-4
    )
