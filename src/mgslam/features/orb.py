"""ORB keypoints on an image pyramid, spread over the image as ORB-SLAM does.

Per pyramid level: FAST corners with a threshold fallback (in a grid cell without any corner above
``fast_threshold`` the weaker corners down to ``fast_min_threshold`` are admitted, so textureless
walls still get keypoints), then a spatial distribution: the level is cut into about as many
cells as keypoints wanted and the keypoints are taken round-robin over the cells — every cell's
strongest corner first, then every cell's second strongest, ... — so the strongest poster in the
room cannot take all of them. Orientation by intensity centroid over the radius-15 disc; rotated
BRIEF descriptors by OpenCV's ORB on the same pyramid.
"""

from __future__ import annotations

import cv2
import numpy as np

from mgslam.config.features import OrbConfig
from mgslam.features.types import PointFeatures

PATCH_SIZE = 31
HALF_PATCH = PATCH_SIZE // 2
# Half-widths of the rows of the radius-15 disc (v = -15..15), as ORB's intensity-centroid patch.
_V = np.arange(-HALF_PATCH, HALF_PATCH + 1)
_UMAX = np.floor(np.sqrt(HALF_PATCH**2 + 0.5 - _V.astype(np.float64) ** 2)).astype(np.int64)


def level_sizes(width: int, height: int, n_levels: int, scale_factor: float) -> list[tuple[int, int]]:
    """(width, height) of each pyramid level, as OpenCV's ORB rounds them."""
    return [(round(width / scale_factor**i), round(height / scale_factor**i)) for i in range(n_levels)]


def build_pyramid(gray: np.ndarray, n_levels: int, scale_factor: float) -> list[np.ndarray]:
    """The image pyramid: level 0 is ``gray``, level i is ``gray`` shrunk by ``scale_factor**i``."""
    h, w = gray.shape
    levels = [gray]
    for size in level_sizes(w, h, n_levels, scale_factor)[1:]:
        levels.append(cv2.resize(levels[-1], size, interpolation=cv2.INTER_LINEAR_EXACT))
    return levels


def features_per_level(n_features: int, n_levels: int, scale_factor: float) -> np.ndarray:
    """How many keypoints each level gets: a geometric share proportional to the level's side."""
    f = 1.0 / scale_factor
    share = f ** np.arange(n_levels)
    counts = np.floor(n_features * share / share.sum()).astype(np.int64)
    counts[0] += n_features - counts.sum()
    return counts


def _fast_with_fallback(
    image: np.ndarray, config: OrbConfig, fast: cv2.FastFeatureDetector
) -> tuple[np.ndarray, np.ndarray]:
    """FAST corners of one level away from the border: (xy K×2 int64, score K float32)."""
    h, w = image.shape
    e = config.edge_px
    if w <= 2 * e + 1 or h <= 2 * e + 1:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.float32)
    # FAST needs 3 pixels of context on each side of a candidate.
    inner = image[e - 3 : h - e + 3, e - 3 : w - e + 3]
    kps = fast.detect(inner)
    if not kps:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.float32)
    xy = np.round(np.array([k.pt for k in kps], np.float64)).astype(np.int64) + (e - 3)
    score = np.array([k.response for k in kps], np.float32)
    inside = (xy[:, 0] >= e) & (xy[:, 0] < w - e) & (xy[:, 1] >= e) & (xy[:, 1] < h - e)
    xy, score = xy[inside], score[inside]
    # Threshold fallback per cell: a cell with a strong corner keeps only its strong corners.
    cell = config.cell_px
    n_cx = (w + cell - 1) // cell
    cell_id = (xy[:, 1] // cell) * n_cx + xy[:, 0] // cell
    strong = score >= config.fast_threshold
    cell_has_strong = np.zeros(int(cell_id.max()) + 1, bool)
    cell_has_strong[cell_id[strong]] = True
    keep = strong | ~cell_has_strong[cell_id]
    return xy[keep], score[keep]


def distribute(xy: np.ndarray, score: np.ndarray, n_wanted: int, width: int, height: int) -> np.ndarray:
    """Indices of at most ``n_wanted`` keypoints spread over a width×height image.

    The image is cut into about ``n_wanted`` square cells; the result takes the strongest keypoint
    of every cell, then the second strongest of every cell, and so on (strongest first within a
    round) until ``n_wanted`` are taken.
    """
    n = xy.shape[0]
    if n <= n_wanted:
        return np.arange(n)
    if n_wanted <= 0:
        return np.zeros(0, np.int64)
    side = max(np.sqrt(width * height / n_wanted), 1.0)
    n_cx = int(np.ceil(width / side))
    cell_id = (xy[:, 1] / side).astype(np.int64) * n_cx + (xy[:, 0] / side).astype(np.int64)
    order = np.lexsort((-score, cell_id))  # by cell, strongest first inside a cell
    sorted_cells = cell_id[order]
    starts = np.flatnonzero(np.r_[True, sorted_cells[1:] != sorted_cells[:-1]])
    run_start = np.repeat(starts, np.diff(np.r_[starts, n]))
    rank = np.empty(n, np.int64)
    rank[order] = np.arange(n) - run_start
    chosen = np.lexsort((-score, rank))[:n_wanted]
    return np.sort(chosen)


def intensity_centroid_angle(image: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Orientation (degrees in [0, 360)) of the intensity centroid of the radius-15 disc at ``xy``.

    Row sums over the disc come from two integral images (of I and of x·I).

    Args:
        image: H×W uint8 level image.
        xy: K×2 integer pixel positions at least 15 pixels from the border.
    """
    if xy.shape[0] == 0:
        return np.zeros(0, np.float32)
    h, w = image.shape
    ramp = np.broadcast_to(np.arange(w, dtype=np.float32), (h, w))
    ii = cv2.integral(image, sdepth=cv2.CV_64F)
    ii_x = cv2.integral(cv2.multiply(image, ramp, dtype=cv2.CV_32F), sdepth=cv2.CV_64F)
    # Row r's prefix sums are integral row r + 1 minus row r; gather on the flattened difference.
    row_i = (ii[1:] - ii[:-1]).ravel()
    row_xi = (ii_x[1:] - ii_x[:-1]).ravel()
    x = xy[:, 0:1]
    base = (xy[:, 1:2] + _V[None, :]) * (w + 1) + x
    lo = base - _UMAX[None, :]
    hi = base + _UMAX[None, :] + 1
    sum_i = np.take(row_i, hi) - np.take(row_i, lo)
    sum_xi = np.take(row_xi, hi) - np.take(row_xi, lo)
    m10 = (sum_xi - x * sum_i).sum(axis=1)
    m01 = (sum_i * _V[None, :]).sum(axis=1)
    angle = np.degrees(np.arctan2(m01, m10))
    return np.mod(angle, 360.0).astype(np.float32)


class OrbExtractor:
    """Detects and describes ORB keypoints; reusable across frames (holds the OpenCV objects).

    Not thread-safe: one instance per thread.
    """

    def __init__(self, config: OrbConfig) -> None:
        self.config = config
        self._fast = cv2.FastFeatureDetector_create(config.fast_min_threshold, True)
        self._orb = cv2.ORB_create(
            nfeatures=max(config.n_features, 1),
            scaleFactor=config.scale_factor,
            nlevels=config.n_levels,
            edgeThreshold=config.edge_px,
            firstLevel=0,
            WTA_K=2,
            scoreType=cv2.ORB_FAST_SCORE,
            patchSize=PATCH_SIZE,
            fastThreshold=config.fast_threshold,
        )

    def extract(self, gray: np.ndarray) -> PointFeatures:
        """ORB keypoints of an H×W uint8 image (no depth yet: ``depth_m`` all 0)."""
        c = self.config
        if c.n_features == 0:
            return PointFeatures.empty()
        pyramid = build_pyramid(gray, c.n_levels, c.scale_factor)
        wanted = features_per_level(c.n_features, c.n_levels, c.scale_factor)
        cv_kps: list[cv2.KeyPoint] = []
        for level, image in enumerate(pyramid):
            xy, score = _fast_with_fallback(image, c, self._fast)
            keep = distribute(xy, score, int(wanted[level]), image.shape[1], image.shape[0])
            xy, score = xy[keep], score[keep]
            angle = intensity_centroid_angle(image, xy)
            scale = c.scale_factor**level
            base = len(cv_kps)
            size = PATCH_SIZE * scale
            columns = (
                (xy[:, 0] * scale).tolist(),
                (xy[:, 1] * scale).tolist(),
                angle.tolist(),
                score.tolist(),
            )
            for i, (x, y, a, r) in enumerate(zip(*columns, strict=True)):
                cv_kps.append(cv2.KeyPoint(x, y, size, a, r, level, base + i))
        if not cv_kps:
            return PointFeatures.empty()
        cv_kps, descriptors = self._orb.compute(gray, cv_kps)
        if descriptors is None or not cv_kps:
            return PointFeatures.empty()
        n = len(cv_kps)
        return PointFeatures(
            keypoints_px=np.array([k.pt for k in cv_kps], np.float32).reshape(n, 2),
            octave=np.array([k.octave for k in cv_kps], np.int32),
            response=np.array([k.response for k in cv_kps], np.float32),
            angle_deg=np.array([k.angle for k in cv_kps], np.float32),
            descriptors=np.ascontiguousarray(descriptors, np.uint8),
            depth_m=np.zeros(n, np.float32),
            points_in_cam=np.zeros((n, 3), np.float32),
        )
