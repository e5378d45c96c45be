"""ORB keypoints on an image pyramid, spread over the image as ORB-SLAM does.

One OpenCV ORB pass with no keypoint limit finds every oriented FAST corner (score and
intensity-centroid orientation over the radius-15 disc) on each level of the pyramid at the low
threshold ``fast_min_threshold``. Per level we then apply ORB-SLAM's threshold fallback — in a
``cell_px`` grid cell holding a corner above ``fast_threshold`` only those strong corners count;
a cell without one (a textureless wall) admits its weak corners — and a spatial distribution:
the level is cut into about as many cells as keypoints wanted and keypoints are taken
round-robin over the cells (every cell's strongest corner first, then every cell's second
strongest, ...), so the strongest poster in the room cannot take all of them. Rotated BRIEF
descriptors are computed by OpenCV's ORB for the chosen keypoints only.
"""

from __future__ import annotations

import cv2
import numpy as np

from mgslam.config.features import OrbConfig
from mgslam.features.types import PointFeatures

PATCH_SIZE = 31
# OpenCV keeps at most this many corners per level; far above what any 640x480 level yields.
_UNLIMITED = 200_000


def features_per_level(n_features: int, n_levels: int, scale_factor: float) -> np.ndarray:
    """How many keypoints each level gets: a geometric share proportional to the level's side."""
    f = 1.0 / scale_factor
    share = f ** np.arange(n_levels)
    counts = np.floor(n_features * share / share.sum()).astype(np.int64)
    counts[0] += n_features - counts.sum()
    return counts


def threshold_fallback(
    xy: np.ndarray, score: np.ndarray, strong_threshold: float, cell_px: int
) -> np.ndarray:
    """Mask of corners kept: in a cell with a corner scoring >= ``strong_threshold`` only those.

    Args:
        xy: K×2 level pixel positions; score: K FAST scores.
    """
    if xy.shape[0] == 0:
        return np.zeros(0, bool)
    cx = (xy[:, 0] // cell_px).astype(np.int64)
    cy = (xy[:, 1] // cell_px).astype(np.int64)
    cell_id = cy * (int(cx.max()) + 1) + cx
    strong = score >= strong_threshold
    cell_has_strong = np.zeros(int(cell_id.max()) + 1, bool)
    cell_has_strong[cell_id[strong]] = True
    return strong | ~cell_has_strong[cell_id]


def distribute(xy: np.ndarray, score: np.ndarray, n_wanted: int, width: float, height: float) -> np.ndarray:
    """Indices (sorted) of at most ``n_wanted`` keypoints spread over a width×height image.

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
    n_cx = int(np.ceil(width / side)) + 1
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
        self._orb = cv2.ORB_create(
            nfeatures=_UNLIMITED,
            scaleFactor=config.scale_factor,
            nlevels=config.n_levels,
            edgeThreshold=config.edge_px,
            firstLevel=0,
            WTA_K=2,
            scoreType=cv2.ORB_FAST_SCORE,
            patchSize=PATCH_SIZE,
            fastThreshold=config.fast_min_threshold,
        )

    def extract(self, gray: np.ndarray) -> PointFeatures:
        """ORB keypoints of an H×W uint8 image (no depth yet: ``depth_m`` all 0)."""
        c = self.config
        if c.n_features == 0 or min(gray.shape) <= 2 * c.edge_px + 1:
            return PointFeatures.empty()
        kps = self._orb.detect(gray)
        if not kps:
            return PointFeatures.empty()
        xy0 = cv2.KeyPoint_convert(kps).astype(np.float64)  # level-0 pixels
        octave = np.array([k.octave for k in kps], np.int32)
        score = np.array([k.response for k in kps], np.float32)
        scale = c.scale_factor ** octave.astype(np.float64)
        xy_level = xy0 / scale[:, None]
        h, w = gray.shape
        wanted = features_per_level(c.n_features, c.n_levels, c.scale_factor)
        chosen = []
        for level in range(c.n_levels):
            idx = np.flatnonzero(octave == level)
            idx = idx[threshold_fallback(xy_level[idx], score[idx], c.fast_threshold, c.cell_px)]
            s = c.scale_factor**level
            keep = distribute(xy_level[idx], score[idx], int(wanted[level]), w / s, h / s)
            chosen.append(idx[keep])
        chosen = np.concatenate(chosen)
        if chosen.shape[0] == 0:
            return PointFeatures.empty()
        selected = [kps[i] for i in chosen.tolist()]
        for i, k in enumerate(selected):
            k.class_id = i
        selected, descriptors = self._orb.compute(gray, selected)
        if descriptors is None or not selected:
            return PointFeatures.empty()
        kept = chosen[np.array([k.class_id for k in selected], np.int64)]
        n = kept.shape[0]
        return PointFeatures(
            keypoints_px=xy0[kept].astype(np.float32),
            octave=octave[kept],
            response=score[kept],
            angle_deg=np.array([kps[i].angle for i in kept.tolist()], np.float32),
            descriptors=np.ascontiguousarray(descriptors, np.uint8).reshape(n, 32),
            depth_m=np.zeros(n, np.float32),
            points_in_cam=np.zeros((n, 3), np.float32),
        )
