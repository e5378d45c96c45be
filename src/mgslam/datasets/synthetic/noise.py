"""Kinect-like depth noise: depth-dependent Gaussian noise, disparity quantisation, dropouts.

Model (per pixel, z in metres):
    z' = z + N(0, sigma(z)^2),  sigma(z) = sigma_base + sigma_quad * (z - sigma_offset)^2
then z' is quantised in disparity d = f * b / z' to steps of ``disparity_subpixel`` pixels, and
pixels become invalid (0) outside [min_depth, max_depth] and, with probability ``edge_dropout``,
next to depth edges (a relative jump above ``edge_rel_jump`` to a 4-neighbour).
"""

from __future__ import annotations

import numpy as np

from mgslam.datasets.synthetic.config import DepthNoiseConfig


def depth_sigma_m(depth_m: np.ndarray, config: DepthNoiseConfig) -> np.ndarray:
    """Standard deviation (m) of the Gaussian depth noise at depth ``depth_m``."""
    return config.sigma_base_m + config.sigma_quad_per_m * (depth_m - config.sigma_offset_m) ** 2


def quantise_disparity(depth_m: np.ndarray, focal_px: float, config: DepthNoiseConfig) -> np.ndarray:
    """Rounds depth to the nearest depth whose disparity is a multiple of the subpixel step."""
    if config.disparity_subpixel <= 0:
        return depth_m
    fb = focal_px * config.baseline_m
    with np.errstate(divide="ignore"):
        steps = np.round(fb / depth_m / config.disparity_subpixel)
        quantised = fb / (steps * config.disparity_subpixel)
    return np.where((depth_m > 0) & (steps > 0), quantised, 0.0).astype(np.float32)


def depth_edges(depth_m: np.ndarray, rel_jump: float) -> np.ndarray:
    """Pixels whose depth differs from a 4-neighbour by more than ``rel_jump`` relative (H×W bool)."""
    edges = np.zeros(depth_m.shape, bool)
    for axis in (0, 1):
        a = depth_m[:-1] if axis == 0 else depth_m[:, :-1]
        b = depth_m[1:] if axis == 0 else depth_m[:, 1:]
        jump = np.abs(a - b) > rel_jump * np.minimum(a, b)
        if axis == 0:
            edges[:-1] |= jump
            edges[1:] |= jump
        else:
            edges[:, :-1] |= jump
            edges[:, 1:] |= jump
    return edges


def add_depth_noise(
    depth_m: np.ndarray, focal_px: float, config: DepthNoiseConfig, rng: np.random.Generator
) -> np.ndarray:
    """Noisy copy of an H×W float32 depth image (0 = invalid stays invalid)."""
    valid = depth_m > 0
    noisy = depth_m + rng.standard_normal(depth_m.shape, dtype=np.float32) * depth_sigma_m(depth_m, config)
    noisy = quantise_disparity(np.where(valid, noisy, 0.0).astype(np.float32), focal_px, config)
    drop = depth_edges(depth_m, config.edge_rel_jump) & (
        rng.random(depth_m.shape, dtype=np.float32) < config.edge_dropout
    )
    drop |= (noisy < config.min_depth_m) | (noisy > config.max_depth_m) | ~valid
    return np.where(drop, 0.0, noisy).astype(np.float32)
