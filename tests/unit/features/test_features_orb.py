"""ORB keypoints: pyramid quotas, spatial distribution, orientation, rotation invariance."""

import cv2
import numpy as np
import pytest

from mgslam.config.features import OrbConfig
from mgslam.features import match_points
from mgslam.features.orb import OrbExtractor, distribute, features_per_level, threshold_fallback


def _cell_stats(xy: np.ndarray, width: int = 640, height: int = 480) -> tuple[float, float]:
    """(fraction of 8×6 cells with a keypoint, largest share of one cell)."""
    h, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=[8, 6], range=[[0, width], [0, height]])
    return float((h > 0).mean()), float(h.max() / max(len(xy), 1))


@pytest.fixture
def icl_gray(shared_sequence):
    path = shared_sequence("icl_office_kt0") / "rgb" / "000152.jpg"
    return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)


def test_per_level_quotas_are_geometric_and_sum_to_n():
    counts = features_per_level(2000, 8, 1.2)
    assert counts.sum() == 2000
    ratios = counts[1:] / counts[:-1]
    np.testing.assert_allclose(ratios, 1 / 1.2, atol=0.01)


def test_threshold_fallback_admits_weak_corners_only_in_weak_cells():
    xy = np.array([[5, 5], [10, 10], [40, 5], [45, 8]], np.float64)  # cells (0, 0) and (1, 0) of 30 px
    score = np.array([25, 9, 9, 12], np.float32)
    np.testing.assert_array_equal(threshold_fallback(xy, score, 20, 30), [True, False, True, True])


def test_distribute_is_not_clumped(rng):
    # 2000 strong corners packed into one poster (top-left 100×100) and 300 weak ones everywhere.
    poster = rng.uniform(0, 100, (2000, 2))
    spread = rng.uniform(0, [640, 480], (300, 2))
    xy = np.concatenate([poster, spread])
    score = np.concatenate([rng.uniform(50, 100, 2000), rng.uniform(8, 20, 300)])
    chosen = distribute(xy, score, 200, 640, 480)
    assert len(chosen) == 200 and len(np.unique(chosen)) == 200
    in_poster = np.all(xy[chosen] < 100, axis=1).mean()
    assert in_poster < 0.15  # the poster is 3 % of the image; a top-score pick would give 100 %
    # Within the poster the strongest ones are taken first.
    poster_scores = score[chosen][np.all(xy[chosen] < 100, axis=1)]
    assert poster_scores.min() > np.percentile(score[:2000], 90)


def test_distribute_keeps_everything_when_few():
    xy = np.array([[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(distribute(xy, np.array([1.0, 2.0]), 5, 640, 480), [0, 1])


def test_extraction_on_a_real_frame_is_spread_and_full(icl_gray):
    points = OrbExtractor(OrbConfig(n_features=2000)).extract(icl_gray)
    n = len(points)
    assert 0.8 * 2000 <= n <= 2000
    assert points.descriptors.shape == (n, 32) and points.descriptors.dtype == np.uint8
    assert points.keypoints_px.dtype == np.float32 and points.keypoints_px.shape == (n, 2)
    assert set(np.unique(points.octave)) == set(range(8))
    assert np.all((points.angle_deg >= 0) & (points.angle_deg < 360))
    ours = _cell_stats(points.keypoints_px)
    # OpenCV's own ORB keeps the strongest corners per level: the baseline a grid must beat.
    baseline = _cell_stats(cv2.KeyPoint_convert(cv2.ORB_create(2000, 1.2, 8).detect(icl_gray)))
    assert ours[0] >= baseline[0] + 0.1
    assert ours[1] <= 0.6 * baseline[1]


def test_descriptors_survive_a_90_degree_rotation(icl_gray):
    extractor = OrbExtractor(OrbConfig(n_features=1000))
    a = extractor.extract(icl_gray)
    rotated = cv2.rotate(icl_gray, cv2.ROTATE_90_CLOCKWISE)  # (x, y) → (H − 1 − y, x)
    b = extractor.extract(rotated)
    m = match_points(a.descriptors, b.descriptors, angle_a_deg=a.angle_deg, angle_b_deg=b.angle_deg)
    h = icl_gray.shape[0]
    pa = a.keypoints_px[m.index_a]
    expected = np.stack([h - 1 - pa[:, 1], pa[:, 0]], axis=1)
    err = np.linalg.norm(expected - b.keypoints_px[m.index_b], axis=1)
    tol = 2.0 * 1.2 ** b.octave[m.index_b]
    assert len(m) > 200
    assert (err <= tol).mean() > 0.95
    rot = np.mod(b.angle_deg[m.index_b] - a.angle_deg[m.index_a], 360)
    assert abs(np.median(rot) - 90) < 5


def test_zero_features_and_blank_images():
    assert len(OrbExtractor(OrbConfig(n_features=0)).extract(np.zeros((480, 640), np.uint8))) == 0
    assert len(OrbExtractor(OrbConfig()).extract(np.full((480, 640), 77, np.uint8))) == 0
    assert len(OrbExtractor(OrbConfig()).extract(np.zeros((20, 20), np.uint8))) == 0
