import math
from dataclasses import replace

import numpy as np
import torch

from mgslam.config.mapping import MappingConfig
from mgslam.mapping.densify import SPLIT_SCALE_DIVISOR, GradientStats, densify, prune, reset_opacity
from mgslam.mapping.gaussian_map import GaussianMap, LearningRates
from mgslam.render import RenderOutput

EXTENT = 2.0


def three_gaussians():
    """A: small, high gradient. B: large (> 1% of the extent), high gradient. C: small, low gradient."""
    gmap = GaussianMap(LearningRates(), scene_extent_m=EXTENT)
    rows = {
        "means": torch.tensor([[0.0, 0, 1], [1, 0, 1], [2, 0, 1]]),
        "log_scales": torch.log(torch.tensor([[0.01, 0.01, 0.01], [0.1, 0.05, 0.02], [0.01, 0.01, 0.01]])),
        "quats_xyzw": torch.tensor([[0.0, 0, 0, 1], [0, 0, math.sin(0.4), math.cos(0.4)], [0, 0, 0, 1]]),
        "opacity_logits": torch.tensor([1.0, 2.0, 3.0]),
        "sh_dc": torch.tensor([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9]]),
        "semantics": torch.eye(3),
    }
    gmap.append(rows, torch.tensor([10, 11, 12]))
    stats = GradientStats(3)
    stats.grad_sum[:] = torch.tensor([3e-3, 3e-3, 1e-5])
    stats.count[:] = 3
    return gmap, stats


def test_clone_small_and_split_large():
    gmap, stats = three_gaussians()
    before = {k: v.detach().clone() for k, v in gmap.parameters().items()}
    cloned, split = densify(gmap, stats, MappingConfig(), torch.Generator().manual_seed(0))
    assert (cloned, split) == (1, 1)
    assert len(gmap) == 5  # A, C, clone of A, two children of B
    assert gmap.anchor_kf.tolist() == [10, 12, 10, 11, 11]
    p = gmap.parameters()
    assert torch.equal(p["means"][[0, 1, 2]], before["means"][[0, 2, 0]])
    for name in ("opacity_logits", "sh_dc", "semantics", "quats_xyzw"):
        assert torch.equal(p[name][3:], before[name][[1, 1]]), name
    shrunk = before["log_scales"][1] - math.log(SPLIT_SCALE_DIVISOR)
    torch.testing.assert_close(p["log_scales"][3:], shrunk.expand(2, 3))
    # Children are drawn from the parent Gaussian: within a few of its (rotated) standard deviations.
    offsets = (p["means"][3:] - before["means"][1]).detach().numpy()
    rot = np.array([[math.cos(0.8), -math.sin(0.8), 0], [math.sin(0.8), math.cos(0.8), 0], [0, 0, 1]])
    local = offsets @ rot  # back into the Gaussian's axes
    assert np.all(np.abs(local) < 4 * np.array([0.1, 0.05, 0.02]))


def test_densify_respects_the_budget():
    gmap, stats = three_gaussians()
    assert densify(gmap, stats, replace(MappingConfig(), max_gaussians=4), torch.Generator()) == (1, 0)
    assert len(gmap) == 4


def test_densify_growth_cap_keeps_the_largest_gradients():
    gmap, stats = three_gaussians()
    stats.grad_sum[1] = 6e-3  # B (to be split: one Gaussian more) above A (to be cloned)
    capped = replace(MappingConfig(), densify_max_growth=0.2)  # ceil(0.2 * 3) = 1 new Gaussian
    assert densify(gmap, stats, capped, torch.Generator().manual_seed(0)) == (0, 1)
    assert len(gmap) == 4 and gmap.anchor_kf.tolist() == [10, 12, 11, 11]
    gmap, stats = three_gaussians()
    wider = replace(MappingConfig(), densify_max_growth=0.5)  # 2 new: both
    assert densify(gmap, stats, wider, torch.Generator().manual_seed(0)) == (1, 1)


def test_prune_spares_young_gaussians_and_removes_huge_ones():
    gmap, _ = three_gaussians()
    cfg = replace(MappingConfig(), prune_opacity=0.8, prune_min_age_iters=5)
    assert prune(gmap, cfg) == 0  # A (opacity 0.73) is young
    gmap.step_count = 5
    assert prune(gmap, cfg) == 1
    assert gmap.anchor_kf.tolist() == [11, 12]
    big = replace(cfg, prune_max_scale_frac=0.04)  # B's largest scale 0.1 > 0.04 * 2
    assert prune(gmap, big) == 1 and gmap.anchor_kf.tolist() == [12]


def test_opacity_reset_and_gradient_stats():
    gmap, _ = three_gaussians()
    gmap.step_count = 7
    reset_opacity(gmap, 0.01)
    torch.testing.assert_close(gmap.opacities(), torch.full((3,), 0.01))
    assert gmap.birth_iter.tolist() == [7, 7, 7]
    stats = GradientStats(3)
    means2d = torch.zeros(3, 2, requires_grad=True)
    (means2d * torch.tensor([[1.0, 0], [0, 2], [3, 4]])).sum().backward()
    out = RenderOutput(color=None, features=None, depth=None, alpha=None, radii_px=torch.tensor([3, 0, 5]),
                       visible=torch.tensor([True, False, True]), n_contrib=None, means2d=means2d)
    stats.accumulate(out, width=100, height=50)
    stats.accumulate(out, width=100, height=50)
    torch.testing.assert_close(stats.mean_grad(), torch.tensor([50.0, 0.0, math.hypot(150, 100)]))
    assert stats.count.tolist() == [2, 0, 2] and stats.max_radius_px.tolist() == [3, 0, 5]
