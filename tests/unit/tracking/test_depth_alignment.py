"""The keyframe depth maps and source points of the dense term: block medians on noisy depth."""

from __future__ import annotations

import numpy as np

from mgslam.config.depth_term import DepthTermConfig
from mgslam.ops.pointcloud import backproject_depth
from mgslam.tracking.depth_alignment import (
    block_intrinsics,
    block_median_depth,
    depth_sigma_m,
    depth_sources,
    keyframe_depth,
    planar_mask,
)
from mgslam.types import Camera

CAMERA = Camera(525.0, 525.0, 319.5, 239.5, 640, 480)
CONFIG = DepthTermConfig()


def _tilted_wall(z0: float = 2.0, slope: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Exact depth of the plane ``z = z0 + slope * x`` seen from the origin, and its unit normal."""
    u = np.arange(CAMERA.width, dtype=np.float64)[None, :].repeat(CAMERA.height, 0)
    ray_x = (u - CAMERA.cx) / CAMERA.fx
    depth = z0 / (1.0 - slope * ray_x)  # z = z0 + slope * ray_x * z
    normal = np.array([-slope, 0.0, 1.0]) / np.hypot(slope, 1.0)
    return depth.astype(np.float32), normal


def test_block_median_of_the_usable_pixels_and_none_below_half():
    depth = np.zeros((4, 8), np.float32)
    depth[:, :4] = np.arange(16, dtype=np.float32).reshape(4, 4) * 0.1 + 1.0  # 1.0 .. 2.5
    depth[0, 0] = 0.0  # invalid: left out of the median
    depth[1, 1] = np.nan
    depth[:, 4:] = 2.0
    depth[:3, 4:] = 0.0  # 4 of 16 usable: no sample
    out = block_median_depth(depth, 4, CONFIG)
    valid = depth[:, :4][np.isfinite(depth[:, :4]) & (depth[:, :4] > 0)]
    assert out.shape == (1, 2)
    assert np.isclose(out[0, 0], np.median(valid)) and out[0, 1] == 0.0


def test_block_intrinsics_put_the_median_vertices_on_the_plane():
    """Every vertex of a block-median map back-projected with :func:`block_intrinsics` lies on the
    tilted wall (sampling from the block corner instead would be off by 1.5 px, mm on this wall)."""
    depth, normal = _tilted_wall()
    for block in (4, 8, 16):
        z = block_median_depth(depth, block, CONFIG)
        vertex, _, _ = backproject_depth(z, *block_intrinsics(CAMERA, block))
        offset = vertex.reshape(-1, 3) @ normal - 2.0 / np.hypot(0.5, 1.0)
        assert np.abs(offset).max() < 2e-4, block


def test_noisy_plain_wall_keeps_most_of_its_map():
    """Kinect-like noise on a plain wall at 2 m: the keyframe map keeps a vertex at most pixels and
    the sources most samples. Single pixels per block (before) gave normals so noisy that
    planar_mask kept 16 % of such a wall on bare_fast seed 1."""
    rng = np.random.default_rng(3)
    depth, normal = _tilted_wall()
    noisy = (depth + rng.normal(size=depth.shape) * depth_sigma_m(depth, CONFIG)).astype(np.float32)
    kept = np.mean(keyframe_depth(noisy, CAMERA, CONFIG).vertex[..., 2] > 0)
    stride = CONFIG.target_stride_px
    single = noisy[::stride, ::stride]
    _, single_normal, _ = backproject_depth(single, CAMERA.fx / stride, CAMERA.fy / stride,
                                            CAMERA.cx / stride, CAMERA.cy / stride)  # fmt: skip
    kept_single = np.mean(planar_mask(single_normal) & (single > 0))
    assert kept > 0.85 and kept_single < 0.5
    sources = depth_sources(noisy, CAMERA, CONFIG)
    strides = [CONFIG.source_stride_px * 2**level for level in range(2)]
    n_samples = sum((CAMERA.height // s) * (CAMERA.width // s) for s in strides)
    assert len(sources) > 0.85 * n_samples
    assert np.median(np.abs(sources.normals @ normal)) > 0.995  # within ~6 degrees of the wall's
