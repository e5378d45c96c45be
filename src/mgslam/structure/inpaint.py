"""Exemplar-based inpainting of a surface's orthographic texture (Criminisi et al. 2004, simplified).

The unknown cells are filled patch by patch, most confident front cell first (confidence = share
of known cells around it, inherited by filled cells). Each target patch is matched to the fully
known source patch with the least squared difference over its known cells; the source's cells
then fill the target's unknown ones. Source patches are all fully known windows (a random subset
of ``max_sources`` when there are more). Without any fully known window, every unknown cell takes
the colour of its nearest known cell.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def _nearest_fill(texture: np.ndarray, known: np.ndarray) -> np.ndarray:
    _, (rows, cols) = ndimage.distance_transform_edt(~known, return_indices=True)
    return texture[rows, cols]


def inpaint_texture(
    texture: np.ndarray, known: np.ndarray, patch_px: int, rng: np.random.Generator, max_sources: int = 4000
) -> np.ndarray:
    """H×W×3 ``texture`` with its unknown cells (``~known``) filled; known cells are unchanged.

    Args:
        texture: H×W×3 float colours (values of unknown cells are ignored).
        known: H×W bool.
        patch_px: odd patch side (cells).
        rng: draws the source subset.
        max_sources: most source patches searched.
    """
    if known.all() or not known.any():
        return texture.copy()
    half = patch_px // 2
    tex = np.pad(texture.astype(np.float64), ((half, half), (half, half), (0, 0)))
    ok = np.pad(known, half)
    inside = np.pad(np.ones_like(known), half)
    full = ndimage.minimum_filter(ok.astype(np.uint8), size=patch_px, mode="constant") > 0
    full &= ndimage.minimum_filter(inside.astype(np.uint8), size=patch_px, mode="constant") > 0
    src_r, src_c = np.nonzero(full)
    if len(src_r) == 0:
        return _nearest_fill(texture, known)
    if len(src_r) > max_sources:
        pick = rng.choice(len(src_r), max_sources, replace=False)
        src_r, src_c = src_r[pick], src_c[pick]
    offsets = np.arange(-half, half + 1)
    win_r = src_r[:, None, None] + offsets[None, :, None]
    win_c = src_c[:, None, None] + offsets[None, None, :]
    sources = tex[win_r, win_c].reshape(len(src_r), -1)  # S × (p·p·3)
    sources_sq = sources**2
    confidence = ok.astype(np.float64)
    todo = inside & ~ok
    while todo.any():
        front = todo & ndimage.binary_dilation(ok, structure=np.ones((3, 3), bool))
        score = ndimage.uniform_filter(confidence, size=patch_px, mode="constant")
        fr, fc = np.nonzero(front)
        best = int(np.argmax(score[fr, fc]))
        r, c = fr[best], fc[best]
        window = np.s_[r - half : r + half + 1, c - half : c + half + 1]
        mask = np.repeat(ok[window].reshape(-1), 3).astype(np.float64)
        target = tex[window].reshape(-1)
        ssd = sources_sq @ mask - 2.0 * sources @ (mask * target)
        chosen = sources[int(np.argmin(ssd))].reshape(patch_px, patch_px, 3)
        fill = todo[window]
        tex[window][fill] = chosen[fill]
        confidence[window][fill] = score[r, c]
        ok[window] |= fill
        todo[window] &= ~fill
    return tex[half:-half, half:-half]
