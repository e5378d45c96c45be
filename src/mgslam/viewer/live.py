"""``mgslam run --viewer``: the map, the current frame with its tracked points and lines, and the
trajectory growing, while the run goes on.

:class:`LiveViewer` is a :class:`~mgslam.pipeline.events.RunObserver`. Its frame callback only
stores references under a lock and wakes its own drawing thread, which redraws at most
``frame_rate_hz`` times a second (the current frame, the camera, the trajectory, the new
keyframes' frusta); frames that arrive between two redraws are not drawn, and tracking never
waits for the browser. The Gaussian map is copied at most every ``map_every_s`` seconds (and once
at the end) in the mapping thread's callback, between two keyframes, where the mapper's lock is
free (a copy of 100k Gaussians takes milliseconds; waiting for the lock from the drawing thread
would stall it for a whole keyframe), then converted and sent by the drawing thread. Keyframe
frusta stay where the keyframes were first placed (later bundle adjustment moves are not redrawn).
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter

import numpy as np

from mgslam.config.viewer import ViewerConfig
from mgslam.io.ply_gaussians import GaussianArrays
from mgslam.pipeline.events import FrameTracked, MapThrottle, MapUpdated, RunObserver
from mgslam.types import Camera
from mgslam.viewer.overlay import tracking_overlay
from mgslam.viewer.scene import CURRENT_RGB, draw_frustum, draw_path, draw_splats, frame_view
from mgslam.viewer.scene_files import thumbnail
from mgslam.viewer.splats import splats_from_arrays

logger = logging.getLogger(__name__)


class LiveViewer(RunObserver):
    """Draws a running SLAM system into a viser server (see the module docstring).

    Args:
        server: a started ``viser.ViserServer`` (:func:`mgslam.viewer.server.start_server`).
        camera: the sequence's intrinsics (frusta shapes).
        config: redraw rates and sizes.

    Attributes:
        drawn: counts of what reached the browser: ``frames``, ``keyframes``, ``maps``.
    """

    def __init__(self, server, camera: Camera, config: ViewerConfig) -> None:
        self.server = server
        self.camera = camera
        self.config = config
        self.drawn: Counter[str] = Counter()
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._frame: FrameTracked | None = None
        self._poses: list[np.ndarray] = []
        self._new_keyframes: list[tuple[np.ndarray, np.ndarray]] = []
        self._map: GaussianArrays | None = None
        self._map_throttle = MapThrottle(config.map_every_s)
        self._framed = False
        self._status = server.gui.add_markdown("waiting for the first frame")
        blank = np.zeros((round(config.image_width_px * camera.height / camera.width),
                          config.image_width_px, 3), np.uint8)
        self._image = server.gui.add_image(blank, label="current frame: tracked points and lines")
        self._thread = threading.Thread(target=self._loop, name="mgslam-viewer", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ RunObserver (callers' threads)
    def frame_tracked(self, event: FrameTracked) -> None:
        with self._lock:
            self._frame = event
            self._poses.append(event.result.world_from_cam)
            if event.result.is_keyframe:
                self._new_keyframes.append((event.result.world_from_cam, event.frame.rgb))
        self._wake.set()

    def map_updated(self, event: MapUpdated) -> None:
        arrays = self._map_throttle.take(event)
        if arrays is None:
            return
        with self._lock:
            self._map = arrays
        self._wake.set()

    def run_finished(self) -> None:
        """Draws what is still pending (the final map included) before returning."""
        self._stop.set()
        self._wake.set()
        self._thread.join()
        self._draw_safely()

    def close(self) -> None:
        """Stops drawing and the server."""
        if self._thread.is_alive():
            self._stop.set()
            self._wake.set()
            self._thread.join()
        self.server.stop()

    # ------------------------------------------------------------------------- drawing thread
    def _loop(self) -> None:
        period = 1.0 / self.config.frame_rate_hz
        while not self._stop.is_set():
            self._wake.wait()
            self._wake.clear()
            if self._stop.is_set():
                return
            start = time.perf_counter()
            self._draw_safely()
            self._stop.wait(max(0.0, period - (time.perf_counter() - start)))

    def _draw_safely(self) -> None:
        try:
            self._draw_pending()
        except Exception:  # a failure to draw must never stop the run
            logger.exception("live viewer: drawing failed")

    def _draw_pending(self) -> None:
        with self._lock:
            frame, self._frame = self._frame, None
            keyframes, self._new_keyframes = self._new_keyframes, []
            poses = list(self._poses)
            arrays, self._map = self._map, None
        scene = self.server.scene
        for pose, rgb in keyframes:
            image = thumbnail(rgb, self.config.image_width_px // 2)
            draw_frustum(scene, f"/keyframes/{self.drawn['keyframes']:05d}", pose, self.camera,
                         image=image, scale_m=self.config.frustum_scale_m)
            self.drawn["keyframes"] += 1
        if frame is not None:
            self._draw_frame(frame, poses)
        if arrays is not None and len(arrays):
            draw_splats(scene, "/map", splats_from_arrays(arrays))
            self.drawn["maps"] += 1

    def _draw_frame(self, event: FrameTracked, poses: list[np.ndarray]) -> None:
        result = event.result
        if not self._framed:
            frame_view(self.server, np.asarray(poses[:1]), None)
            self._framed = True
        with self.server.atomic():
            self._image.image = tracking_overlay(
                event.frame.rgb, result.tracked_points_px, result.line_segments_px, self.config.image_width_px
            )
            draw_frustum(self.server.scene, "/current", result.world_from_cam, self.camera,
                         rgb=CURRENT_RGB, scale_m=1.5 * self.config.frustum_scale_m)
            draw_path(self.server.scene, "/trajectory", np.asarray(poses))
            n_points = 0 if result.tracked_points_px is None else len(result.tracked_points_px)
            n_lines = 0 if result.line_segments_px is None else len(result.line_segments_px)
            self._status.content = (
                f"frame {event.frame_index} ({result.state}), {event.n_keyframes} keyframes  \n"
                f"{n_points} tracked points, {n_lines} lines"
            )
        self.drawn["frames"] += 1
