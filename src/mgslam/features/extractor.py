"""The per-frame feature pipeline: input checks, points and lines in two threads, depth association.

The point job (ORB pyramid → keypoints → depth, in the caller's thread) and the line job
(octave pyramid → EDLines → fusion → selection → LBD, on a one-worker ThreadPoolExecutor owned by
the :class:`Extractor`) run concurrently; OpenCV releases the GIL inside its kernels, so on two
cores they overlap. The line job (the longer one) publishes its selected segments through a
Future before computing their LBD descriptors, so that the caller's thread fits their 3D lines
meanwhile.
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor

import cv2
import numpy as np

from mgslam.config.features import FeatureConfig
from mgslam.features.depth import associate_point_depth, lift_lines
from mgslam.features.fusion import fuse_segments
from mgslam.features.lines import LbdDescriber, LineDetector, octave_pyramid, select_lines
from mgslam.features.orb import OrbExtractor
from mgslam.features.types import FeatureInputError, FrameFeatures, LineFeatures, PointFeatures
from mgslam.types import Camera


def to_gray(rgb: np.ndarray) -> np.ndarray:
    """H×W×3 uint8 RGB → H×W uint8 grey, with a :class:`FeatureInputError` for anything else."""
    rgb = np.asarray(rgb)
    if rgb.size == 0:
        raise FeatureInputError(f"feature extraction: the colour image is empty (shape {rgb.shape})")
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise FeatureInputError(
            f"feature extraction: expected an H×W×3 RGB image, got shape {rgb.shape} "
            "(convert single-channel images to RGB first)"
        )
    if rgb.dtype != np.uint8:
        raise FeatureInputError(f"feature extraction: expected a uint8 RGB image, got {rgb.dtype}")
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)


def check_depth(depth_m: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray | None:
    """Validates an H×W float depth map (metres, 0 = invalid); NaN/inf/negative become 0."""
    if depth_m is None:
        return None
    depth = np.asarray(depth_m)
    if depth.shape != shape:
        raise FeatureInputError(
            f"feature extraction: depth map shape {depth.shape} does not match the image {shape}"
        )
    if not np.issubdtype(depth.dtype, np.floating):
        raise FeatureInputError(
            f"feature extraction: depth must be float metres, got {depth.dtype} "
            "(divide raw depth by its depth scale)"
        )
    depth = depth.astype(np.float32, copy=False)
    bad = ~np.isfinite(depth) | (depth < 0)
    if bad.any():
        depth = np.where(bad, np.float32(0), depth)
    return depth


class Extractor:
    """Extracts :class:`FrameFeatures` from RGB-D frames; reuse one per camera stream.

    Owns a one-worker thread pool for the line job (when ``config.threaded`` and lines are
    enabled; the points run in the caller's thread); call :meth:`close` or use it as a context
    manager. One frame at a time (``extract`` is serialised by a lock).
    """

    def __init__(self, config: FeatureConfig | None = None) -> None:
        self.config = config or FeatureConfig()
        if self.config.opencv_threads >= 0:
            cv2.setNumThreads(self.config.opencv_threads)
        self._orb = OrbExtractor(self.config.orb)
        self._line_detector = LineDetector(self.config.lines)
        self._lbd = LbdDescriber(self.config.lines)
        self._pool = (
            ThreadPoolExecutor(max_workers=1, thread_name_prefix="mgslam-lines")
            if self.config.threaded and self.config.use_lines
            else None
        )
        self._lock = threading.Lock()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __enter__(self) -> Extractor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _points(
        self, gray: np.ndarray, depth: np.ndarray | None, camera: Camera, timings: dict
    ) -> PointFeatures:
        cpu0 = time.thread_time()
        t0 = time.perf_counter()
        points = self._orb.extract(gray)
        t1 = time.perf_counter()
        if depth is not None:
            associate_point_depth(points, depth, camera, self.config.depth)
        t2 = time.perf_counter()
        timings["points"] = (t1 - t0) * 1e3
        timings["point_depth"] = (t2 - t1) * 1e3
        timings["points_cpu"] = (time.thread_time() - cpu0) * 1e3
        return points

    def _line_job(self, gray: np.ndarray, timings: dict, segments: Future) -> tuple[np.ndarray, np.ndarray]:
        """Detection and fusion on every octave, selection, LBD.

        Publishes the selected (segments K×4 level-0 px, octave K) on ``segments`` before the
        descriptors, and returns (descriptors K'×32 uint8, indices of the K' segments LBD kept).
        """
        c = self.config.lines
        cpu0 = time.thread_time()
        try:
            t0 = time.perf_counter()
            pyramid = octave_pyramid(gray, c.n_levels, c.scale_factor)
            raw = self._line_detector.detect(pyramid)
            t1 = time.perf_counter()
            fused = [fuse_segments(s, self.config.fusion) for s in raw]
            segs, octave = select_lines(fused, c, gray.shape[1], gray.shape[0])
            t2 = time.perf_counter()
        except BaseException as exc:
            segments.set_exception(exc)
            raise
        segments.set_result((segs, octave))
        desc, kept = self._lbd.describe(pyramid, segs, octave)
        t3 = time.perf_counter()
        timings.update(
            line_detect=(t1 - t0) * 1e3,
            line_fusion=(t2 - t1) * 1e3,
            line_describe=(t3 - t2) * 1e3,
            lines_2d_cpu=(time.thread_time() - cpu0) * 1e3,
            n_raw_lines=float(sum(len(s) for s in raw)),
        )
        return desc, kept

    def extract(self, rgb: np.ndarray, depth_m: np.ndarray | None, camera: Camera) -> FrameFeatures:
        """Points (and lines) of one frame, with 3D from ``depth_m`` when given.

        Args:
            rgb: H×W×3 uint8 RGB image (undistorted, as seen through ``camera``).
            depth_m: H×W float32 metres registered to ``rgb``, 0 = invalid; ``None`` = no depth.
            camera: pinhole intrinsics of ``rgb`` (its size must match the image).

        Raises:
            FeatureInputError: empty, non-RGB or non-uint8 image, a depth map of another size or
                type, or a camera whose size differs from the image.
        """
        gray = to_gray(rgb)
        h, w = gray.shape
        if (camera.width, camera.height) != (w, h):
            raise FeatureInputError(
                f"feature extraction: camera is {camera.width}x{camera.height} but the image is {w}x{h}"
            )
        c = self.config
        point_timings: dict = {}
        line_timings: dict = {}
        with self._lock:
            t0 = time.perf_counter()
            segments: Future = Future()  # (segments K×4, octave K) selected by the line job
            threaded = c.use_lines and self._pool is not None
            job = self._pool.submit(self._line_job, gray, line_timings, segments) if threaded else Future()
            try:
                depth = check_depth(depth_m, (h, w))
                points = self._points(gray, depth, camera, point_timings)
            except BaseException:
                if threaded:
                    job.exception()  # let the line job finish before the error propagates
                raise
            if not c.use_lines:
                segments.set_result((np.zeros((0, 4), np.float32), np.zeros(0, np.int32)))
                job.set_result((np.zeros((0, 32), np.uint8), np.zeros(0, np.int64)))
            elif not threaded:
                job.set_result(self._line_job(gray, line_timings, segments))
            segs, octave = segments.result()
            # Lift the segments here while the line thread computes their LBD descriptors.
            lines = LineFeatures.from_segments(segs, octave, np.zeros((len(segs), 32), np.uint8))
            cpu1 = time.thread_time()
            t1 = time.perf_counter()
            if depth is not None:
                lift_lines(lines, depth, camera, c.depth)
            line_timings["line_depth"] = (time.perf_counter() - t1) * 1e3
            line_timings["line_depth_cpu"] = (time.thread_time() - cpu1) * 1e3
            desc, kept = job.result()
            lines = lines.subset(kept)
            lines.descriptors = desc
            total_ms = (time.perf_counter() - t0) * 1e3
        timings = {**point_timings, **line_timings, "total": total_ms}
        return FrameFeatures(
            points=points,
            lines=lines,
            width=w,
            height=h,
            point_scale_factors=(c.orb.scale_factor ** np.arange(c.orb.n_levels)).astype(np.float32),
            line_scale_factors=(float(c.lines.scale_factor) ** np.arange(c.lines.n_levels)).astype(
                np.float32
            ),
            timings_ms=timings,
        )


def extract(
    rgb: np.ndarray, depth_m: np.ndarray | None, camera: Camera, config: FeatureConfig | None = None
) -> FrameFeatures:
    """One-shot :meth:`Extractor.extract` (creates and closes an Extractor; use one for streams)."""
    with Extractor(config) as extractor:
        return extractor.extract(rgb, depth_m, camera)
