"""ORB keypoints on an image pyramid, spread over the image as ORB-SLAM does.

Per pyramid level: FAST corners with a threshold fallback (in a grid cell without any corner above
``fast_threshold`` the weaker corners down to ``fast_min_threshold`` are admitted, so textureless
walls still get keypoints), then a spatial distribution: the level is cut into about as many
cells as keypoints wanted and the keypoints are taken round-robin over the cells — every cell's
strongest corner first, then every cell's second strongest, ... — so the strongest poster in the
room cannot take all of them. Corners, scores and intensity-centroid orientations (radius-15 disc) come
from a one-level OpenCV ORB run on each of our pyramid levels; rotated BRIEF descriptors from
OpenCV's ORB on the same pyramid.
"""

from __future__ import annotations

import cv2
import numpy as np

from mgslam.config.features import OrbConfig
from mgslam.features.types import PointFeatures

PATCH_SIZE = 31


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


def _corners(
    image: np.ndarray, config: OrbConfig, detector: cv2.ORB
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Oriented FAST corners of one level with the per-cell threshold fallback.

    ``detector`` is a one-level OpenCV ORB with threshold ``fast_min_threshold`` and no keypoint
    limit: it returns every FAST corner at least ``edge_px`` from the border with its FAST score
    and its intensity-centroid orientation (radius-15 disc).

    Returns:
        (xy K×2 float64 level pixels, score K float32, angle K float32 degrees).
    """
    h, w = image.shape
    e = config.edge_px
    empty = np.zeros((0, 2)), np.zeros(0, np.float32), np.zeros(0, np.float32)
    if w <= 2 * e + 1 or h <= 2 * e + 1:
        return empty
    kps = detector.detect(image)
    if not kps:
        return empty
    xy = cv2.KeyPoint_convert(kps).astype(np.float64)
    score = np.array([k.response for k in kps], np.float32)
    angle = np.array([k.angle for k in kps], np.float32)
    inside = (xy[:, 0] >= e) & (xy[:, 0] < w - e) & (xy[:, 1] >= e) & (xy[:, 1] < h - e)
    xy, score, angle = xy[inside], score[inside], angle[inside]
    if xy.shape[0] == 0:
        return empty
    # Threshold fallback per cell: a cell with a strong corner keeps only its strong corners.
    cell = config.cell_px
    n_cx = (w + cell - 1) // cell
    cell_id = (xy[:, 1] // cell).astype(np.int64) * n_cx + (xy[:, 0] // cell).astype(np.int64)
    strong = score >= config.fast_threshold
    cell_has_strong = np.zeros(int(cell_id.max()) + 1, bool)
    cell_has_strong[cell_id[strong]] = True
    keep = strong | ~cell_has_strong[cell_id]
    return xy[keep], score[keep], angle[keep]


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


class OrbExtractor:
    """Detects and describes ORB keypoints; reusable across frames (holds the OpenCV objects).

    Not thread-safe: one instance per thread.
    """

    def __init__(self, config: OrbConfig) -> None:
        self.config = config
        common = dict(edgeThreshold=config.edge_px, firstLevel=0, WTA_K=2, patchSize=PATCH_SIZE)
        self._detector = cv2.ORB_create(
            nfeatures=50_000,  # no practical limit: the distribution below chooses
            scaleFactor=config.scale_factor,
            nlevels=1,
            scoreType=cv2.ORB_FAST_SCORE,
            fastThreshold=config.fast_min_threshold,
            **common,
        )
        self._describer = cv2.ORB_create(
            nfeatures=max(config.n_features, 1),
            scaleFactor=config.scale_factor,
            nlevels=config.n_levels,
            scoreType=cv2.ORB_FAST_SCORE,
            fastThreshold=config.fast_threshold,
            **common,
        )

    def extract(self, gray: np.ndarray) -> PointFeatures:
        """ORB keypoints of an H×W uint8 image (no depth yet: ``depth_m`` all 0)."""
        c = self.config
        if c.n_features == 0:
            return PointFeatures.empty()
        pyramid = build_pyramid(gray, c.n_levels, c.scale_factor)
        wanted = features_per_level(c.n_features, c.n_levels, c.scale_factor)
        xy_all, score_all, angle_all, octave_all = [], [], [], []
        for level, image in enumerate(pyramid):
            xy, score, angle = _corners(image, c, self._detector)
            keep = distribute(xy, score, int(wanted[level]), image.shape[1], image.shape[0])
            xy_all.append(xy[keep] * c.scale_factor**level)
            score_all.append(score[keep])
            angle_all.append(angle[keep])
            octave_all.append(np.full(keep.shape[0], level, np.int32))
        xy = np.concatenate(xy_all)
        if xy.shape[0] == 0:
            return PointFeatures.empty()
        score, angle, octave = (
            np.concatenate(score_all),
            np.concatenate(angle_all),
            np.concatenate(octave_all),
        )
        size = PATCH_SIZE * c.scale_factor ** octave.astype(np.float64)
        columns = (
            xy[:, 0].tolist(),
            xy[:, 1].tolist(),
            size.tolist(),
            angle.tolist(),
            score.tolist(),
            octave.tolist(),
        )
        cv_kps = [
            cv2.KeyPoint(x, y, sz, a, r, o, i)
            for i, (x, y, sz, a, r, o) in enumerate(zip(*columns, strict=True))
        ]
        cv_kps, descriptors = self._describer.compute(gray, cv_kps)
        if descriptors is None or not cv_kps:
            return PointFeatures.empty()
        kept = np.array([k.class_id for k in cv_kps], np.int64)
        n = kept.shape[0]
        return PointFeatures(
            keypoints_px=xy[kept].astype(np.float32),
            octave=octave[kept],
            response=score[kept],
            angle_deg=angle[kept],
            descriptors=np.ascontiguousarray(descriptors, np.uint8).reshape(n, 32),
            depth_m=np.zeros(n, np.float32),
            points_in_cam=np.zeros((n, 3), np.float32),
        )
