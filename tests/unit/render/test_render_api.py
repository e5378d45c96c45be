"""The public render() API: shapes, closed forms, gradients reaching every input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from mgslam.render import GaussianParams, render, resolve_backend
from mgslam.types import Camera

BACKENDS = ["cpu", "torch"]


@pytest.mark.parametrize("backend", BACKENDS)
def test_outputs_have_documented_shapes(backend, gaussians, small_camera, identity_pose):
    g = gaussians(200, n_feat=4)
    out = render(g, small_camera, identity_pose, background=(0.2, 0.3, 0.4), backend=backend)
    h, w = small_camera.height, small_camera.width
    assert out.color.shape == (h, w, 3) and out.features.shape == (h, w, 4)
    assert out.depth.shape == (h, w) and out.alpha.shape == (h, w) and out.n_contrib.shape == (h, w)
    assert out.radii_px.shape == (200,) and out.radii_px.dtype == torch.int32
    assert torch.equal(out.visible, out.radii_px > 0) and out.means2d.shape == (200, 2)
    assert float(out.alpha.detach().min()) >= 0 and float(out.alpha.detach().max()) <= 1
    empty = out.n_contrib == 0
    assert empty.any() and (~empty).any()
    torch.testing.assert_close(out.color[empty], torch.tensor([0.2, 0.3, 0.4]).expand(int(empty.sum()), 3))
    assert torch.all(out.depth[empty] == 0) and torch.all(out.alpha[empty] == 0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_single_isotropic_gaussian_matches_closed_form(backend):
    # Sphere of std s at depth z on the optical axis: screen std f s / z, conic 1 / (var + 0.3).
    cam = Camera(fx=100.0, fy=100.0, cx=31.0, cy=23.0, width=64, height=48)
    s, z, o = 0.02, 2.0, 0.8
    g = GaussianParams(
        means=torch.tensor([[0.0, 0.0, z]]),
        log_scales=torch.full((1, 3), math.log(s)),
        quats_xyzw=torch.tensor([[0.3, -0.2, 0.1, 0.9]]),
        opacity_logits=torch.tensor([math.log(o / (1 - o))]),
        colors=torch.tensor([[1.0, 0.5, 0.25]]),
    )
    out = render(g, cam, np.eye(4), backend=backend)
    var = (100.0 * s / z) ** 2 + 0.3
    v, u = torch.meshgrid(torch.arange(48.0), torch.arange(64.0), indexing="ij")
    alpha = o * torch.exp(-0.5 * ((u - 31) ** 2 + (v - 23) ** 2) / var)
    alpha = torch.where(alpha >= 1 / 255, alpha, torch.zeros_like(alpha))
    radius = math.ceil(3 * math.sqrt(var))
    inside = ((u - 31).abs() <= radius + 16) & ((v - 23).abs() <= radius + 16)  # a tile of slack
    torch.testing.assert_close(out.alpha[inside], alpha[inside], atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(out.depth[23, 31], torch.tensor(z * o), rtol=1e-5, atol=0)
    torch.testing.assert_close(out.color[23, 31], o * torch.tensor([1.0, 0.5, 0.25]), rtol=1e-5, atol=0)
    assert int(out.radii_px[0]) == radius and int(out.n_contrib[23, 31]) == 1
    torch.testing.assert_close(out.means2d[0], torch.tensor([31.0, 23.0]))
    # The expected depth is the surface's z wherever alpha >= 0.5, and 0 where it is less.
    expected = out.expected_depth()
    covered = out.alpha >= 0.5
    assert covered.any() and (~covered & (out.alpha > 0)).any()
    torch.testing.assert_close(expected[covered], torch.full_like(expected[covered], z), rtol=1e-5, atol=0)
    assert torch.all(expected[~covered] == 0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_backward_reaches_every_parameter_and_the_pose(backend, gaussians, small_camera, identity_pose):
    g = gaussians(150)
    delta = torch.zeros(6, requires_grad=True)
    out = render(g, small_camera, identity_pose, pose_delta=delta, backend=backend)
    loss = out.color.square().sum() + out.features.sum() + 0.1 * out.depth.sum() + out.alpha.sum()
    loss.backward()
    for name in ("means", "log_scales", "quats_xyzw", "opacity_logits", "colors", "features"):
        grad = getattr(g, name).grad
        assert grad is not None and torch.isfinite(grad).all(), name
        assert torch.all(grad[~out.visible] == 0), name
        assert grad[out.visible].abs().sum() > 0, name
    assert torch.isfinite(delta.grad).all() and delta.grad.abs().sum() > 0
    assert out.means2d.grad is not None and out.means2d.grad[out.visible].abs().sum() > 0


def test_means2d_grad_exists_when_only_colours_require_grad(gaussians, small_camera, identity_pose):
    g = gaussians(50)
    for name in ("means", "log_scales", "quats_xyzw", "opacity_logits"):
        getattr(g, name).requires_grad_(False)
    out = render(g, small_camera, identity_pose, backend="torch")
    out.color.sum().backward()
    assert out.means2d.grad is not None and out.means2d.grad.abs().sum() > 0


def test_pose_delta_moves_the_camera_like_world_from_cam(gaussians, small_camera):
    # exp(delta) @ cam_from_world with a pure translation delta equals shifting the camera by -delta.
    g = gaussians(100)
    delta = torch.tensor([0.05, -0.02, 0.1, 0.0, 0.0, 0.0])
    moved = np.eye(4)
    moved[:3, 3] = -delta[:3].numpy()
    a = render(g, small_camera, np.eye(4), pose_delta=delta, backend="torch").color
    b = render(g, small_camera, moved, backend="torch").color
    torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)


def test_bad_inputs_raise_clear_errors(gaussians, small_camera):
    with pytest.raises(ValueError, match="backend"):
        resolve_backend("vulkan", torch.device("cpu"))
    with pytest.raises(ValueError, match="quats_xyzw"):
        GaussianParams(
            torch.zeros(2, 3), torch.zeros(2, 3), torch.zeros(2, 3), torch.zeros(2), torch.zeros(2, 3)
        )
    with pytest.raises(ValueError, match="4×4"):
        render(gaussians(3), small_camera, np.eye(3), backend="torch")
