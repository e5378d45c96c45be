"""Colour models of new Gaussians: knn, patch inpainting, PointNet++ (shapes, known answers)."""

from __future__ import annotations

import numpy as np
import torch

from mgslam.structure.colours import knn_colours, rasterise
from mgslam.structure.inpaint import inpaint_texture
from mgslam.structure.pointnet import PointNet2Colour, farthest_points, pointnet_colours


def _stripes(h: int, w: int, period: int) -> np.ndarray:
    cols = np.arange(w)
    value = np.where((cols // (period // 2)) % 2 == 0, 0.8, 0.2)
    return np.repeat(np.tile(value, (h, 1))[..., None], 3, axis=2)


def test_knn_colours_of_a_known_field():
    xy = np.array([[0.0, 0.0], [1.0, 0.0]])
    rgb = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    out = knn_colours(xy, rgb, np.array([[0.25, 0.0], [1.0, 0.0]]), k=2)
    np.testing.assert_allclose(out[0], [0.75, 0.0, 0.25])  # weights 1/0.25 and 1/0.75
    np.testing.assert_allclose(out[1], [0.0, 0.0, 1.0], atol=1e-3)


def test_rasterise_averages_per_cell():
    xy = np.array([[0.01, 0.01], [0.02, 0.03], [0.11, 0.01]])
    rgb = np.array([[1.0, 0, 0], [0.0, 0, 0], [0, 1.0, 0]])
    texture, known = rasterise(xy, rgb, np.array([1.0, 3.0, 1.0]), np.zeros(2), 0.1, (2, 3))
    np.testing.assert_allclose(texture[0, 0], [0.25, 0, 0])
    np.testing.assert_allclose(texture[0, 1], [0, 1.0, 0])
    assert known.sum() == 2 and known[0, 0] and known[0, 1]


def test_patch_inpainting_continues_stripes_exactly():
    truth = _stripes(40, 60, period=6)
    known = np.ones((40, 60), bool)
    known[12:28, 20:40] = False
    filled = inpaint_texture(np.where(known[..., None], truth, 0.0), known, 9, np.random.default_rng(0))
    np.testing.assert_array_equal(filled[known], truth[known])
    assert np.abs(filled - truth)[~known].mean() < 0.02
    # The knn baseline blurs the stripes across the hole: much worse.
    rows, cols = np.nonzero(known)
    hr, hc = np.nonzero(~known)
    knn = knn_colours(
        np.column_stack([cols, rows]).astype(float),
        truth[known],
        np.column_stack([hc, hr]).astype(float),
        k=8,
    )
    assert np.abs(knn - truth[~known]).mean() > 0.1


def test_farthest_points_spread_out():
    xy = torch.tensor([[0.0, 0.0], [0.01, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    chosen = farthest_points(xy, 4, torch.Generator().manual_seed(0))
    assert len(set(chosen.tolist())) == 4
    assert not {0, 1} <= set(chosen.tolist())  # the two nearest points are not both picked


def test_pointnet_output_shape_and_range():
    out = PointNet2Colour()(torch.rand(700, 2) * 2 - 1, torch.Generator().manual_seed(0))
    assert out.shape == (700, 3) and (out > 0).all() and (out < 1).all()


def test_pointnet_learns_a_two_colour_split():
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 2, (1200, 2))
    rgb = np.where(xy[:, :1] < 1.0, [0.9, 0.1, 0.1], [0.1, 0.1, 0.9])
    query = np.array([[0.3, 1.0], [1.7, 1.0]])
    out, stats = pointnet_colours(xy, rgb, query, epochs=30, batch=400, budget_s=600.0, seed=0)
    assert stats["steps"] > 0 and stats["final_l1"] < 0.1
    assert out[0, 0] > 0.6 and out[1, 2] > 0.6


def test_pointnet_stops_at_its_time_budget():
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 1, (900, 2))
    _, stats = pointnet_colours(
        xy, np.full((900, 3), 0.5), xy[:5], epochs=25, batch=300, budget_s=1e-9, seed=0
    )
    assert stats["steps"] == 1 and stats["epochs"] == 0
