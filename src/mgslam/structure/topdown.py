"""Orthographic top-down (or bottom-up) pictures of a map, for the report's before/after figures.

Each Gaussian of opacity >= 0.3 between two heights is splatted into the pixel under its centre;
per pixel the one nearest the viewer wins (highest when looking down at the floor, lowest when
looking up at the ceiling). Empty pixels stay black: the holes completion should fill.
"""

from __future__ import annotations

import numpy as np

from mgslam.io.ply_gaussians import GaussianArrays, sh_dc_to_rgb


def orthographic_view(
    gaussians: GaussianArrays,
    R_world_from_manhattan: np.ndarray,
    lo_m: np.ndarray,
    hi_m: np.ndarray,
    *,
    pixel_m: float = 0.02,
    looking_down: bool = True,
) -> np.ndarray:
    """H×W×3 uint8 picture of the box ``lo_m .. hi_m`` (Manhattan x, y, z; rows = −y, so north is up).

    ``looking_down``: the floor as seen from above (else the ceiling from below).
    """
    lo, hi = np.asarray(lo_m, float), np.asarray(hi_m, float)
    opacity = 1 / (1 + np.exp(-gaussians.opacity_logits.astype(np.float64)))
    points = gaussians.means.astype(np.float64) @ np.asarray(R_world_from_manhattan)
    keep = (opacity >= 0.3) & np.all((points >= lo) & (points <= hi), axis=1)
    points, rgb = points[keep], np.clip(sh_dc_to_rgb(gaussians.sh_dc[keep]), 0, 1)
    w, h = np.maximum(np.ceil((hi[:2] - lo[:2]) / pixel_m).astype(int), 1)
    cols = np.clip(((points[:, 0] - lo[0]) / pixel_m).astype(int), 0, w - 1)
    rows = np.clip(((hi[1] - points[:, 1]) / pixel_m).astype(int), 0, h - 1)
    order = np.argsort(points[:, 2] if looking_down else -points[:, 2])  # the winner is written last
    image = np.zeros((h, w, 3))
    image[rows[order], cols[order]] = rgb[order]
    return (image * 255 + 0.5).astype(np.uint8)
