"""Line segment fusion (the algorithm of :mod:`mgslam.features.fusion`): native op and its numpy twin.

Two segments merge when their directions differ by less than ``max_angle_deg``, their nearest
endpoints are closer than ``max_gap_px``, their projections on the first one's direction overlap
by at most ``max_overlap_px``, and every endpoint of each lies within ``max_perp_px`` of the
other's line. Candidate pairs have an endpoint of one within ``max_gap_px + max_perp_px`` of an
endpoint of the other (a merged segment inherits its pieces' candidates). Each round merges the
passing pairs greedily, smallest gap first, each segment at most once, and refits every merged
pair (:func:`refit`); the next round re-tests only pairs touching a segment that just changed.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from mgslam.ops.native import core


def _check(segments_px: np.ndarray) -> np.ndarray:
    segs = np.asarray(segments_px, np.float32)
    if segs.size % 4:
        raise ValueError(f"fusion: segments must be K×4, got shape {segs.shape}")
    return np.ascontiguousarray(segs.reshape(-1, 4))


def fuse_segments(
    segments_px: np.ndarray,
    *,
    max_angle_deg: float,
    max_gap_px: float,
    max_perp_px: float,
    max_overlap_px: float,
    max_rounds: int,
) -> np.ndarray:
    """Fuses K×4 segments (x0, y0, x1, y1; one image's pixels) → K'×4 float32, K' <= K (native core).

    The surviving segments keep their input order; a merged one takes the slot of its lower index.
    """
    segs = _check(segments_px)
    out = np.empty_like(segs)
    k = core().fuse_segments(
        segs,
        float(np.cos(np.radians(max_angle_deg))),
        float(max_gap_px),
        float(max_perp_px),
        float(max_overlap_px),
        int(max_rounds),
        out,
    )
    return out[:k]


def _geometry(segs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = segs[:, 2:4] - segs[:, 0:2]
    length = np.hypot(d[:, 0], d[:, 1])
    u = d / np.maximum(length, 1e-12)[:, None]
    return u, length


def _candidate_pairs(segs: np.ndarray, radius_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) of segments with an endpoint of one within ``radius_px`` of the other's."""
    n = segs.shape[0]
    pairs = cKDTree(segs.reshape(2 * n, 2)).query_pairs(radius_px, output_type="ndarray")
    si, sj = pairs[:, 0] // 2, pairs[:, 1] // 2
    keep = si != sj
    lo, hi = np.minimum(si[keep], sj[keep]), np.maximum(si[keep], sj[keep])
    code = np.unique(lo * n + hi)
    return code // n, code % n


def merge_mask(
    segs: np.ndarray,
    ia: np.ndarray,
    ib: np.ndarray,
    max_angle_deg: float,
    max_gap_px: float,
    max_perp_px: float,
    max_overlap_px: float,
) -> tuple[np.ndarray, np.ndarray]:
    """For candidate pairs (ia, ib), whether they satisfy the fusion criteria, and their gap (px).

    The direction test runs first; the other criteria only on the (few) parallel pairs. Pairs
    failing the direction test get a gap of +inf.
    """
    u, length = _geometry(segs)
    ok = np.abs((u[ia] * u[ib]).sum(axis=1)) >= np.cos(np.radians(max_angle_deg))
    ok &= (length[ia] > 0) & (length[ib] > 0)
    gap = np.full(ia.shape[0], np.inf)
    par = np.flatnonzero(ok)
    a, b = segs[ia[par]], segs[ib[par]]
    ua, ub = u[ia[par]], u[ib[par]]
    ends_a = a.reshape(-1, 2, 2)
    ends_b = b.reshape(-1, 2, 2)
    d = ends_a[:, :, None, :] - ends_b[:, None, :, :]
    gap_par = np.sqrt((d * d).sum(axis=3).reshape(-1, 4).min(axis=1))
    good = gap_par < max_gap_px
    # Overlap along a's direction.
    sa = (ends_a * ua[:, None, :]).sum(axis=2)
    sb = (ends_b * ua[:, None, :]).sum(axis=2)
    overlap = np.minimum(sa.max(1), sb.max(1)) - np.maximum(sa.min(1), sb.min(1))
    good &= overlap <= max_overlap_px
    # Perpendicular distances of each segment's endpoints to the other's line.
    na = np.stack([-ua[:, 1], ua[:, 0]], axis=1)
    nb = np.stack([-ub[:, 1], ub[:, 0]], axis=1)
    perp_b_to_a = np.abs(((ends_b - a[:, None, 0:2]) * na[:, None, :]).sum(axis=2)).max(axis=1)
    perp_a_to_b = np.abs(((ends_a - b[:, None, 0:2]) * nb[:, None, :]).sum(axis=2)).max(axis=1)
    good &= (perp_b_to_a < max_perp_px) & (perp_a_to_b < max_perp_px)
    ok[par] = good
    gap[par] = gap_par
    return ok, gap


def refit(pieces: np.ndarray) -> np.ndarray:
    """Segments through groups of pieces: G×K×4 → G×4 (K×4 → 4 also works).

    Length-weighted PCA of the pieces as uniform pixel sets (a segment from p to q has mean
    (p+q)/2 and scatter (q-p)(q-p)ᵀ/12); the result keeps the orientation of each group's longest
    piece and spans the extreme projections of the pieces' endpoints.
    """
    pieces = np.asarray(pieces, np.float64)
    single = pieces.ndim == 2
    if single:
        pieces = pieces[None]
    p, q = pieces[..., 0:2], pieces[..., 2:4]
    d = q - p
    w = np.hypot(d[..., 0], d[..., 1])  # G×K
    w_sum = np.maximum(w.sum(axis=1), 1e-12)
    mean_i = 0.5 * (p + q)
    mean = (w[..., None] * mean_i).sum(axis=1) / w_sum[:, None]  # G×2
    c = mean_i - mean[:, None, :]
    outer = c[..., :, None] * c[..., None, :] + d[..., :, None] * d[..., None, :] / 12.0
    scatter = (w[..., None, None] * outer).sum(axis=1)  # G×2×2
    _, evecs = np.linalg.eigh(scatter)
    axis = evecs[..., :, 1]  # eigenvalues ascend: the last column is the principal axis
    longest = d[np.arange(d.shape[0]), np.argmax(w, axis=1)]
    axis = np.where(((axis * longest).sum(axis=1) < 0)[:, None], -axis, axis)
    ends = np.concatenate([p, q], axis=1)  # G×2K×2
    s = ((ends - mean[:, None, :]) * axis[:, None, :]).sum(axis=2)
    out = np.concatenate([mean + s.min(axis=1)[:, None] * axis, mean + s.max(axis=1)[:, None] * axis], axis=1)
    return out[0] if single else out


def fuse_segments_reference(
    segments_px: np.ndarray,
    *,
    max_angle_deg: float,
    max_gap_px: float,
    max_perp_px: float,
    max_overlap_px: float,
    max_rounds: int,
) -> np.ndarray:
    """Pure-numpy twin of :func:`fuse_segments` (tests only)."""
    segs = _check(segments_px).astype(np.float64)
    n = segs.shape[0]
    if n < 2:
        return segs.astype(np.float32)
    orig_i, orig_j = _candidate_pairs(segs, max_gap_px + max_perp_px)
    owner = np.arange(n)  # original segment → slot of the segment that now contains it
    alive = np.ones(n, bool)
    changed = np.ones(n, bool)
    for _ in range(max_rounds):
        ci, cj = owner[orig_i], owner[orig_j]
        keep = (ci != cj) & (changed[ci] | changed[cj])
        if not keep.any():
            break
        lo, hi = np.minimum(ci[keep], cj[keep]), np.maximum(ci[keep], cj[keep])
        code = np.unique(lo * n + hi)
        ia, ib = code // n, code % n
        ok, gap = merge_mask(segs, ia, ib, max_angle_deg, max_gap_px, max_perp_px, max_overlap_px)
        ia, ib, gap = ia[ok], ib[ok], gap[ok]
        changed[:] = False
        if ia.shape[0] == 0:
            break
        used = np.zeros(n, bool)
        first, second = [], []
        for k in np.argsort(gap, kind="stable").tolist():
            i, j = int(ia[k]), int(ib[k])
            if used[i] or used[j]:
                continue
            used[i] = used[j] = True
            first.append(i)
            second.append(j)
        segs[first] = refit(np.stack([segs[first], segs[second]], axis=1))
        alive[second] = False
        changed[first] = True
        remap = np.arange(n)
        remap[second] = first
        owner = remap[owner]
    return segs[alive].astype(np.float32)
