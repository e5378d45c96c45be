"""The Kinect-like depth noise model: stated sigma, disparity quantisation, range and edge dropouts."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.datasets.synthetic import DepthNoiseConfig
from mgslam.datasets.synthetic.noise import add_depth_noise, depth_sigma_m, quantise_disparity

FOCAL = 525.0


@pytest.mark.parametrize("z", [0.8, 2.0, 4.0])
def test_gaussian_part_has_the_stated_sigma(z):
    config = DepthNoiseConfig(disparity_subpixel=0.0, edge_dropout=0.0)
    depth = np.full((400, 500), z, np.float32)
    noisy = add_depth_noise(depth, FOCAL, config, np.random.default_rng(0))
    sigma = 0.0012 + 0.0019 * (z - 0.4) ** 2
    assert depth_sigma_m(np.float32(z), config) == pytest.approx(sigma)
    assert np.all(noisy > 0)
    assert noisy.std() == pytest.approx(sigma, rel=0.02)
    assert abs(noisy.mean() - z) < 3 * sigma / np.sqrt(noisy.size) + 1e-6


def test_disparity_quantisation_puts_depth_on_the_disparity_grid():
    config = DepthNoiseConfig()
    depth = np.linspace(0.5, 5.0, 1000, dtype=np.float32)[None]
    quantised = quantise_disparity(depth, FOCAL, config)
    steps = FOCAL * config.baseline_m / quantised / config.disparity_subpixel
    np.testing.assert_allclose(steps, np.round(steps), atol=2e-3)
    # Rounding moves depth by at most half a step, and the step grows with z^2: z^2 / (f b) / 8
    # (1.5 mm at 0.7 m, 2.9 cm at 3 m).
    half_step = 0.5 * depth**2 / (FOCAL * config.baseline_m) * config.disparity_subpixel
    assert np.all(np.abs(quantised - depth) <= 1.02 * half_step)
    assert np.abs(quantised - depth).max() > 0.8 * half_step.max()


def test_far_near_and_edge_pixels_become_invalid():
    config = DepthNoiseConfig(edge_dropout=1.0)
    depth = np.full((60, 80), 2.0, np.float32)
    depth[:, 40:] = 3.0  # a depth edge between columns 39 and 40
    depth[:5] = 7.0  # beyond the range
    depth[-5:] = 0.2  # too near
    depth[30, 10] = 0.0  # already invalid
    noisy = add_depth_noise(depth, FOCAL, config, np.random.default_rng(1))
    assert np.all(noisy[:5] == 0) and np.all(noisy[-5:] == 0) and noisy[30, 10] == 0
    assert np.all(noisy[10:50, 39:41] == 0)
    assert np.all(noisy[10:50, 5:9] > 0) and np.all(noisy[10:50, 45:75] > 0)
    half = add_depth_noise(depth, FOCAL, DepthNoiseConfig(edge_dropout=0.5), np.random.default_rng(2))
    assert 0.35 < np.mean(half[10:50, 39:41] == 0) < 0.65
