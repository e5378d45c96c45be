"""Descriptor matching and projection-guided search for ORB points and LBD line segments.

* :func:`match_points` — brute-force Hamming (OpenCV), Lowe ratio test, one match per feature of
  ``b``, rotation-histogram consistency (ORB-SLAM: keep the three dominant bins of the keypoint
  rotation differences).
* :func:`match_lines` — Hamming between LBD descriptors restricted to pairs that pass the
  geometric checks (direction, length ratio, overlap along the line, distance to the line), ratio
  test, mutual one-to-one.
* :func:`search_points_by_projection`, :func:`search_lines_by_projection` — project 3D landmarks
  with a predicted ``cam_from_world`` and match each to the best-described feature near its
  projection (what a tracker does for the motion-model and local-map searches).
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial import cKDTree

from mgslam.config.features import MatchingConfig
from mgslam.features.types import FeatureInputError, LineFeatures, Matches, PointFeatures
from mgslam.types import Camera

_DEFAULT = MatchingConfig()


def _check_descriptors(desc: np.ndarray, what: str) -> np.ndarray:
    desc = np.asarray(desc)
    if desc.ndim != 2 or desc.shape[1] != 32 or desc.dtype != np.uint8:
        raise FeatureInputError(f"{what}: expected N×32 uint8 descriptors, got {desc.dtype} {desc.shape}")
    return np.ascontiguousarray(desc)


def hamming(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Hamming distance of two K×32 uint8 arrays → K int32."""
    xa = np.ascontiguousarray(a).view(np.uint64)
    xb = np.ascontiguousarray(b).view(np.uint64)
    return np.bitwise_count(xa ^ xb).sum(axis=1, dtype=np.int32)


def hamming_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """All-pairs Hamming distance (Na×32, Nb×32 uint8) → Na×Nb int32 (for small sets such as lines)."""
    xa = np.ascontiguousarray(a).view(np.uint64)
    xb = np.ascontiguousarray(b).view(np.uint64)
    return np.bitwise_count(xa[:, None, :] ^ xb[None, :, :]).sum(axis=2, dtype=np.int32)


def rotation_consistent(angle_a_deg: np.ndarray, angle_b_deg: np.ndarray, n_bins: int) -> np.ndarray:
    """Mask of matches whose keypoint rotation change falls in one of the three dominant bins.

    ``angle_a_deg`` and ``angle_b_deg`` are the K orientations of the matched keypoints. A second or
    third bin is kept only when it holds at least a tenth of the largest one (ORB-SLAM's rule).
    """
    k = angle_a_deg.shape[0]
    if n_bins <= 0 or k == 0:
        return np.ones(k, bool)
    rot = np.mod(angle_b_deg.astype(np.float64) - angle_a_deg.astype(np.float64), 360.0)
    bins = np.round(rot * n_bins / 360.0).astype(np.int64) % n_bins
    counts = np.bincount(bins, minlength=n_bins)
    top = np.argsort(-counts, kind="stable")[:3]
    keep_bins = [top[0]] + [b for b in top[1:] if counts[b] >= 0.1 * counts[top[0]] and counts[b] > 0]
    return np.isin(bins, keep_bins)


def _one_per_target(index_a: np.ndarray, index_b: np.ndarray, distance: np.ndarray) -> np.ndarray:
    """Indices of the matches to keep so that each ``index_b`` appears once (lowest distance wins)."""
    if index_b.size == 0:
        return np.zeros(0, np.int64)
    order = np.lexsort((distance, index_b))
    sorted_b = index_b[order]
    first = np.r_[True, sorted_b[1:] != sorted_b[:-1]]
    return np.sort(order[first])


def match_points(
    desc_a: np.ndarray,
    desc_b: np.ndarray,
    *,
    angle_a_deg: np.ndarray | None = None,
    angle_b_deg: np.ndarray | None = None,
    config: MatchingConfig = _DEFAULT,
) -> Matches:
    """Matches ORB descriptors of set ``a`` to set ``b``.

    Args:
        desc_a, desc_b: Na×32 and Nb×32 uint8 descriptors.
        angle_a_deg, angle_b_deg: Na and Nb keypoint orientations; when both are given (and
            ``config.rotation_bins`` > 0) the rotation-histogram check is applied.
        config: thresholds (``point_max_hamming``, ``point_ratio``, ``rotation_bins``).

    Returns:
        Matches with ``index_a`` into ``a`` and ``index_b`` into ``b``; each ``b`` at most once.
    """
    desc_a = _check_descriptors(desc_a, "match_points desc_a")
    desc_b = _check_descriptors(desc_b, "match_points desc_b")
    if desc_a.shape[0] == 0 or desc_b.shape[0] == 0:
        return Matches.empty()
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=False)
    knn = matcher.knnMatch(desc_a, desc_b, k=2)
    ia, ib, d1, d2 = [], [], [], []
    for pair in knn:
        if not pair:
            continue
        ia.append(pair[0].queryIdx)
        ib.append(pair[0].trainIdx)
        d1.append(pair[0].distance)
        d2.append(pair[1].distance if len(pair) > 1 else np.inf)
    index_a = np.asarray(ia, np.int32)
    index_b = np.asarray(ib, np.int32)
    dist = np.asarray(d1, np.float64)
    second = np.asarray(d2, np.float64)
    ok = (dist <= config.point_max_hamming) & (dist < config.point_ratio * second)
    index_a, index_b, dist = index_a[ok], index_b[ok], dist[ok].astype(np.int32)
    keep = _one_per_target(index_a, index_b, dist)
    matches = Matches(index_a[keep], index_b[keep], dist[keep])
    if angle_a_deg is not None and angle_b_deg is not None and len(matches):
        mask = rotation_consistent(
            angle_a_deg[matches.index_a], angle_b_deg[matches.index_b], config.rotation_bins
        )
        matches = matches.subset(mask)
    return matches


def pairs_within_radius(
    query_xy: np.ndarray, radius_px: np.ndarray | float, ref_xy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """All (query, ref) index pairs with ``|query - ref| <= radius`` (k-d trees, no Python loop).

    Args:
        query_xy: Q×2 positions; radius_px: Q radii (or a scalar); ref_xy: R×2 positions.

    Returns:
        (query_index K int64, ref_index K int64), sorted by query.
    """
    q = query_xy.shape[0]
    radius = np.broadcast_to(np.asarray(radius_px, np.float64), (q,))
    if q == 0 or ref_xy.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    found = cKDTree(query_xy).sparse_distance_matrix(
        cKDTree(ref_xy), float(radius.max()), output_type="ndarray"
    )
    qi, ri, d = found["i"].astype(np.int64), found["j"].astype(np.int64), found["v"]
    keep = d <= radius[qi]
    qi, ri = qi[keep], ri[keep]
    order = np.argsort(qi, kind="stable")
    return qi[order], ri[order]


def _best_per_query(
    qi: np.ndarray, ri: np.ndarray, dist: np.ndarray, max_distance: float, ratio: float
) -> Matches:
    """Per query its best candidate (ratio test against the second best), then one per ref."""
    if qi.shape[0] == 0:
        return Matches.empty()
    order = np.lexsort((dist, qi))
    qi, ri, dist = qi[order], ri[order], dist[order]
    first = np.r_[True, qi[1:] != qi[:-1]]
    pos = np.flatnonzero(first)
    nxt = pos + 1
    has_second = np.zeros(pos.shape[0], bool)
    has_second[nxt < qi.shape[0]] = qi[nxt[nxt < qi.shape[0]]] == qi[pos[nxt < qi.shape[0]]]
    second = np.full(pos.shape[0], np.inf)
    second[has_second] = dist[nxt[has_second]]
    best = dist[pos].astype(np.float64)
    ok = (best <= max_distance) & (best < ratio * second)
    index_a = qi[pos][ok].astype(np.int32)
    index_b = ri[pos][ok].astype(np.int32)
    d = dist[pos][ok].astype(np.int32)
    keep = _one_per_target(index_a, index_b, d)
    return Matches(index_a[keep], index_b[keep], d[keep])


def project_points(
    points_in_world: np.ndarray, cam_from_world: np.ndarray, camera: Camera
) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection: (pixels N×2 float64, depth N float64 in the camera; <= 0 = behind)."""
    p = np.asarray(points_in_world, np.float64) @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    z = p[:, 2]
    zs = np.where(np.abs(z) > 1e-9, z, 1e-9)
    uv = np.stack([camera.fx * p[:, 0] / zs + camera.cx, camera.fy * p[:, 1] / zs + camera.cy], axis=1)
    return uv, z


def search_points_by_projection(
    points: PointFeatures,
    points_in_world: np.ndarray,
    descriptors_world: np.ndarray,
    cam_from_world: np.ndarray,
    camera: Camera,
    radius_px: float,
    *,
    landmark_octave: np.ndarray | None = None,
    octave_window: int = 1,
    scale_factors: np.ndarray | None = None,
    landmark_angle_deg: np.ndarray | None = None,
    config: MatchingConfig = _DEFAULT,
) -> Matches:
    """Matches 3D landmarks to the keypoints near their predicted projections.

    Args:
        points: keypoints of the current frame.
        points_in_world: N×3 landmark positions (world, m).
        descriptors_world: N×32 uint8 landmark descriptors.
        cam_from_world: 4×4 predicted pose of the current camera.
        camera: intrinsics of the current frame.
        radius_px: search radius in level-0 pixels (multiplied by ``scale_factors[octave]`` of the
            landmark's predicted octave when ``landmark_octave`` is given).
        landmark_octave: N predicted octaves; candidates must lie within ``octave_window`` of it.
        scale_factors: per-octave scale (``FrameFeatures.point_scale_factors``); needed with
            ``landmark_octave``.
        landmark_angle_deg: N orientations of the landmarks' reference keypoints; enables the
            rotation-histogram check (frame-to-frame tracking).
        config: ``point_max_hamming``, ``point_ratio``, ``rotation_bins``.

    Returns:
        Matches with ``index_a`` = landmark index, ``index_b`` = keypoint index (each at most once).
    """
    descriptors_world = _check_descriptors(descriptors_world, "search_points_by_projection descriptors_world")
    points_in_world = np.asarray(points_in_world, np.float64).reshape(-1, 3)
    if points_in_world.shape[0] != descriptors_world.shape[0]:
        raise FeatureInputError(
            f"search_points_by_projection: {points_in_world.shape[0]} landmarks but "
            f"{descriptors_world.shape[0]} descriptors"
        )
    if len(points) == 0 or points_in_world.shape[0] == 0:
        return Matches.empty()
    uv, z = project_points(points_in_world, cam_from_world, camera)
    visible = (
        (z > 0)
        & (uv[:, 0] >= 0)
        & (uv[:, 0] <= camera.width - 1)
        & (uv[:, 1] >= 0)
        & (uv[:, 1] <= camera.height - 1)
    )
    lm = np.flatnonzero(visible)
    if lm.shape[0] == 0:
        return Matches.empty()
    kp_xy = points.keypoints_px.astype(np.float64)
    if landmark_octave is None:
        qi, ri = pairs_within_radius(uv[lm], float(radius_px), kp_xy)
    else:
        if scale_factors is None:
            raise FeatureInputError("search_points_by_projection: landmark_octave needs scale_factors")
        scale = np.asarray(scale_factors, np.float64)
        pred = np.clip(np.asarray(landmark_octave)[lm], 0, len(scale) - 1)
        # One fixed-radius search per predicted octave against the keypoints of nearby octaves.
        qi_parts, ri_parts = [], []
        for o in np.unique(pred).tolist():
            q = np.flatnonzero(pred == o)
            r = np.flatnonzero(np.abs(points.octave - o) <= octave_window)
            a, b = pairs_within_radius(uv[lm[q]], float(radius_px) * scale[o], kp_xy[r])
            qi_parts.append(q[a])
            ri_parts.append(r[b])
        qi, ri = np.concatenate(qi_parts), np.concatenate(ri_parts)
    dist = hamming(descriptors_world[lm[qi]], points.descriptors[ri])
    matches = _best_per_query(qi, ri, dist, config.point_max_hamming, config.point_ratio)
    matches = Matches(lm[matches.index_a].astype(np.int32), matches.index_b, matches.distance)
    if landmark_angle_deg is not None and len(matches):
        mask = rotation_consistent(
            np.asarray(landmark_angle_deg)[matches.index_a],
            points.angle_deg[matches.index_b],
            config.rotation_bins,
        )
        matches = matches.subset(mask)
    return matches


def _segment_geometry(endpoints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(unit direction M×2, length M, midpoint M×2) of M×4 segments."""
    d = endpoints[:, 2:4] - endpoints[:, 0:2]
    length = np.hypot(d[:, 0], d[:, 1])
    u = d / np.maximum(length, 1e-9)[:, None]
    return u, length, 0.5 * (endpoints[:, 0:2] + endpoints[:, 2:4])


def line_pair_checks(
    seg_a: np.ndarray,
    seg_b: np.ndarray,
    max_angle_deg: float,
    min_length_ratio: float,
    min_overlap: float,
    max_perp_px: float,
) -> np.ndarray:
    """Na×Nb mask of segment pairs that pass the geometric checks of a line match.

    Args:
        seg_a, seg_b: Na×4 and Nb×4 segments (x0, y0, x1, y1), pixels of the same image.
        max_angle_deg: the undirected directions differ by less.
        min_length_ratio: shorter/longer length at least this.
        min_overlap: overlap of ``b`` projected onto ``a``'s line, over the shorter length, at least this.
        max_perp_px: both endpoints of ``b`` lie within this distance of ``a``'s infinite line.
    """
    seg_a = seg_a.astype(np.float64)
    seg_b = seg_b.astype(np.float64)
    ua, la, _ = _segment_geometry(seg_a)
    ub, lb, _ = _segment_geometry(seg_b)
    cos = np.abs(ua @ ub.T)
    ok = cos >= np.cos(np.radians(max_angle_deg))
    ok &= np.minimum(la[:, None], lb[None, :]) >= min_length_ratio * np.maximum(la[:, None], lb[None, :])
    normal_a = np.stack([-ua[:, 1], ua[:, 0]], axis=1)
    a0 = seg_a[:, None, 0:2]
    rel0 = seg_b[None, :, 0:2] - a0  # Na×Nb×2
    rel1 = seg_b[None, :, 2:4] - a0
    perp0 = np.abs((rel0 * normal_a[:, None, :]).sum(axis=2))
    perp1 = np.abs((rel1 * normal_a[:, None, :]).sum(axis=2))
    ok &= (perp0 <= max_perp_px) & (perp1 <= max_perp_px)
    s0 = (rel0 * ua[:, None, :]).sum(axis=2)
    s1 = (rel1 * ua[:, None, :]).sum(axis=2)
    lo = np.maximum(np.minimum(s0, s1), 0.0)
    hi = np.minimum(np.maximum(s0, s1), la[:, None])
    overlap = np.maximum(hi - lo, 0.0) / np.maximum(np.minimum(la[:, None], lb[None, :]), 1e-9)
    ok &= overlap >= min_overlap
    return ok


def _match_masked(dist: np.ndarray, allowed: np.ndarray, max_distance: int, ratio: float) -> Matches:
    """Mutual best matches of a Na×Nb distance matrix restricted to ``allowed``, with ratio test."""
    big = np.iinfo(np.int32).max // 2
    d = np.where(allowed, dist, big)
    if d.size == 0:
        return Matches.empty()
    part = np.argsort(d, axis=1)[:, :2] if d.shape[1] >= 2 else np.argsort(d, axis=1)
    rows = np.arange(d.shape[0])
    best_b = part[:, 0]
    best = d[rows, best_b].astype(np.float64)
    second = d[rows, part[:, 1]].astype(np.float64) if part.shape[1] > 1 else np.full(d.shape[0], np.inf)
    second = np.where(second >= big, np.inf, second)
    ok = (best < big) & (best <= max_distance) & (best < ratio * second)
    mutual = np.argmin(d, axis=0)[best_b] == rows
    ok &= mutual
    ia = rows[ok].astype(np.int32)
    return Matches(ia, best_b[ok].astype(np.int32), d[ia, best_b[ok]].astype(np.int32))


def match_lines(
    lines_a: LineFeatures, lines_b: LineFeatures, *, config: MatchingConfig = _DEFAULT
) -> Matches:
    """Matches LBD segments of two frames taken close together (geometric checks in image space).

    Pairs must pass :func:`line_pair_checks` with ``line_max_angle_deg``, ``line_min_length_ratio``,
    ``line_min_overlap`` and ``line_max_perp_px``; the Hamming distance must be below
    ``line_max_hamming`` and pass the ratio test ``line_ratio``; matches are mutual best.
    """
    if len(lines_a) == 0 or len(lines_b) == 0:
        return Matches.empty()
    dist = hamming_matrix(lines_a.descriptors, lines_b.descriptors)
    allowed = line_pair_checks(
        lines_a.endpoints_px,
        lines_b.endpoints_px,
        config.line_max_angle_deg,
        config.line_min_length_ratio,
        config.line_min_overlap,
        config.line_max_perp_px,
    )
    return _match_masked(dist, allowed, config.line_max_hamming, config.line_ratio)


def search_lines_by_projection(
    lines: LineFeatures,
    endpoints_in_world: np.ndarray,
    descriptors_world: np.ndarray,
    cam_from_world: np.ndarray,
    camera: Camera,
    radius_px: float,
    *,
    config: MatchingConfig = _DEFAULT,
) -> Matches:
    """Matches 3D line landmarks to the segments near their predicted projections.

    Args:
        lines: segments of the current frame.
        endpoints_in_world: M×6 landmark endpoints (X0 Y0 Z0 X1 Y1 Z1, world, m).
        descriptors_world: M×32 uint8 landmark LBD descriptors.
        cam_from_world: 4×4 predicted pose of the current camera.
        camera: intrinsics of the current frame.
        radius_px: both endpoints of a candidate lie within this distance of the projected line.
        config: ``line_max_angle_deg``, ``line_min_overlap``, ``line_max_hamming``, ``line_ratio``
            (the length ratio is not checked: a landmark may be seen partially).

    Returns:
        Matches with ``index_a`` = landmark index, ``index_b`` = segment index.
    """
    descriptors_world = _check_descriptors(descriptors_world, "search_lines_by_projection descriptors_world")
    ends = np.asarray(endpoints_in_world, np.float64).reshape(-1, 6)
    if ends.shape[0] != descriptors_world.shape[0]:
        raise FeatureInputError(
            f"search_lines_by_projection: {ends.shape[0]} landmarks but "
            f"{descriptors_world.shape[0]} descriptors"
        )
    if len(lines) == 0 or ends.shape[0] == 0:
        return Matches.empty()
    uv0, z0 = project_points(ends[:, 0:3], cam_from_world, camera)
    uv1, z1 = project_points(ends[:, 3:6], cam_from_world, camera)
    in_front = (z0 > 0) & (z1 > 0)
    lm = np.flatnonzero(in_front)
    if lm.shape[0] == 0:
        return Matches.empty()
    projected = np.concatenate([uv0[lm], uv1[lm]], axis=1)
    allowed = line_pair_checks(
        projected, lines.endpoints_px, config.line_max_angle_deg, 0.0, config.line_min_overlap, radius_px
    )
    dist = hamming_matrix(descriptors_world[lm], lines.descriptors)
    m = _match_masked(dist, allowed, config.line_max_hamming, config.line_ratio)
    return Matches(lm[m.index_a].astype(np.int32), m.index_b, m.distance)
