"""``mgslam run --rerun FILE.rrd``: a recording of the run for the rerun viewer (rerun-sdk, an
optional dependency: ``pip install 'mgslam[rerun]'``; only this module imports it).

:class:`RerunLogger` is a :class:`~mgslam.pipeline.events.RunObserver`. Its callbacks only queue
references (and, every ``map_every_s`` seconds, copy the map in the mapping thread's callback,
where the mapper's lock is free); its own thread converts and logs them, so tracking never waits
for the encoder. Every event is logged, none dropped; the recording is written to a hidden
``.NAME.partial`` beside the file and renamed to ``FILE.rrd`` when the run ends (Ctrl-C included).

Entities (world = the first camera's frame, OpenCV axes, metres), on the ``frame`` timeline
(frame index) and ``sensor_time`` (the frame's timestamp, seconds):

- ``world/camera``: Transform3D ``world_from_cam`` of every frame; ``world/camera/image``: its
  Pinhole; ``.../rgb`` (JPEG) and ``.../depth`` (uint16 mm) every ``images_every`` frames;
  ``.../points`` (tracked keypoints, green) and ``.../lines`` (fused segments, magenta).
- ``world/trajectory``: the path so far (LineStrips3D); ``world/keyframes/kf_NNNNN``: each
  keyframe's pose and pinhole where it was made.
- ``world/map``: GaussianSplats3D snapshots of the Gaussian map (the last one after refinement).
- ``tracking/point_inliers``, ``tracking/line_inliers``, ``tracking/ms``: Scalars per frame;
  ``tracking/state``: a TextLog line whenever the tracking state changes.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np

from mgslam.config.rerun_log import RerunConfig
from mgslam.errors import MgslamError
from mgslam.io.ply_gaussians import GaussianArrays, sh_dc_to_rgb
from mgslam.pipeline.events import FrameTracked, MapThrottle, MapUpdated, RunObserver
from mgslam.types import Camera
from mgslam.utils.optional import import_optional, missing_package

logger = logging.getLogger(__name__)

MISSING_RERUN = missing_package("--rerun", "rerun-sdk (Python >= 3.11)", "rerun")
POINTS_RGB = (40, 220, 60)
LINES_RGB = (230, 40, 200)
_STOP = object()


class RerunError(MgslamError):
    """The rerun recording cannot be made: rerun-sdk is missing or the file cannot be written."""


def import_rerun():
    """The ``rerun`` module, or a :class:`RerunError` saying how to install it."""
    return import_optional("rerun", RerunError, MISSING_RERUN)


def partial_path(path: Path) -> Path:
    """Where the recording is written until the run ends: ``.NAME.partial`` beside ``path``."""
    return path.with_name(f".{path.name}.partial")


class RerunLogger(RunObserver):
    """Logs a running SLAM system into an .rrd file (see the module docstring).

    Args:
        path: the .rrd file to write (its folder must exist).
        camera: the sequence's intrinsics (the pinhole logged with each frame).
        config: what to log and how often.
        name: the recording's name (the sequence's).

    Attributes:
        logged: counts of what was logged: ``frames``, ``images``, ``keyframes``, ``maps``.
        cpu_s: CPU time the logging thread spent converting and logging (seconds).
    """

    def __init__(self, path: Path, camera: Camera, config: RerunConfig, name: str = "mgslam") -> None:
        self.rr = import_rerun()
        self.path = Path(path)
        self.camera = camera
        self.config = config
        self.logged: Counter[str] = Counter()
        self.cpu_s = 0.0
        self._partial = partial_path(self.path)
        self._rec = self.rr.RecordingStream("mgslam")
        self._rec.set_log_time_enabled(False)  # the frame and sensor_time timelines say when
        try:
            self._rec.save(self._partial)
        except Exception as exc:
            raise RerunError(f"{self.path}: cannot write the rerun recording ({exc})") from exc
        self._rec.send_recording_name(name)
        self._rec.log("world", self.rr.ViewCoordinates.RDF, static=True)
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._positions: list[np.ndarray] = []
        self._state = ""
        self._last_frame = 0
        self._last_time_s = 0.0
        self._map_throttle = MapThrottle(config.map_every_s)
        self._closed = False
        self._thread = threading.Thread(target=self._loop, name="mgslam-rerun", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ RunObserver (callers' threads)
    def frame_tracked(self, event: FrameTracked) -> None:
        self._queue.put(event)

    def map_updated(self, event: MapUpdated) -> None:
        arrays = self._map_throttle.take(event)
        if arrays is not None:
            self._queue.put(arrays)

    def run_finished(self) -> None:
        """Logs what is still queued, then finishes the file (FILE.rrd appears)."""
        self.close()

    def close(self) -> None:
        """Stops the logging thread after the queued events, flushes and renames the recording."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(_STOP)
        self._thread.join()
        self._rec.flush()
        self._rec.disconnect()
        os.replace(self._partial, self.path)

    # ------------------------------------------------------------------------- logging thread
    def _loop(self) -> None:
        while (item := self._queue.get()) is not _STOP:
            start = time.thread_time()
            try:
                if isinstance(item, FrameTracked):
                    self._log_frame(item)
                else:
                    self._log_map(item)
            except Exception:  # a failure to log must never stop the run
                logger.exception("rerun: logging failed")
            self.cpu_s += time.thread_time() - start

    def _set_time(self, frame_index: int, time_s: float) -> None:
        self._rec.set_time("frame", sequence=frame_index)
        self._rec.set_time("sensor_time", duration=time_s)

    def _log_frame(self, event: FrameTracked) -> None:
        rr, rec, result = self.rr, self._rec, event.result
        self._last_frame, self._last_time_s = event.frame_index, float(event.frame.timestamp)
        self._set_time(self._last_frame, self._last_time_s)
        rec.log("world/camera", _transform(rr, result.world_from_cam))
        rec.log("world/camera/image", _pinhole(rr, self.camera))
        if event.frame_index % self.config.images_every == 0:
            self._log_images(event)
        points = _or_empty(result.tracked_points_px, 2)
        rec.log("world/camera/image/points", rr.Points2D(points, colors=POINTS_RGB, radii=2.0))
        segments = _or_empty(result.line_segments_px, 4).reshape(-1, 2, 2)
        rec.log("world/camera/image/lines", rr.LineStrips2D(segments, colors=LINES_RGB))
        self._positions.append(np.asarray(result.world_from_cam[:3, 3], np.float32))
        rec.log("world/trajectory", rr.LineStrips3D([np.stack(self._positions)], colors=(255, 200, 0)))
        if result.is_keyframe:
            entity = f"world/keyframes/kf_{result.keyframe_id:05d}"
            rec.log(entity, _transform(rr, result.world_from_cam))
            rec.log(f"{entity}/image", _pinhole(rr, self.camera, image_plane_m=0.1))
            self.logged["keyframes"] += 1
        rec.log("tracking/point_inliers", rr.Scalars(float(result.n_point_inliers)))
        rec.log("tracking/line_inliers", rr.Scalars(float(result.n_line_inliers)))
        rec.log("tracking/ms", rr.Scalars(float(result.timings_ms.get("total", np.nan))))
        if result.state != self._state:
            rec.log("tracking/state", rr.TextLog(f"frame {event.frame_index}: {result.state}"))
            self._state = result.state
        self.logged["frames"] += 1

    def _log_images(self, event: FrameTracked) -> None:
        rr, rec = self.rr, self._rec
        image = rr.Image(event.frame.rgb)
        if self.config.jpeg_quality:
            image = image.compress(jpeg_quality=self.config.jpeg_quality)
        rec.log("world/camera/image/rgb", image)
        if self.config.depth:
            depth_mm = np.clip(np.nan_to_num(event.frame.depth) * 1000.0 + 0.5, 0, 65535).astype(np.uint16)
            rec.log("world/camera/image/depth", rr.DepthImage(depth_mm, meter=1000.0))
        self.logged["images"] += 1

    def _log_map(self, arrays: GaussianArrays) -> None:
        self._set_time(self._last_frame, self._last_time_s)
        self._rec.log("world/map", gaussian_splats(self.rr, arrays))
        self.logged["maps"] += 1


def _or_empty(values: np.ndarray | None, width: int) -> np.ndarray:
    """``values``, or a 0×width float32 array for None (a lost frame)."""
    return np.zeros((0, width), np.float32) if values is None else values


def _transform(rr, world_from_cam: np.ndarray):
    return rr.Transform3D(translation=world_from_cam[:3, 3], mat3x3=world_from_cam[:3, :3])


def _pinhole(rr, camera: Camera, image_plane_m: float | None = None):
    return rr.Pinhole(image_from_camera=camera.K, resolution=[camera.width, camera.height],
                      camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=image_plane_m)


def gaussian_splats(rr, arrays: GaussianArrays):
    """``rr.GaussianSplats3D`` of a map: standard deviations from log-scales, unit xyzw quaternions,
    RGBA colours from SH DC (clamped) and the opacity (sigmoid of the logit)."""
    quats = arrays.quats_xyzw.astype(np.float64)
    quats /= np.maximum(np.linalg.norm(quats, axis=1, keepdims=True), 1e-12)
    opacity = 1.0 / (1.0 + np.exp(-arrays.opacity_logits.astype(np.float64)))
    rgba = np.column_stack([np.clip(sh_dc_to_rgb(arrays.sh_dc), 0.0, 1.0), opacity]).astype(np.float32)
    return rr.GaussianSplats3D(
        arrays.means, scales=np.exp(arrays.log_scales), quaternions=quats.astype(np.float32), colors=rgba
    )
