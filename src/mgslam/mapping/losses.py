"""The mapping loss of paper §III-B: L1 colour + lambda_D L1 depth + lambda_S L1 semantic per pixel,
with pixels on fused line segments weighted by ``1 + lambda_l`` (the line photometric loss).

``L = sum_pix L_pix + lambda_l sum_{pix on lines} L_pix``, divided by the pixel count so its scale
does not depend on the resolution (3DGS averages its L1 the same way).

Depth term: the paper compares the alpha-blended depth ``D = sum_i w_i z_i`` with the observation.
Where alpha < 1 that blend is short of the surface by ``(1 - alpha) z``, so the loss pushes every
Gaussian outwards (a centimetre-level bias at alpha 0.99 and 3 m). By default
(``depth_loss_alpha_weighted``) the blend is compared with ``alpha * D_obs`` instead:
``|sum_i w_i (z_i - D_obs)|``, the alpha-weighted error of the expected depth, which is unbiased.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch

from mgslam.config.mapping import MappingConfig
from mgslam.render import RenderOutput


@dataclass
class KeyframeTargets:
    """What a keyframe's rendering is compared with (mapping resolution, H×W).

    Attributes:
        rgb: H×W×3 float32 in [0, 1].
        depth_m: H×W float32 metres, 0 = invalid (no depth term there).
        semantic_code: H×W×F float32 class codes, or ``None`` (no semantic term).
        pixel_weight: H×W float32, ``1 + lambda_l`` on line pixels and 1 elsewhere, or ``None`` (all 1).
    """

    rgb: torch.Tensor
    depth_m: torch.Tensor
    semantic_code: torch.Tensor | None = None
    pixel_weight: torch.Tensor | None = None


def line_mask(segments_px: np.ndarray | None, height: int, width: int, thickness_px: int) -> np.ndarray:
    """H×W bool mask of line segments drawn with ``cv2.line`` (anti-aliasing off).

    Args:
        segments_px: N×4 endpoints ``(x0, y0, x1, y1)`` in pixels of this image, or ``None``.
        thickness_px: line thickness in pixels.
    """
    mask = np.zeros((height, width), np.uint8)
    if segments_px is None or len(segments_px) == 0:
        return mask.astype(bool)
    segments = np.asarray(segments_px, dtype=np.float64).reshape(-1, 4)
    finite = np.all(np.isfinite(segments), axis=1)
    for x0, y0, x1, y1 in np.rint(segments[finite]).astype(np.int64):
        cv2.line(mask, (int(x0), int(y0)), (int(x1), int(y1)), 1, thickness=int(thickness_px),
                 lineType=cv2.LINE_8)
    return mask.astype(bool)


def mapping_loss(
    rendered: RenderOutput, target: KeyframeTargets, config: MappingConfig
) -> tuple[torch.Tensor, dict[str, float]]:
    """The scalar mapping loss of one view and its parts (colour, depth, semantic L1 means).

    The colour and semantic L1 are averaged over their channels, so every per-pixel term is a
    mean absolute error in its own unit (colour in [0, 1], depth in metres).
    """
    h, w = target.depth_m.shape
    per_pixel = (rendered.color - target.rgb).abs().mean(dim=-1)
    parts = {"color_l1": float(per_pixel.detach().mean())}
    valid = target.depth_m > 0
    if config.lambda_depth > 0:
        zero = torch.zeros_like(target.depth_m)
        observed = target.depth_m * rendered.alpha if config.depth_loss_alpha_weighted else target.depth_m
        depth_err = torch.where(valid, (rendered.depth - observed).abs(), zero)
        per_pixel = per_pixel + config.lambda_depth * depth_err
        parts["depth_l1_m"] = float(depth_err.detach().sum() / valid.sum().clamp_min(1))
    if config.lambda_semantic > 0 and target.semantic_code is not None and rendered.features is not None:
        width = target.semantic_code.shape[-1]
        sem_err = (rendered.features[..., :width] - target.semantic_code).abs().mean(-1)
        per_pixel = per_pixel + config.lambda_semantic * sem_err
        parts["semantic_l1"] = float(sem_err.detach().mean())
    if target.pixel_weight is not None:
        per_pixel = per_pixel * target.pixel_weight
    loss = per_pixel.sum() / (h * w)
    parts["loss"] = float(loss.detach())
    return loss, parts


def psnr(rendered_rgb: torch.Tensor, target_rgb: torch.Tensor) -> float:
    """PSNR in dB of two images in [0, 1] (the rendered one clamped to [0, 1])."""
    mse = float(((rendered_rgb.detach().clamp(0, 1) - target_rgb) ** 2).mean())
    return float("inf") if mse == 0 else -10.0 * float(np.log10(mse))
