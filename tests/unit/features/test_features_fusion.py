"""Line fusion (paper §III-A): drawn images through EDLines, and closed-form segment arrays."""

import cv2
import numpy as np

from mgslam.config.features import LineConfig, LineFusionConfig
from mgslam.features.fusion import fuse_segments
from mgslam.features.lines import LineDetector, select_lines
from mgslam.ops.fusion import refit

FUSION = LineFusionConfig()


def _detect(image: np.ndarray) -> np.ndarray:
    return LineDetector(LineConfig(n_levels=1)).detect([image])[0]


def _along(segs: np.ndarray, p0, p1, max_perp_px: float = 2.0, max_angle_deg: float = 2.0) -> np.ndarray:
    """The segments lying on the line through p0, p1 (within the perpendicular/angle tolerance)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    n = np.array([-u[1], u[0]])
    d = segs[:, 2:4] - segs[:, 0:2]
    cos = np.abs(d @ u) / np.linalg.norm(d, axis=1)
    perp = np.maximum(np.abs((segs[:, 0:2] - p0) @ n), np.abs((segs[:, 2:4] - p0) @ n))
    return segs[(perp <= max_perp_px) & (cos >= np.cos(np.radians(max_angle_deg)))]


def _span(segs: np.ndarray, p0, p1) -> tuple[float, float]:
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    s = np.concatenate([(segs[:, 0:2] - p0) @ u, (segs[:, 2:4] - p0) @ u])
    return float(s.min()), float(s.max())


def test_edge_broken_into_three_pieces_becomes_one():
    # The top edge of three dark bars on a white page, 7 px gaps between them, 2 degrees tilt.
    img = np.full((480, 640), 235, np.uint8)
    p0, p1 = np.array([60.0, 150.0]), np.array([580.0, 150.0 + 520 * np.tan(np.radians(2))])
    for a, b in [(0.0, 0.30), (0.3135, 0.64), (0.6535, 1.0)]:
        q0, q1 = p0 + a * (p1 - p0), p0 + b * (p1 - p0)
        down = np.array([0.0, 40.0])
        poly = np.array([q0, q1, q1 + down, q0 + down], np.int32)
        cv2.fillConvexPoly(img, poly, 30, lineType=cv2.LINE_AA)
    raw = _along(_detect(img), p0, p1)
    assert len(raw) >= 3, "the detector should see the three pieces separately"
    fused = _along(fuse_segments(_detect(img), FUSION), p0, p1)
    assert len(fused) == 1
    lo, hi = _span(fused, p0, p1)
    length = np.linalg.norm(p1 - p0)
    assert lo < 4.0 and hi > length - 4.0


def test_two_parallel_lines_5px_apart_stay_two():
    # Two collinear-looking edges end to end (7 px gap, no overlap) but offset by 5 px.
    img = np.full((480, 640), 235, np.uint8)
    cv2.rectangle(img, (60, 200), (300, 260), 30, thickness=-1)
    cv2.rectangle(img, (307, 205), (580, 265), 30, thickness=-1)
    segs = fuse_segments(_detect(img), FUSION)
    top_a = _along(segs, (60, 200), (300, 200), max_perp_px=1.5)
    top_b = _along(segs, (307, 205), (580, 205), max_perp_px=1.5)
    assert len(top_a) == 1 and len(top_b) == 1
    assert _span(top_a, (0, 200), (1, 200))[1] < 302  # a did not absorb b
    assert _span(top_b, (0, 205), (1, 205))[0] > 305


def test_collinear_overlapping_pieces_stay_two():
    # Overlapping collinear pieces cannot be drawn as two (they paint one edge), so use arrays.
    segs = np.array([[50, 100, 300, 100], [280, 100.5, 500, 100.5]], np.float32)
    out = fuse_segments(segs, FUSION)
    assert len(out) == 2


def test_each_criterion_alone_blocks_the_merge():
    base = np.array([[100, 100, 200, 100]], np.float64)
    merged = fuse_segments(np.concatenate([base, [[205, 100, 300, 100]]]), FUSION)
    assert len(merged) == 1
    np.testing.assert_allclose(merged[0], [100, 100, 300, 100], atol=1e-4)
    # angle 1.5 deg (> 1 deg): stays two
    a = np.radians(1.5)
    rotated = [[205, 100, 205 + 95 * np.cos(a), 100 + 95 * np.sin(a)]]
    assert len(fuse_segments(np.concatenate([base, rotated]), FUSION)) == 2
    # gap 12 px (> 10 px): stays two
    assert len(fuse_segments(np.concatenate([base, [[212, 100, 300, 100]]]), FUSION)) == 2
    # perpendicular offset 3 px (> 1.5 px): stays two
    assert len(fuse_segments(np.concatenate([base, [[205, 103, 300, 103]]]), FUSION)) == 2
    # disabled fusion keeps everything
    off = LineFusionConfig(enabled=False)
    assert len(fuse_segments(np.concatenate([base, [[205, 100, 300, 100]]]), off)) == 2


def test_chain_of_pieces_in_any_order_and_direction():
    rng = np.random.default_rng(3)
    pieces = np.array([[20 + 48 * k, 300, 60 + 48 * k, 300] for k in range(9)], np.float64)  # 8 px gaps
    flip = rng.random(9) < 0.5
    pieces[flip] = pieces[flip][:, [2, 3, 0, 1]]
    pieces = pieces[rng.permutation(9)]
    out = fuse_segments(pieces, LineFusionConfig(max_rounds=6))
    assert len(out) == 1
    xs = sorted([out[0][0], out[0][2]])
    np.testing.assert_allclose(xs, [20, 60 + 48 * 8], atol=1e-4)


def test_refit_is_length_weighted_pca():
    # A long piece on y = 0 and a short one on y = 1: the fitted line is pulled toward the long one.
    pieces = np.array([[0, 0, 90, 0], [95, 1, 105, 1]], np.float64)
    seg = refit(pieces)
    # Closed form: a horizontal-ish axis through the length-weighted centroid.
    w = np.array([90.0, 10.0])
    centroid_y = (w * [0, 1]).sum() / w.sum()
    mid = 0.5 * (seg[:2] + seg[2:])
    direction = (seg[2:] - seg[:2]) / np.linalg.norm(seg[2:] - seg[:2])
    # The centroid lies on the fitted line.
    centroid = np.array([(w * [45, 100]).sum() / w.sum(), centroid_y])
    offset = centroid - mid
    assert abs(direction[0] * offset[1] - direction[1] * offset[0]) < 1e-9
    assert direction[0] > 0.999  # orientation of the longest piece is kept
    assert seg[0] < 0.1 and seg[2] > 104.9


def test_short_segments_are_dropped_relative_to_the_diagonal():
    config = LineConfig(min_length_rel=0.08, n_levels=2, n_lines=200)
    diag = np.hypot(640, 480)  # 800 px → T_l = 64 px at full resolution
    octave0 = np.array([[0, 0, 63, 0], [0, 10, 65, 10]], np.float32)
    octave1 = np.array([[0, 100, 31, 100], [0, 110, 33, 110]], np.float32)  # ×2 at full resolution
    segs, octave = select_lines([octave0, octave1], config, 640, 480)
    lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    assert np.all(lengths >= 0.08 * diag) and len(segs) == 2
    assert sorted(octave.tolist()) == [0, 1]


def test_coarse_octave_duplicates_are_dropped():
    config = LineConfig(min_length_rel=0.0, n_levels=2)
    fine = np.array([[100, 100, 300, 100]], np.float32)
    coarse = np.array([[50, 50.4, 150, 50.4], [50, 120, 150, 120]], np.float32)  # first duplicates `fine`
    segs, octave = select_lines([fine, coarse], config, 640, 480)
    assert len(segs) == 2 and octave.tolist() == [0, 1]
    assert abs(segs[octave == 1][0, 1] - 240) < 1e-3
