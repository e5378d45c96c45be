"""Edge cases: near plane, image border, degenerate scales, empty and huge maps, bad input."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

from mgslam.render import GaussianParams, render
from mgslam.types import Camera

CAMERA = Camera(fx=60.0, fy=60.0, cx=31.5, cy=23.5, width=64, height=48)


def _params(means, log_scales, opacity=0.9, seed=0) -> GaussianParams:
    n = len(means)
    g = torch.Generator().manual_seed(seed)
    return GaussianParams(
        means=torch.tensor(means, dtype=torch.float32).requires_grad_(),
        log_scales=torch.tensor(log_scales, dtype=torch.float32).requires_grad_(),
        quats_xyzw=torch.randn(n, 4, generator=g).requires_grad_(),
        opacity_logits=torch.full((n,), math.log(opacity / (1 - opacity))).requires_grad_(),
        colors=torch.rand(n, 3, generator=g).requires_grad_(),
        features=torch.rand(n, 3, generator=g).requires_grad_(),
    )


def _compare(helpers, g, **kw):
    out_c, grads_c = helpers.render_and_grads(g, CAMERA, np.eye(4), "cpu", **kw)
    out_t, grads_t = helpers.render_and_grads(g, CAMERA, np.eye(4), "torch", **kw)
    for name in ("color", "depth", "alpha", "features"):
        a = getattr(out_c, name).detach()
        assert torch.isfinite(a).all(), name
        assert float((a - getattr(out_t, name).detach()).abs().max()) < 1e-4, name
    assert torch.equal(out_c.radii_px, out_t.radii_px)
    for name, grad in grads_c.items():
        assert torch.isfinite(grad).all(), name
        if float(grads_t[name].norm()) > 1e-5:  # below that it is float rounding noise
            assert helpers.rel_err(grad, grads_t[name]) < 1e-3, name
    return out_c, grads_c


def test_behind_camera_and_near_plane(helpers):
    means = [[0.0, 0.0, -1.0], [0.1, 0.0, 0.005], [0.0, 0.05, 0.02], [0.2, 0.1, 2.0], [-0.3, 0.0, 0.5]]
    log_scales = [[-2.0] * 3, [-2.0] * 3, [math.log(0.05)] * 3, [-3.0] * 3, [-1.0, -1.0, -1.0]]
    log_scales = (np.array(log_scales) + np.array([0.0, -0.3, -0.6])).tolist()  # anisotropic
    out, grads = _compare(helpers, _params(means, log_scales), near_m=0.01)
    radii = out.radii_px.tolist()
    assert radii[0] == 0 and radii[1] == 0  # behind the camera, in front of it but closer than near_m
    assert radii[2] > 0 and radii[3] > 0 and radii[4] > 0  # straddling the near plane: kept
    for name in ("means", "log_scales", "colors"):
        assert torch.all(grads[name][:2] == 0), name


def test_gaussians_on_and_beyond_the_image_border(helpers):
    # Centres a few pixels outside each edge reach in; ones far outside are culled.
    means = [
        [-32.0 / 60 * 2.0 - 0.05, 0.0, 2.0],
        [0.0, 24.5 / 60 * 2.0 + 0.05, 2.0],
        [1.2, 0.3, 2.0],
        [-5.0, 0, 2.0],
    ]
    out, _ = _compare(helpers, _params(means, [[math.log(0.05), math.log(0.03), math.log(0.02)]] * 4))
    assert out.radii_px[0] > 0 and out.radii_px[1] > 0 and out.radii_px[3] == 0
    assert float(out.alpha[:, 0].detach().max()) > 0.05 and float(out.alpha[-1].detach().max()) > 0.05


def test_degenerate_scales(helpers):
    means = [[0.0, 0.0, 3.0], [0.3, 0.1, 3.0], [-0.3, -0.1, 2.5], [0.1, -0.2, 4.0]]
    log_scales = [[-25.0] * 3, [-1.0, -25.0, -25.0], [math.log(3.0)] * 3, [-25.0, -1.5, -2.0]]
    out, _ = _compare(helpers, _params(means, log_scales))
    assert out.visible.all()
    # A point-like Gaussian is the 0.3 px^2 dilation alone: a 3-sigma radius of ceil(3 sqrt(0.4)).
    assert int(out.radii_px[0]) == math.ceil(3 * math.sqrt(0.3 + math.sqrt(0.1)))


def test_zero_gaussians_give_the_background(helpers):
    g = _params(np.zeros((0, 3)), np.zeros((0, 3)))
    for backend in ("cpu", "torch"):
        out = render(g, CAMERA, np.eye(4), background=(0.1, 0.2, 0.3), backend=backend)
        torch.testing.assert_close(out.color, torch.tensor([0.1, 0.2, 0.3]).expand(48, 64, 3))
        assert torch.all(out.alpha == 0) and torch.all(out.n_contrib == 0) and out.radii_px.numel() == 0
        if out.color.requires_grad:
            out.color.sum().backward()
            assert g.means.grad.shape == (0, 3)


def test_one_gaussian_matches_reference(helpers):
    _compare(helpers, _params([[0.05, -0.02, 1.5]], [[-3.0, -2.5, -2.0]]))


def test_rejects_bad_arrays():
    g = _params([[0.0, 0.0, 1.0]], [[-2.0] * 3])
    with pytest.raises(ValueError, match="float32"):
        GaussianParams(g.means.double(), g.log_scales, g.quats_xyzw, g.opacity_logits, g.colors)
    with pytest.raises(ValueError, match="features"):
        GaussianParams(g.means, g.log_scales, g.quats_xyzw, g.opacity_logits, g.colors, torch.zeros(2, 3))
    with pytest.raises(ValueError, match="pose_delta"):
        render(g, CAMERA, np.eye(4), pose_delta=torch.zeros(5), backend="cpu")


@pytest.mark.slow
def test_a_million_gaussians_fit_in_two_gib_at_640x480():
    # Peak resident memory of a fresh process rendering 1M Gaussians forward and backward.
    script = textwrap.dedent(
        """
        import resource, numpy as np, torch
        from mgslam.render import GaussianParams, render
        from mgslam.types import Camera
        n = 1_000_000
        g = torch.Generator().manual_seed(0)
        z = 1.5 + 4.5 * torch.rand(n, generator=g)
        xy = (torch.rand(n, 2, generator=g) - 0.5) * torch.tensor([1.3, 1.0]) * z[:, None]
        params = GaussianParams(
            means=torch.cat([xy, z[:, None]], 1).requires_grad_(),
            log_scales=(torch.log(z * 0.003)[:, None] + 0.3 * torch.randn(n, 3, generator=g))
            .requires_grad_(),
            quats_xyzw=torch.randn(n, 4, generator=g).requires_grad_(),
            opacity_logits=torch.randn(n, generator=g).requires_grad_(),
            colors=torch.rand(n, 3, generator=g).requires_grad_(),
            features=torch.rand(n, 3, generator=g).requires_grad_(),
        )
        cam = Camera(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480)
        out = render(params, cam, np.eye(4), pose_delta=torch.zeros(6, requires_grad=True), backend="cpu")
        (out.color.sum() + out.depth.sum() + out.features.sum()).backward()
        assert torch.isfinite(params.means.grad).all() and int(out.visible.sum()) > 900_000
        print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20)
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    peak_gib = float(result.stdout.strip().splitlines()[-1])
    assert peak_gib < 2.0, f"peak RSS {peak_gib:.2f} GiB"
