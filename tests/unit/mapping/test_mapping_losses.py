from dataclasses import replace

import numpy as np
import pytest
import torch

from mgslam.config.mapping import MappingConfig
from mgslam.mapping.losses import KeyframeTargets, line_mask, mapping_loss, psnr
from mgslam.mapping.semantics import decode_semantics, encode_semantics
from mgslam.render import RenderOutput
from mgslam.types import SEMANTIC_CLASSES


def fake_render(color, depth, features=None):
    h, w = depth.shape
    return RenderOutput(color=color, features=features, depth=depth, alpha=torch.ones(h, w),
                        radii_px=torch.zeros(0, dtype=torch.int32), visible=torch.zeros(0, dtype=torch.bool),
                        n_contrib=torch.zeros(h, w, dtype=torch.int32), means2d=torch.zeros(0, 2))


def test_loss_is_the_papers_weighted_l1():
    g = torch.Generator().manual_seed(0)
    h, w = 6, 8
    color, target_rgb = torch.rand(h, w, 3, generator=g), torch.rand(h, w, 3, generator=g)
    depth, target_depth = torch.rand(h, w, generator=g) + 1, torch.rand(h, w, generator=g) + 1
    target_depth[0, :3] = 0  # invalid: no depth term
    feat, code = torch.rand(h, w, 3, generator=g), torch.rand(h, w, 3, generator=g)
    lines = np.zeros((h, w), bool)
    lines[2, :] = True
    cfg = MappingConfig()
    weight = torch.from_numpy(1 + cfg.lambda_line * lines.astype(np.float32))
    target = KeyframeTargets(target_rgb, target_depth, code, weight)
    loss, parts = mapping_loss(fake_render(color, depth, feat), target, cfg)
    valid = (target_depth > 0).float()
    per_pixel = ((color - target_rgb).abs().mean(-1) + 0.1 * valid * (depth - target_depth).abs()
                 + 0.1 * (feat - code).abs().mean(-1))
    expected = (per_pixel.sum() + 0.25 * per_pixel[2].sum()) / (h * w)
    torch.testing.assert_close(loss, expected)
    expected_depth = float(((depth - target_depth).abs() * valid).sum() / valid.sum())
    assert parts["depth_l1_m"] == pytest.approx(expected_depth)
    # Without labels or lines the terms drop out.
    loss_plain, parts_plain = mapping_loss(fake_render(color, depth, feat),
                                           KeyframeTargets(target_rgb, target_depth),
                                           replace(cfg, lambda_depth=0.0))
    torch.testing.assert_close(loss_plain, (color - target_rgb).abs().mean())
    assert set(parts_plain) == {"color_l1", "loss"}


def test_line_mask_draws_thick_segments():
    mask = line_mask(np.array([[2.0, 5.0, 17.0, 5.0], [np.nan, 0, 1, 1]]), 12, 20, thickness_px=2)
    v, u = np.mgrid[0:12, 0:20]
    distance = np.hypot(np.clip(u, 2, 17) - u, v - 5.0)  # to the segment from (2, 5) to (17, 5)
    assert mask[distance <= 1].all()
    assert not mask[distance > 1.5].any()
    assert not line_mask(None, 4, 4, 3).any()


def test_semantic_codes_round_trip():
    ids = np.array(sorted(SEMANTIC_CLASSES.values()), dtype=np.uint8)
    codes = encode_semantics(ids)
    assert codes.shape == (len(ids), 3) and len({tuple(c) for c in codes}) == len(ids)
    np.testing.assert_array_equal(decode_semantics(codes + 0.2), ids)
    assert decode_semantics(encode_semantics(np.array([200], np.uint8)))[0] == SEMANTIC_CLASSES["unknown"]


def test_psnr():
    a = torch.zeros(4, 4, 3)
    assert psnr(a + 0.1, a) == pytest.approx(20.0)
