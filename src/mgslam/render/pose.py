"""Differentiable SE(3) helpers in torch for the renderer's camera (twists are ``(rho, phi)``)."""

from __future__ import annotations

import torch


def _skew(v: torch.Tensor) -> torch.Tensor:
    zero = torch.zeros_like(v[0])
    return torch.stack([zero, -v[2], v[1], v[2], zero, -v[0], -v[1], v[0], zero]).reshape(3, 3)


def exp_se3_torch(twist: torch.Tensor) -> torch.Tensor:
    """4×4 transform ``exp(twist)`` of a 6-vector ``(rho, phi)``; differentiable, also at zero.

    Matches :func:`mgslam.geometry.exp_se3`; small angles use Taylor series so the gradient at
    the identity is exact.
    """
    twist = twist.reshape(6)
    rho, phi = twist[:3], twist[3:]
    theta2 = torch.dot(phi, phi)
    small = theta2 < 1e-8
    theta2_s = torch.where(small, torch.ones_like(theta2), theta2)
    theta = torch.sqrt(theta2_s)
    a = torch.where(small, 1 - theta2 / 6, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24, (1 - torch.cos(theta)) / theta2_s)
    c = torch.where(small, 1.0 / 6 - theta2 / 120, (1 - torch.sin(theta) / theta) / theta2_s)
    W = _skew(phi)
    WW = W @ W
    eye = torch.eye(3, dtype=twist.dtype, device=twist.device)
    R = eye + a * W + b * WW
    V = eye + b * W + c * WW
    top = torch.cat([R, (V @ rho)[:, None]], dim=1)
    bottom = torch.tensor([[0.0, 0.0, 0.0, 1.0]], dtype=twist.dtype, device=twist.device)
    return torch.cat([top, bottom], dim=0)


def rigid_inverse_torch(b_from_a: torch.Tensor) -> torch.Tensor:
    """``a_from_b`` of a 4×4 rigid transform; differentiable."""
    R_t = b_from_a[:3, :3].T
    top = torch.cat([R_t, -(R_t @ b_from_a[:3, 3])[:, None]], dim=1)
    return torch.cat([top, b_from_a[3:4]], dim=0)
