"""The native CPU backend against the pure-PyTorch reference: images and every gradient."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from mgslam.geometry import exp_se3
from mgslam.ops.raster import force_simd_path, simd_path
from mgslam.types import Camera

CAMERA = Camera(fx=70.0, fy=72.0, cx=39.3, cy=30.2, width=80, height=60)


def _assert_match(helpers, g, camera, world_from_cam, **kw):
    out_c, grads_c = helpers.render_and_grads(g, camera, world_from_cam, "cpu", **kw)
    out_t, grads_t = helpers.render_and_grads(g, camera, world_from_cam, "torch", **kw)
    for name in ("color", "depth", "alpha", "features"):
        a, b = getattr(out_c, name), getattr(out_t, name)
        if b is None:
            assert a is None
            continue
        assert float((a - b).detach().abs().max()) < 1e-4, name
    assert torch.equal(out_c.radii_px, out_t.radii_px)
    assert torch.equal(out_c.n_contrib, out_t.n_contrib)
    for name, ref in grads_t.items():
        assert ref is not None and float(ref.norm()) > 0, name
        err = helpers.rel_err(grads_c[name], ref)
        assert err < 1e-3, f"{name}: relative error {err:.2e}"
    return out_c


def test_random_scene_matches_reference(helpers):
    g = helpers.make_gaussians(400, seed=1)
    world_from_cam = exp_se3(np.array([0.1, -0.05, -0.2, 0.03, -0.02, 0.05]))
    _assert_match(helpers, g, CAMERA, world_from_cam, background=(0.2, 0.4, 0.1))


def test_structured_saturating_wall_matches_reference(helpers):
    # Three opaque layers: most pixels stop early at transmittance 1e-4.
    g = helpers.make_wall(14, 18, seed=2)
    out = _assert_match(helpers, g, CAMERA, np.eye(4), background=(1.0, 1.0, 1.0))
    transmittance = 1 - out.alpha.detach().double()
    assert float(transmittance.min()) < 1e-3 and float(transmittance.min()) > 1e-4 * (1 - 1e-3)


@pytest.mark.parametrize("n_feat", [0, 5])
def test_other_channel_counts_match_reference(helpers, n_feat):
    # 4 channels (no features) and 9 channels (generic kernel) besides the default 7.
    g = helpers.make_gaussians(200, seed=3, n_feat=n_feat)
    _assert_match(helpers, g, CAMERA, np.eye(4))


def test_avx2_and_avx512_paths_agree(helpers):
    g = helpers.make_gaussians(300, seed=4)
    results = {}
    for path in ("avx2", "avx512"):
        if path == "avx512" and simd_path() != "avx512":
            pytest.skip("this CPU has no AVX-512")
        force_simd_path(path)
        try:
            results[path] = helpers.render_and_grads(g, CAMERA, np.eye(4), "cpu")
        finally:
            force_simd_path("")
    (out_a, grads_a), (out_b, grads_b) = results["avx2"], results["avx512"]
    assert float((out_a.color - out_b.color).detach().abs().max()) < 1e-5
    for name, ref in grads_b.items():
        assert helpers.rel_err(grads_a[name], ref) < 1e-4, name


def test_results_are_bitwise_identical_across_runs_and_thread_counts(helpers):
    from mgslam.ops.native import core

    g = helpers.make_wall(10, 12, seed=5)
    threads = core().get_num_threads()
    runs = [helpers.render_and_grads(g, CAMERA, np.eye(4), "cpu") for _ in range(2)]
    core().set_num_threads(1)
    try:
        runs.append(helpers.render_and_grads(g, CAMERA, np.eye(4), "cpu"))
    finally:
        core().set_num_threads(threads)
    (out0, grads0) = runs[0]
    for out, grads in runs[1:]:
        for name in ("color", "features", "depth", "alpha", "n_contrib", "radii_px"):
            assert torch.equal(getattr(out, name), getattr(out0, name)), name
        for name, grad in grads.items():
            assert torch.equal(grad, grads0[name]), name


def test_pose_gradient_matches_reference_away_from_identity(helpers):
    # A non-zero pose_delta exercises the exp-map Jacobian on both backends.
    g = helpers.make_gaussians(150, seed=6)
    delta0 = torch.tensor([0.05, 0.02, -0.1, 0.04, -0.03, math.pi / 20])
    grads = {}
    for backend in ("cpu", "torch"):
        from mgslam.render import render

        delta = delta0.clone().requires_grad_()
        out = render(helpers.clone(g), CAMERA, np.eye(4), pose_delta=delta, backend=backend)
        (out.color.square().sum() + out.depth.sum()).backward()
        grads[backend] = delta.grad
    assert helpers.rel_err(grads["cpu"], grads["torch"]) < 1e-3


def _tile_fragments(g, camera) -> tuple[int, int]:
    """Fragments (Gaussian-pixel evaluations) of one native forward and backward at the identity pose."""
    from mgslam.ops.raster import project_gaussians, tile_fragments

    intr = (camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height)
    with torch.no_grad():
        m2d, conics, depths, radii = project_gaussians(
            g.means, g.log_scales, g.quats_xyzw, torch.eye(4), *intr, 0.01
        )
        channels = torch.cat([g.colors, g.features, depths[:, None]], 1)
        return tile_fragments(
            m2d, conics, torch.sigmoid(g.opacity_logits), channels, depths, radii, *intr[4:]
        )


def test_avx2_row_cut_skips_half_rows_and_matches_reference(helpers):
    # The AVX2 kernels skip each 8-pixel half row on which a Gaussian's alpha stays below 1/255
    # (row_below_cut). Small elongated Gaussians make many half rows skippable; images and every
    # gradient must still match the reference, and the kernels must evaluate fewer fragments than
    # the AVX-512 ones, which evaluate every 16-pixel row they visit.
    g = helpers.make_gaussians(500, seed=7, log_scale_range=(-5.0, -2.5))
    force_simd_path("avx2")
    try:
        _assert_match(helpers, g, CAMERA, np.eye(4))
        fwd_avx2, bwd_avx2 = _tile_fragments(g, CAMERA)
    finally:
        force_simd_path("")
    if simd_path() != "avx512":
        pytest.skip("this CPU has no AVX-512 to compare fragment counts with")
    fwd_avx512, bwd_avx512 = _tile_fragments(g, CAMERA)
    assert fwd_avx2 < 0.9 * fwd_avx512 and bwd_avx2 < 0.9 * bwd_avx512, (
        fwd_avx2,
        fwd_avx512,
        bwd_avx2,
        bwd_avx512,
    )
