"""Adaptive density control of 3D Gaussian Splatting: clone, split, prune, opacity reset.

Between two densification steps :class:`GradientStats` accumulates, per Gaussian, the norm of the
screen-space mean gradient (converted to NDC units like 3DGS, so the 3DGS threshold 2e-4 applies)
over the views that saw it. Gaussians whose mean gradient exceeds the threshold are cloned when
small (largest scale <= percent_dense * extent) or split in two (scales / 1.6, new means sampled
from the Gaussian) when large.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from mgslam.config.mapping import MappingConfig
from mgslam.geometry import quat_xyzw_to_matrix
from mgslam.mapping.gaussian_map import PARAM_NAMES, GaussianMap
from mgslam.render import RenderOutput

#: Split children per parent and the factor their scales shrink by (3DGS: 0.8 * N).
SPLIT_CHILDREN = 2
SPLIT_SCALE_DIVISOR = 0.8 * SPLIT_CHILDREN


class GradientStats:
    """Per-Gaussian sums of screen-space gradient norms, view counts and maximal screen radii."""

    def __init__(self, n: int) -> None:
        self.grad_sum = torch.zeros(n)
        self.count = torch.zeros(n)
        self.max_radius_px = torch.zeros(n)

    def accumulate(self, rendered: RenderOutput, width: int, height: int) -> None:
        """Adds one view's ``rendered.means2d.grad`` (after backward) for its visible Gaussians."""
        grad = rendered.means2d.grad
        if grad is None:
            return
        visible = rendered.visible.cpu()
        ndc = grad.detach().cpu() * torch.tensor([0.5 * width, 0.5 * height])
        self.grad_sum += torch.where(visible, ndc.norm(dim=1), torch.zeros(()))
        self.count += visible.to(self.count.dtype)
        self.max_radius_px = torch.maximum(self.max_radius_px, rendered.radii_px.detach().cpu().float())

    def mean_grad(self) -> torch.Tensor:
        return self.grad_sum / self.count.clamp_min(1)


def densify(gmap: GaussianMap, stats: GradientStats, config: MappingConfig,
            generator: torch.Generator) -> tuple[int, int]:
    """Clones small and splits large high-gradient Gaussians; returns ``(n_cloned, n_split)``.

    Children keep their parent's anchor keyframe, colour, opacity and semantic feature; split
    parents are removed. Nothing happens once the map holds ``config.max_gaussians``; with
    ``config.densify_max_growth`` a step adds at most that fraction of the map, the largest mean
    gradients first.
    """
    n = len(gmap)
    if n == 0 or n >= config.max_gaussians or len(stats.count) != n:
        return 0, 0
    mean_grad = stats.mean_grad()
    high = (mean_grad >= config.densify_grad_threshold) & (stats.count > 0)
    max_scale = torch.exp(gmap.log_scales.detach().max(dim=1).values).cpu()
    big = max_scale > config.percent_dense * gmap.scene_extent_m
    budget = config.max_gaussians - n
    if config.densify_max_growth > 0:
        budget = min(budget, math.ceil(config.densify_max_growth * n))
    # a split adds SPLIT_CHILDREN - 1 Gaussians, a clone one: rank every candidate by its gradient
    high = _limit(high, budget, mean_grad, torch.where(big, SPLIT_CHILDREN - 1, 1))
    clone = high & ~big
    split = high & big
    params = {name: p.detach() for name, p in gmap.parameters().items()}
    if bool(clone.any()):
        gmap.append({name: params[name][clone] for name in PARAM_NAMES}, gmap.anchor_kf[clone])
    if bool(split.any()):
        children = _split_rows(params, split, generator)
        anchors = gmap.anchor_kf[:n][split].repeat(SPLIT_CHILDREN)
        gmap.append(children, anchors)
        keep = torch.ones(len(gmap), dtype=torch.bool)
        keep[:n][split] = False
        gmap.keep(keep)
    return int(clone.sum()), int(split.sum())


def _limit(mask: torch.Tensor, budget: int, score: torch.Tensor, cost: torch.Tensor) -> torch.Tensor:
    """``mask`` with only its highest-``score`` true entries kept whose ``cost`` sums to <= ``budget``."""
    chosen = torch.nonzero(mask)[:, 0]
    if int(cost[chosen].sum()) <= budget:
        return mask
    order = chosen[torch.argsort(score[chosen], descending=True, stable=True)]
    fits = torch.cumsum(cost[order], 0) <= budget
    out = torch.zeros_like(mask)
    out[order[fits]] = True
    return out


def _split_rows(params: dict[str, torch.Tensor], split: torch.Tensor,
                generator: torch.Generator) -> dict[str, torch.Tensor]:
    """``SPLIT_CHILDREN`` children per selected row: means sampled from the parent Gaussian."""
    log_scales = params["log_scales"][split]
    stds = torch.exp(log_scales).repeat(SPLIT_CHILDREN, 1)
    rotations = torch.from_numpy(
        quat_xyzw_to_matrix(params["quats_xyzw"][split].double().cpu().numpy()).astype(np.float32)
    ).reshape(-1, 3, 3).repeat(SPLIT_CHILDREN, 1, 1)
    offsets = torch.randn(stds.shape, generator=generator) * stds
    children = {name: params[name][split].repeat(SPLIT_CHILDREN, *([1] * (params[name].ndim - 1)))
                for name in PARAM_NAMES}
    children["means"] = children["means"] + torch.einsum("nij,nj->ni", rotations, offsets)
    children["log_scales"] = (log_scales - math.log(SPLIT_SCALE_DIVISOR)).repeat(SPLIT_CHILDREN, 1)
    return children


def prune(gmap: GaussianMap, config: MappingConfig, stats: GradientStats | None = None,
          opacity_threshold: float | None = None) -> int:
    """Removes transparent, oversized and (optionally) screen-huge Gaussians; returns how many.

    Opacity pruning (below ``opacity_threshold``, default ``config.prune_opacity``) only applies to
    Gaussians at least ``config.prune_min_age_iters`` optimiser steps past insertion or their last
    opacity reset. Gaussians larger than ``prune_max_scale_frac * extent`` always go; with
    ``stats`` and ``prune_max_screen_px > 0`` so do those seen with a larger screen radius.
    """
    if len(gmap) == 0:
        return 0
    threshold = config.prune_opacity if opacity_threshold is None else opacity_threshold
    opacity = gmap.opacities().detach().cpu()
    mature = (gmap.step_count - gmap.birth_iter.cpu()) >= config.prune_min_age_iters
    remove = mature & (opacity < threshold)
    max_scale = torch.exp(gmap.log_scales.detach().max(dim=1).values).cpu()
    remove |= max_scale > config.prune_max_scale_frac * gmap.scene_extent_m
    if stats is not None and config.prune_max_screen_px > 0 and len(stats.count) == len(gmap):
        remove |= stats.max_radius_px > config.prune_max_screen_px
    count = int(remove.sum())
    if count:
        gmap.keep(~remove)
    return count


def reset_opacity(gmap: GaussianMap, value: float) -> None:
    """Clamps every opacity to at most ``value`` (3DGS reset) and restarts the pruning age."""
    if len(gmap) == 0:
        return
    cap = math.log(value / (1.0 - value))
    logits = gmap.opacity_logits.detach()
    everyone = torch.ones(len(gmap), dtype=torch.bool)
    gmap.set_rows("opacity_logits", everyone, torch.minimum(logits, torch.tensor(cap)))
    gmap.birth_iter = torch.full_like(gmap.birth_iter, gmap.step_count)
