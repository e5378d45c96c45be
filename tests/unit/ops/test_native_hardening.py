"""The native core refuses what would crash it: AVX-512 kernels on a CPU without AVX-512, inconsistent
tile lists, non-finite search radii and coordinates; and out-of-memory is a MemoryError."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

from mgslam.ops import optim
from mgslam.ops.raster import (
    bin_gaussians,
    force_simd_path,
    project_gaussians,
    rasterize_backward_native,
    rasterize_forward_native,
    simd_path,
)


def _cpu_has_avx512() -> bool:
    try:
        flags = open("/proc/cpuinfo").read().split()
    except OSError:  # pragma: no cover - not Linux
        return False
    return all(f in flags for f in ("avx512f", "avx512vl", "avx512bw", "avx512dq", "avx512cd"))


# ---- SIMD path ------------------------------------------------------------------------------------


@pytest.mark.skipif(_cpu_has_avx512(), reason="this CPU has AVX-512: forcing it is legitimate")
def test_forcing_avx512_without_avx512_is_refused_not_sigill():
    """Reproducer: force_simd_path("avx512") on this machine (no AVX-512) died with SIGILL."""
    with pytest.raises(ValueError, match="this CPU lacks AVX-512"):
        force_simd_path("avx512")
    assert simd_path() == "avx2"  # nothing was forced
    force_simd_path("avx2")
    try:
        assert simd_path() == "avx2"
    finally:
        force_simd_path("")


def test_unknown_simd_path_is_refused():
    with pytest.raises(ValueError, match="path must be '', 'avx2' or 'avx512', got 'sse'"):
        force_simd_path("sse")


# ---- tile lists -------------------------------------------------------------------------------------

W, H = 48, 40


def _scene(n: int = 60, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    means = torch.randn(n, 3, generator=g) * torch.tensor([0.5, 0.4, 0.2]) + torch.tensor([0.0, 0.0, 2.0])
    log_scales = -2.5 + 0.5 * torch.rand(n, 3, generator=g)
    quats = torch.randn(n, 4, generator=g)
    m2d, conics, depths, radii = project_gaussians(
        means, log_scales, quats, torch.eye(4), 40.0, 40.0, W / 2, H / 2, W, H, 0.01
    )
    opacities = 0.2 + 0.7 * torch.rand(n, generator=g)
    channels = torch.rand(n, 4, generator=g)
    bins = bin_gaussians(m2d, conics, opacities, depths, radii, W, H)
    assert bins.n_pairs > 0
    return m2d.detach(), conics.detach(), opacities, channels, torch.zeros(4), bins


def _forward(scene, bins=None):
    m2d, conics, opacities, channels, background, good = scene
    return rasterize_forward_native(m2d, conics, opacities, channels, background, bins or good, W, H)


def _corrupt(bins, name: str, index: int, value: int):
    tensor = getattr(bins, name).clone()
    tensor[index] = value
    return dataclasses.replace(bins, **{name: tensor})


@pytest.mark.parametrize(
    ("name", "index", "value", "message"),
    [
        ("tile_gaussians", 0, 10_000, r"tile_gaussians holds 10000, outside \[0, 60\)"),
        ("tile_gaussians", -1, -1, r"tile_gaussians holds -1"),
        ("pair_slots", 0, 1 << 30, r"pair_slots holds 1073741824"),
        ("tile_offsets", -1, 1 << 40, r"tile_offsets\[-1\] must equal the number of pairs"),
        ("tile_offsets", 0, 5, r"tile_offsets\[0\] must be 0"),
        ("tile_offsets", 3, -(1 << 40), r"tile_offsets must be non-decreasing"),
        ("pair_base", 1, 1 << 40, r"pair_base must be non-decreasing|pair_base\[-1\]"),
    ],
)
def test_inconsistent_tile_lists_are_refused_by_both_raster_passes(name, index, value, message):
    scene = _scene()
    bad = _corrupt(scene[-1], name, index, value)
    with pytest.raises(ValueError, match=f"raster_forward: inconsistent tile lists: {message}"):
        _forward(scene, bad)
    image, transmittance, _, last, _ = _forward(scene)
    saved = (*scene[:5], transmittance, last)
    grads = (torch.ones_like(image), torch.ones_like(transmittance))
    with pytest.raises(ValueError, match=f"raster_backward: inconsistent tile lists: {message}"):
        rasterize_backward_native(saved, bad, W, H, *grads)
    rasterize_backward_native(saved, scene[-1], W, H, *grads)  # the intact lists still work


def test_backward_refuses_a_last_contributor_beyond_its_tile_list():
    scene = _scene()
    image, transmittance, _, last, _ = _forward(scene)
    bad_last = last.clone()
    bad_last[0, 0] = scene[-1].n_pairs + 5
    saved = (*scene[:5], transmittance, bad_last)
    with pytest.raises(ValueError, match=r"last holds .* beyond its tile's list"):
        rasterize_backward_native(
            saved, scene[-1], W, H, torch.ones_like(image), torch.ones_like(transmittance)
        )


def test_bin_fill_refuses_rectangles_outside_the_grid_or_miscounted():
    from mgslam.ops.native import core

    n, tiles = 3, ((W + 15) // 16) * ((H + 15) // 16)
    depths = np.ones(n, np.float32)
    outs = (np.empty(tiles + 1, np.int64), np.empty(3, np.int32), np.empty(3, np.int32))
    good = np.array([[0, 0, 1, 1], [1, 1, 3, 2], [0, 0, 0, 0]], np.int32)
    base = np.array([0, 1, 3, 3], np.int64)
    core().raster_bin_fill(depths, good, base, W, H, *outs)
    assert outs[0][-1] == 3
    outside = good.copy()
    outside[1, 2] = 99
    with pytest.raises(ValueError, match=r"rects\[1\] is not a rectangle of the tile grid"):
        core().raster_bin_fill(depths, outside, base, W, H, *outs)
    with pytest.raises(ValueError, match=r"pair_base does not count the tiles of rects\[0\]"):
        core().raster_bin_fill(depths, good, np.array([0, 2, 3, 3], np.int64), W, H, *outs)


def test_image_size_is_bounded():
    with pytest.raises(ValueError, match=r"width and height must be in \[1, 65536\]"):
        _scene_bins_of_size(1 << 20)


def _scene_bins_of_size(width: int):
    one = torch.ones(1)
    return bin_gaussians(torch.zeros(1, 2), torch.ones(1, 3), one, one, one.to(torch.int32), width, 10)


# ---- projection search ---------------------------------------------------------------------------

INTR = (500.0, 500.0, 319.5, 239.5)


def _search_scene(rng, n=80):
    z = rng.uniform(1.0, 4.0, n)
    uv = rng.uniform([10, 10], [630, 470], (n, 2))
    pts = np.stack([(uv[:, 0] - INTR[2]) / INTR[0] * z, (uv[:, 1] - INTR[3]) / INTR[1] * z, z], 1)
    desc = rng.integers(0, 256, (n, 32), dtype=np.uint8)
    kp = (uv + rng.normal(0, 0.5, uv.shape)).astype(np.float32)
    return np.eye(4), pts, desc, kp, desc.copy()


@pytest.mark.parametrize("radius", [float("nan"), float("inf"), -1.0])
def test_projection_search_refuses_a_non_finite_or_negative_radius(rng, radius):
    pose, pts, desc, kp, kdesc = _search_scene(rng)
    for fn in (optim.search_by_projection, optim.search_by_projection_reference):
        with pytest.raises(ValueError, match="radius_px must be finite and >= 0"):
            fn(pose, INTR, (640, 480), pts, desc, kp, kdesc, radius)


def test_projection_search_huge_radius_and_bad_keypoints_match_the_twin(rng):
    """Doubles used to be cast to int unchecked: a 1e300 radius, NaN or 1e30 keypoints were UB."""
    pose, pts, desc, kp, kdesc = _search_scene(rng)
    kp[:5] = np.nan
    kp[5:10] = np.float32(1e30)
    kp[10:15] = np.float32(-1e30)
    scales = np.array([1.0, 1e30], np.float32)  # octave 1: radius x 1e30 overflows nothing
    octave = (np.arange(len(pts)) % 2).astype(np.int32)
    for radius in (4.0, 1e300):
        kwargs = dict(landmark_octave=octave, keypoint_octave=octave, scale_factors=scales, ratio=1.0)
        native = optim.search_by_projection(pose, INTR, (640, 480), pts, desc, kp, kdesc, radius, **kwargs)
        twin = optim.search_by_projection_reference(
            pose, INTR, (640, 480), pts, desc, kp, kdesc, radius, **kwargs
        )
        for a, b in zip(native, twin, strict=True):
            np.testing.assert_array_equal(a, b)
        assert not np.isin(native[1], np.arange(15)).any()  # the NaN / far keypoints never match
        assert len(native[0]) > 0.7 * (len(pts) - 15)


# ---- out of memory --------------------------------------------------------------------------------


def _asan_loaded() -> bool:
    try:
        return "libasan" in open("/proc/self/maps").read()
    except OSError:  # pragma: no cover - not Linux
        return False


@pytest.mark.skipif(_asan_loaded(), reason="AddressSanitizer aborts on a failed operator new by design")
def test_out_of_memory_in_the_tile_kernels_is_a_memory_error():
    """Per-thread scratch used to be allocated inside the OpenMP region: std::bad_alloc there ends the
    process (std::terminate). Under an address-space limit the call must raise MemoryError instead."""
    script = textwrap.dedent(
        """
        import resource
        import numpy as np
        from mgslam.ops.native import core

        # One Gaussian listed 20M times in tile 0: consistent lists whose longest tile needs ~2 GB
        # of scratch per thread (16 x max_list ints of row lists alone), far above the limit.
        p, w, h = 20_000_000, 32, 32
        offsets = np.full(5, p, np.int64); offsets[0] = 0
        gaussians = np.zeros(p, np.int32)
        slots = np.arange(p, dtype=np.int32)
        base = np.array([0, p], np.int64)
        f = lambda *s: np.zeros(s, np.float32)
        args = (f(1, 2), np.array([[1, 0, 1]], np.float32), f(1) + 0.5, f(1, 3), f(3), f(1) + 1, w, h,
                offsets, gaussians, slots, base, f(h, w, 3), f(h, w), np.zeros((h, w), np.int32),
                np.zeros((h, w), np.int32))
        vm = int(next(l.split()[1] for l in open("/proc/self/status") if l.startswith("VmSize"))) * 1024
        resource.setrlimit(resource.RLIMIT_AS, (vm + (1 << 30), resource.RLIM_INFINITY))
        try:
            core().raster_forward(*args)
        except MemoryError:
            print("MemoryError")
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "MemoryError"
