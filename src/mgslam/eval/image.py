"""Rendering metrics on numpy images: PSNR, SSIM (3DGS Gaussian window), depth L1, LPIPS.

Colour images are H×W×3 (or H×W): uint8 (scaled to 0..1 here) or float in 0..1. Depth maps are
H×W float metres with 0 (or non-finite) = invalid. A ``mask`` is an H×W bool array of the pixels
to score (all pixels when ``None``).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mgslam.errors import EvaluationError
from mgslam.eval.lpips import lpips_distance
from mgslam.eval.protocol import SSIM_SIGMA_PX, SSIM_WINDOW_SIZE, rendering_protocol_line

#: SSIM stabilisers for a data range of 1 (as 3DGS): (0.01)^2 and (0.03)^2.
_SSIM_C1 = 0.01**2
_SSIM_C2 = 0.03**2
#: What a report prints for LPIPS when its weights are not installed.
LPIPS_NOT_AVAILABLE = "n/a: weights not installed"


def _as_unit_float(name: str, image: np.ndarray) -> np.ndarray:
    array = np.asarray(image)
    if array.dtype == np.uint8:
        return array.astype(np.float64) / 255.0
    if not np.issubdtype(array.dtype, np.floating):
        raise EvaluationError(f"{name} image must be uint8 or float in 0..1, got {array.dtype}")
    array = array.astype(np.float64)
    if not np.all(np.isfinite(array)):
        raise EvaluationError(f"{name} image contains NaN or infinite values")
    return array


def _pair(rendered: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = _as_unit_float("rendered", rendered)
    b = _as_unit_float("reference", reference)
    if a.shape != b.shape or a.ndim not in (2, 3):
        raise EvaluationError(f"images must be H×W or H×W×C of equal shape, got {a.shape} and {b.shape}")
    if a.ndim == 2:
        a, b = a[..., None], b[..., None]
    return a, b


def _valid_mask(mask: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray:
    if mask is None:
        return np.ones(shape, dtype=bool)
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != shape:
        raise EvaluationError(f"mask must be H×W = {shape}, got {mask.shape}")
    if not mask.any():
        raise EvaluationError("mask selects no pixel")
    return mask


def psnr(rendered: np.ndarray, reference: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Peak signal-to-noise ratio in dB, ``10 log10(1 / MSE)``, MSE over the valid pixels and all
    channels (images in 0..1). ``inf`` for identical images."""
    a, b = _pair(rendered, reference)
    valid = _valid_mask(mask, a.shape[:2])
    mse = float(np.mean((a[valid] - b[valid]) ** 2))
    return float("inf") if mse == 0.0 else float(-10.0 * np.log10(mse))


def _gaussian_window_1d() -> np.ndarray:
    offsets = np.arange(SSIM_WINDOW_SIZE) - SSIM_WINDOW_SIZE // 2
    weights = np.exp(-(offsets**2) / (2.0 * SSIM_SIGMA_PX**2))
    return weights / weights.sum()


def ssim_map(rendered: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per-pixel SSIM (H×W×C) with the 3DGS window: Gaussian 11×11, sigma 1.5, zero padding at the
    border ("same" convolution), C1 = 0.01², C2 = 0.03² for images in 0..1."""
    a, b = _pair(rendered, reference)
    window = _gaussian_window_1d()

    def blur(x: np.ndarray) -> np.ndarray:
        out = cv2.sepFilter2D(x, cv2.CV_64F, window, window, borderType=cv2.BORDER_CONSTANT)
        return out.reshape(x.shape)

    mean_a, mean_b = blur(a), blur(b)
    var_a = blur(a * a) - mean_a**2
    var_b = blur(b * b) - mean_b**2
    cov = blur(a * b) - mean_a * mean_b
    numerator = (2 * mean_a * mean_b + _SSIM_C1) * (2 * cov + _SSIM_C2)
    denominator = (mean_a**2 + mean_b**2 + _SSIM_C1) * (var_a + var_b + _SSIM_C2)
    return numerator / denominator


def ssim(rendered: np.ndarray, reference: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Mean SSIM over the valid pixels and channels (see :func:`ssim_map`; the windows still see
    the pixels around a valid one)."""
    values = ssim_map(rendered, reference)
    valid = _valid_mask(mask, values.shape[:2])
    return float(np.mean(values[valid]))


def depth_l1_cm(
    rendered_depth_m: np.ndarray, reference_depth_m: np.ndarray, mask: np.ndarray | None = None
) -> float:
    """Mean absolute depth difference in centimetres over pixels valid (> 0, finite) in both maps
    (and in ``mask``).

    Raises:
        EvaluationError: shapes differ, or no pixel is valid in both.
    """
    a = np.asarray(rendered_depth_m, dtype=np.float64)
    b = np.asarray(reference_depth_m, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2:
        raise EvaluationError(f"depth maps must be H×W of equal shape, got {a.shape} and {b.shape}")
    valid = np.isfinite(a) & np.isfinite(b) & (a > 0) & (b > 0)
    if mask is not None:
        valid &= _valid_mask(mask, a.shape)
    if not valid.any():
        raise EvaluationError("depth L1: no pixel has a valid depth in both maps")
    return float(np.mean(np.abs(a[valid] - b[valid])) * 100.0)


@dataclass(frozen=True)
class ImageMetrics:
    """Metrics of one rendered view. ``lpips`` is None when its weights are not installed;
    ``depth_l1_cm`` (against the captured depth) and ``true_depth_l1_cm`` (against the true
    surface, data sets with a scene mesh) are None when that depth was not compared."""

    psnr_db: float
    ssim: float
    depth_l1_cm: float | None = None
    lpips: float | None = None
    true_depth_l1_cm: float | None = None


def evaluate_view(
    rendered_rgb: np.ndarray,
    reference_rgb: np.ndarray,
    *,
    mask: np.ndarray | None = None,
    rendered_depth_m: np.ndarray | None = None,
    reference_depth_m: np.ndarray | None = None,
    true_depth_m: np.ndarray | None = None,
    lpips_weights_dir: str | Path | None = None,
) -> ImageMetrics:
    """PSNR, SSIM (on ``mask``), depth L1 (when both depths are given; against ``true_depth_m`` too,
    on the same pixels, when it is given) and LPIPS (when its weights are found locally; full image)
    of one view."""
    depth = true_depth = None
    if rendered_depth_m is not None and reference_depth_m is not None:
        depth = depth_l1_cm(rendered_depth_m, reference_depth_m, mask)
        if true_depth_m is not None:
            captured = np.asarray(reference_depth_m) > 0
            true_depth = depth_l1_cm(
                rendered_depth_m, true_depth_m, captured if mask is None else captured & mask
            )
    return ImageMetrics(
        psnr_db=psnr(rendered_rgb, reference_rgb, mask),
        ssim=ssim(rendered_rgb, reference_rgb, mask),
        depth_l1_cm=depth,
        lpips=lpips_distance(rendered_rgb, reference_rgb, weights_dir=lpips_weights_dir),
        true_depth_l1_cm=true_depth,
    )


def _mean_or_none(values: list[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return float(np.mean(present)) if present else None


def _optional(value: float | None, width: int) -> str:
    return f"{value:{width}.3f}" if value is not None else f"{'-':>{width}s}"


def format_rendering_table(groups: dict[str, Iterable[ImageMetrics]]) -> str:
    """Mean PSNR / SSIM / LPIPS / depth L1 per group of views (e.g. "training views",
    "non-keyframes"; a "true depth L1" column when any view has one), then the protocol line."""
    groups = {name: list(metrics) for name, metrics in groups.items()}
    with_truth = any(m.true_depth_l1_cm is not None for metrics in groups.values() for m in metrics)
    lines = [
        f"{'views':24s}{'n':>6s}{'PSNR [dB]':>12s}{'SSIM':>9s}{'LPIPS':>12s}{'depth L1 [cm]':>15s}"
        + (f"{'true depth L1 [cm]':>20s}" if with_truth else "")
    ]
    lpips_missing = False
    for name, metrics in groups.items():
        if not metrics:
            continue
        psnr_db = float(np.mean([m.psnr_db for m in metrics]))
        ssim_mean = float(np.mean([m.ssim for m in metrics]))
        lpips_mean = _mean_or_none([m.lpips for m in metrics])
        depth = _mean_or_none([m.depth_l1_cm for m in metrics])
        lpips_missing |= lpips_mean is None
        lines.append(
            f"{name:24s}{len(metrics):6d}{psnr_db:12.3f}{ssim_mean:9.4f}"
            + (f"{lpips_mean:12.4f}" if lpips_mean is not None else f"{'n/a':>12s}")
            + _optional(depth, 15)
            + (_optional(_mean_or_none([m.true_depth_l1_cm for m in metrics]), 20) if with_truth else "")
        )
    if lpips_missing:
        lines.append(f"LPIPS: {LPIPS_NOT_AVAILABLE}")
    lines.append(rendering_protocol_line())
    return "\n".join(lines)
