"""LBD line descriptors (Zhang & Koch 2013): native op and its numpy twin.

The line support region of a segment is ``m = 9`` bands of ``w`` rows (1 px apart) parallel to
the segment, each row sampled every 1 px along the segment with bilinear interpolation. At every
sample the intensity gradient is taken by central differences across (d_perp) and along (d_line)
the segment; per row, the sums of its positive and negative parts give a 4-vector. The rows are
weighted by a global Gaussian across the region (sigma_g = (m w - 1) / 2) and, for band j, a local
Gaussian around the band's centre row (sigma_l = w); band j's descriptor is the mean and standard
deviation of those weighted 4-vectors over the rows of bands j-1, j, j+1 (8 floats, 72 in all).
The 36 means and the 36 standard deviations are each normalised to unit norm, clamped at 0.4 and
renormalised.

Endpoint order does not matter: the segment is first put in a geometric canonical order, then
the frame (d_perp, d_line) is flipped when the weighted mean gradient across the line is negative,
so the descriptor follows the segment's contrast polarity (and survives image rotations).

The 256-bit descriptor compares the float components of 32 band pairs (:data:`BAND_PAIRS`):
byte p, bit q (LSB first) is ``f[8 i + q] > f[8 j + q]`` for ``(i, j) = BAND_PAIRS[p]``: the 30
pairs at most 5 bands apart, then (0, 6) and (2, 8).

A segment is invalid (zero descriptor) when it is shorter than 2 px or longer than twice the image
diagonal, fewer than ``min_inside``
of its region's gradient samples lie inside the image (samples outside contribute nothing), or it
has no gradient at all.
"""

from __future__ import annotations

import numpy as np

from mgslam.ops.native import core

N_BANDS = 9
N_FLOATS = 8 * N_BANDS
N_BYTES = 32
CLAMP = 0.4
MIN_LENGTH_PX = 2.0
BAND_PAIRS: tuple[tuple[int, int], ...] = tuple(
    [(i, i + d) for d in range(1, 6) for i in range(N_BANDS - d)] + [(0, 6), (2, 8)]
)


def _check(image: np.ndarray, segments_px: np.ndarray, band_width: int) -> tuple[np.ndarray, np.ndarray]:
    image = np.asarray(image)
    if image.ndim != 2 or image.dtype != np.uint8:
        raise ValueError(f"lbd: image must be H×W uint8, got {image.dtype} of shape {image.shape}")
    segs = np.ascontiguousarray(np.asarray(segments_px, np.float32).reshape(-1, 4))
    if band_width < 1:
        raise ValueError(f"lbd: band_width must be >= 1, got {band_width}")
    return np.ascontiguousarray(image), segs


def lbd_describe(
    image: np.ndarray,
    segments_px: np.ndarray,
    *,
    band_width: int = 7,
    min_inside: float = 0.5,
    n_threads: int = 1,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LBD descriptors of K segments on one image (native core, GIL released).

    Args:
        image: H×W uint8 grey image (one pyramid level).
        segments_px: K×4 (x0, y0, x1, y1) in ``image`` pixels, pixel centres at integers.
        band_width: w, rows per band.
        min_inside: fraction of the support region's gradient samples that must lie in the image.
        n_threads: OpenMP threads over the segments (1: the calling thread only).

    Returns:
        ``(descriptors K×32 uint8, valid K bool, floats K×72 float32)``: the binary descriptor,
        which segments were described (the others have zero descriptors), and the normalised float
        descriptor (per band: 4 means then 4 standard deviations).
    """
    image, segs = _check(image, segments_px, band_width)
    k = segs.shape[0]
    floats = np.empty((k, N_FLOATS), np.float32)
    bits = np.empty((k, N_BYTES), np.uint8)
    valid = np.empty(k, bool)
    if k:
        core().lbd_describe(image, segs, band_width, float(min_inside), int(n_threads), floats, bits, valid)
    return bits, valid, floats


def _bilinear_or_nan(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    h, w = img.shape
    inside = (x >= 0) & (y >= 0) & (x <= w - 1) & (y <= h - 1)
    x = np.where(inside, x, 0).astype(np.float32)
    y = np.where(inside, y, 0).astype(np.float32)
    x0 = np.minimum(x.astype(np.int64), w - 2)
    y0 = np.minimum(y.astype(np.int64), h - 2)
    fx, fy = x - x0, y - y0
    a, b = img[y0, x0], img[y0, x0 + 1]
    c, d = img[y0 + 1, x0], img[y0 + 1, x0 + 1]
    top = a + fx * (b - a)
    bottom = c + fx * (d - c)
    return np.where(inside, top + fy * (bottom - top), np.nan)


def _row_sums(img: np.ndarray, seg: np.ndarray, rows: int, min_inside: float) -> np.ndarray | None:
    """rows×4 (sum of positive / negative gradient across, along), or None when invalid."""
    x0, y0, x1, y1 = (np.float32(v) for v in seg)
    if not np.all(np.isfinite(seg)):
        return None
    if x0 > x1 or (x0 == x1 and y0 > y1):
        x0, y0, x1, y1 = x1, y1, x0, y0
    length = np.hypot(x1 - x0, y1 - y0)
    if not MIN_LENGTH_PX <= length <= 2 * np.hypot(np.float32(img.shape[1]), np.float32(img.shape[0])):
        return None
    ux, uy = (x1 - x0) / length, (y1 - y0) / length
    nx, ny = -uy, ux
    cx, cy = np.float32(0.5) * (x0 + x1), np.float32(0.5) * (y0 + y1)
    cols = int(length) + 1
    s = np.float32(-0.5 * (cols - 1)) + np.arange(-1, cols + 1, dtype=np.float32)
    t = np.float32(-0.5 * (rows - 1)) + np.arange(-1, rows + 1, dtype=np.float32)
    x = (cx + t * nx)[:, None] + s[None, :] * ux
    y = (cy + t * ny)[:, None] + s[None, :] * uy
    grid = _bilinear_or_nan(img, x, y)
    across = 0.5 * (grid[2:, 1:-1] - grid[:-2, 1:-1])
    along = 0.5 * (grid[1:-1, 2:] - grid[1:-1, :-2])
    ok = np.isfinite(across) & np.isfinite(along)
    if ok.sum() < min_inside * rows * cols:
        return None
    across = np.where(ok, across, 0).astype(np.float64)
    along = np.where(ok, along, 0).astype(np.float64)
    return np.stack(
        [
            np.maximum(across, 0).sum(1),
            np.maximum(-across, 0).sum(1),
            np.maximum(along, 0).sum(1),
            np.maximum(-along, 0).sum(1),
        ],
        axis=1,
    )


def _normalise(half: np.ndarray) -> np.ndarray | None:
    norm = np.linalg.norm(half)
    if not norm > 0:
        return None
    half = np.minimum(half / norm, CLAMP)
    return half / np.linalg.norm(half)


def lbd_describe_reference(
    image: np.ndarray, segments_px: np.ndarray, *, band_width: int = 7, min_inside: float = 0.5
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pure-numpy twin of :func:`lbd_describe` (tests only; one segment at a time)."""
    image, segs = _check(image, segments_px, band_width)
    k = segs.shape[0]
    floats = np.zeros((k, N_FLOATS), np.float32)
    bits = np.zeros((k, N_BYTES), np.uint8)
    valid = np.zeros(k, bool)
    if min(image.shape) < 2:
        return bits, valid, floats
    img = image.astype(np.float32)
    rows = N_BANDS * band_width
    r = np.arange(rows, dtype=np.float64)
    global_w = np.exp(-((r - 0.5 * (rows - 1)) ** 2) / (2 * (0.5 * (rows - 1)) ** 2))
    pairs = np.array(BAND_PAIRS)
    for i in range(k):
        sums = _row_sums(img, segs[i], rows, min_inside)
        if sums is None:
            continue
        if np.sum(global_w * (sums[:, 0] - sums[:, 1])) < 0:  # orient: flip both axes
            sums = sums[::-1][:, [1, 0, 3, 2]]
        desc = np.zeros((N_BANDS, 8))
        for j in range(N_BANDS):
            lo, hi = max(0, (j - 1) * band_width), min(rows, (j + 2) * band_width)
            centre = j * band_width + 0.5 * (band_width - 1)
            local_w = np.exp(-((r[lo:hi] - centre) ** 2) / (2.0 * band_width**2))
            v = (global_w[lo:hi] * local_w)[:, None] * sums[lo:hi]
            desc[j, :4] = v.mean(0)
            desc[j, 4:] = v.std(0)
        means, stds = _normalise(desc[:, :4]), _normalise(desc[:, 4:])
        if means is None or stds is None:
            continue
        f = np.concatenate([means, stds], axis=1)
        floats[i] = f.reshape(-1)
        bits[i] = np.packbits(f[pairs[:, 0]] > f[pairs[:, 1]], axis=1, bitorder="little")[:, 0]
        valid[i] = True
    return bits, valid, floats
