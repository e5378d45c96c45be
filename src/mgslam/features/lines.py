"""Line segments: EDLines (cv2.ximgproc EdgeDrawing) or LSD on an octave pyramid, LBD descriptors.

:class:`LineDetector` returns raw segments per octave (octave pixels); fusion
(:mod:`mgslam.features.fusion`) merges fragments; :func:`select_lines` drops duplicates across
octaves, short segments (T_l) and keeps the N_l longest; :class:`LbdDescriber` computes LBD
descriptors (:func:`mgslam.ops.lbd.lbd_describe`, native) for the final segments on the pyramid
level of their octave, so each fused segment gets a descriptor of its own full extent.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np

from mgslam.config.features import LineConfig
from mgslam.ops.lbd import lbd_describe

log = logging.getLogger(__name__)

# Gaussian blur (sigma, scaled by scale_factor / 2) before each octave's downsampling.
_PYRAMID_SIGMA = 1.0


def octave_pyramid(gray: np.ndarray, n_levels: int, scale_factor: float) -> list[np.ndarray]:
    """Level 0 is ``gray``; level i is ``gray`` shrunk by ``scale_factor**i`` (anti-aliased)."""
    levels = [gray]
    h, w = gray.shape
    for i in range(1, n_levels):
        s = scale_factor**i
        size = (max(round(w / s), 1), max(round(h / s), 1))
        blurred = cv2.GaussianBlur(levels[-1], (5, 5), _PYRAMID_SIGMA * scale_factor / 2)
        levels.append(cv2.resize(blurred, size, interpolation=cv2.INTER_AREA))
    return levels


class LineDetector:
    """Raw segment detection on each octave. Not thread-safe: one instance per thread.

    ``detector`` says which one runs: EDLines unless the config asks for LSD or the OpenCV build
    lacks ``cv2.ximgproc`` (then LSD, with a warning).
    """

    def __init__(self, config: LineConfig) -> None:
        self.config = config
        self._ed = None
        self._lsd = None
        detector = config.detector
        if detector == "edlines" and not hasattr(getattr(cv2, "ximgproc", None), "createEdgeDrawing"):
            log.warning("cv2.ximgproc.EdgeDrawing is not available in this OpenCV build; using LSD for lines")
            detector = "lsd"
        self.detector = detector
        if detector == "edlines":
            self._ed = cv2.ximgproc.createEdgeDrawing()
            params = cv2.ximgproc.EdgeDrawing.Params()
            params.MinLineLength = int(config.detect_min_length_px)
            params.NFAValidation = True
            self._ed.setParams(params)
        else:
            self._lsd = cv2.createLineSegmentDetector(cv2.LSD_REFINE_STD)

    def detect(self, pyramid: list[np.ndarray]) -> list[np.ndarray]:
        """Per octave, K×4 float32 segments (x0, y0, x1, y1) in that octave's pixels."""
        out = []
        for image in pyramid:
            if min(image.shape) < 8:
                out.append(np.zeros((0, 4), np.float32))
                continue
            if self._ed is not None:
                self._ed.detectEdges(image)
                segs = self._ed.detectLines()
            else:
                segs = self._lsd.detect(image)[0]
            segs = np.zeros((0, 4), np.float32) if segs is None else segs.reshape(-1, 4).astype(np.float32)
            length = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
            out.append(segs[length >= self.config.detect_min_length_px])
        return out


def _covered_by(coarse: np.ndarray, fine: np.ndarray, max_dist_px: float) -> np.ndarray:
    """Mask over ``coarse`` (K×4, level-0 px): a ``fine`` segment lies along it, covering half of it."""
    if coarse.shape[0] == 0 or fine.shape[0] == 0:
        return np.zeros(coarse.shape[0], bool)
    dc = coarse[:, 2:4] - coarse[:, 0:2]
    lc = np.maximum(np.hypot(dc[:, 0], dc[:, 1]), 1e-9)
    uc = dc / lc[:, None]
    nc = np.stack([-uc[:, 1], uc[:, 0]], axis=1)
    r0 = fine[None, :, 0:2] - coarse[:, None, 0:2]
    r1 = fine[None, :, 2:4] - coarse[:, None, 0:2]
    near = (np.abs((r0 * nc[:, None]).sum(2)) <= max_dist_px) & (
        np.abs((r1 * nc[:, None]).sum(2)) <= max_dist_px
    )
    s0 = (r0 * uc[:, None]).sum(2)
    s1 = (r1 * uc[:, None]).sum(2)
    overlap = np.minimum(np.maximum(s0, s1), lc[:, None]) - np.maximum(np.minimum(s0, s1), 0.0)
    return np.any(near & (overlap >= 0.5 * lc[:, None]), axis=1)


def select_lines(
    per_octave: list[np.ndarray], config: LineConfig, width: int, height: int
) -> tuple[np.ndarray, np.ndarray]:
    """Final segments: level-0 coordinates, cross-octave duplicates dropped, T_l filter, N_l longest.

    Args:
        per_octave: fused segments per octave in octave pixels.

    Returns:
        (segments K×4 float32 in level-0 pixels, octave K int32), longest first.
    """
    min_len = config.min_length_rel * float(np.hypot(width, height))
    kept_segs: list[np.ndarray] = []
    kept_oct: list[np.ndarray] = []
    finer = np.zeros((0, 4), np.float64)
    for octave, segs in enumerate(per_octave):
        s = segs.astype(np.float64) * config.scale_factor**octave
        length = np.hypot(s[:, 2] - s[:, 0], s[:, 3] - s[:, 1])
        s = s[length >= min_len]
        if octave > 0 and s.shape[0]:
            s = s[~_covered_by(s, finer, config.cross_octave_px * config.scale_factor**octave)]
        kept_segs.append(s)
        kept_oct.append(np.full(s.shape[0], octave, np.int32))
        finer = np.concatenate([finer, s])
    segs = np.concatenate(kept_segs) if kept_segs else np.zeros((0, 4))
    octave = np.concatenate(kept_oct) if kept_oct else np.zeros(0, np.int32)
    length = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    order = np.argsort(-length, kind="stable")[: config.n_lines]
    return segs[order].astype(np.float32), octave[order]


class LbdDescriber:
    """LBD descriptors of given segments, each computed on its octave's pyramid level.

    One native thread: in the Extractor the point thread runs on the other core meanwhile (two
    OpenMP threads measured 0.34 vs 0.60 ms for 60 segments on an idle machine, but 8-20 ms once
    the other core is busy).
    """

    def __init__(self, config: LineConfig) -> None:
        self.config = config

    def describe(
        self, pyramid: list[np.ndarray], segments_px: np.ndarray, octave: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """LBD of K segments (level-0 px) detected on ``octave``.

        Args:
            pyramid: :func:`octave_pyramid` of the frame (level o is the image of octave o).
            segments_px: K×4 float32 (x0, y0, x1, y1) in level-0 pixels.
            octave: K int, the pyramid level of each segment.

        Returns:
            (descriptors K'×32 uint8, kept K' int64 indices into the input): segments LBD cannot
            describe (support region mostly off the image, no gradient) are dropped.
        """
        k = segments_px.shape[0]
        desc = np.zeros((k, 32), np.uint8)
        valid = np.zeros(k, bool)
        scale = float(self.config.scale_factor)
        for o in np.unique(octave):
            idx = np.flatnonzero(octave == o)
            desc[idx], valid[idx], _ = lbd_describe(
                pyramid[o], segments_px[idx] / np.float32(scale**o), band_width=self.config.lbd_band_width
            )
        kept = np.flatnonzero(valid).astype(np.int64)
        return desc[kept], kept
