"""Live Intel RealSense input: ``mgslam run realsense://[SERIAL] --max-frames N`` through
pyrealsense2 (an optional dependency: ``pip install 'mgslam[realsense]'``; only this module
imports it). Untested on hardware: the tests drive it with a fake pyrealsense2 module.

The camera streams colour (rgb8) and depth (z16) at :data:`STREAM_WIDTH` × :data:`STREAM_HEIGHT`,
:data:`STREAM_FPS` Hz; depth is aligned to colour by ``rs.align`` (so the colour intrinsics hold
for both), converted to float32 metres with the device's depth scale. :class:`RealSenseSequence`
is a :class:`~mgslam.datasets.base.Sequence` of ``N`` frames: frame ``i`` is captured when it is
first read (the frames before it that were not read yet are captured on the way), kept in
memory (about 1.5 MB a frame at 640×480: colour and the raw uint16 depth) so
that evaluation and the report can read it again, and the camera is stopped after the last one.
Timestamps are the device's (seconds); frames not captured yet get predicted ones, one frame
period apart. While tracking is busy the camera goes on: librealsense keeps only the newest
frames, so a slow run skips camera frames, which shows as gaps in the timestamps.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from mgslam.datasets.base import Sequence
from mgslam.datasets.undistort import Undistorter
from mgslam.errors import DatasetError
from mgslam.types import Camera, Frame
from mgslam.utils.optional import import_optional, missing_package

logger = logging.getLogger(__name__)

SCHEME = "realsense:"
STREAM_WIDTH, STREAM_HEIGHT, STREAM_FPS = 640, 480, 30
FRAME_TIMEOUT_MS = 5000
MISSING_PYREALSENSE = missing_package("realsense:// input", "pyrealsense2", "realsense")


def is_realsense_uri(path: str | Path) -> bool:
    """``realsense://`` or ``realsense://SERIAL`` (also once a Path has folded the slashes)."""
    return str(path).startswith(SCHEME)


def serial_of(uri: str | Path) -> str | None:
    """The serial number in ``realsense://SERIAL``, or None for ``realsense://`` (any camera)."""
    serial = str(uri)[len(SCHEME):].strip("/")
    return serial or None


def import_pyrealsense2():
    """The ``pyrealsense2`` module, or a :class:`DatasetError` saying how to install it."""
    return import_optional("pyrealsense2", DatasetError, MISSING_PYREALSENSE)


def camera_from_intrinsics(rs, intrinsics) -> Camera:
    """A :class:`Camera` from ``rs.intrinsics`` (``fx fy ppx ppy width height model coeffs``).

    Brown-Conrady coefficients are OpenCV's ``(k1, k2, p1, p2, k3)``; a model OpenCV cannot undo
    (inverse Brown-Conrady, the RealSense colour camera's, or fisheye models) with non-zero
    coefficients is used as a pinhole, with a warning.
    """
    coeffs = tuple(float(c) for c in intrinsics.coeffs)
    distortion = None
    if any(coeffs):
        if intrinsics.model == rs.distortion.brown_conrady:
            distortion = coeffs
        else:
            logger.warning("RealSense distortion model %s is not undistorted; frames are used as a pinhole",
                           intrinsics.model)
    return Camera(float(intrinsics.fx), float(intrinsics.fy), float(intrinsics.ppx), float(intrinsics.ppy),
                  int(intrinsics.width), int(intrinsics.height), distortion)


def images_from_frameset(frames, depth_scale_m: float) -> tuple[np.ndarray, np.ndarray, float]:
    """``(rgb H×W×3 uint8, raw depth H×W uint16, timestamp s)`` of an aligned frameset.

    Args:
        frames: an ``rs.composite_frame`` after ``rs.align(rs.stream.color).process``.
        depth_scale_m: metres per depth unit (only checked here; :meth:`RealSenseSequence._load`
            converts).

    Raises:
        DatasetError: a stream is missing from the frameset or the two images differ in size.
    """
    color, depth = frames.get_color_frame(), frames.get_depth_frame()
    if not color or not depth:
        missing = "colour" if not color else "depth"
        raise DatasetError(f"realsense: a frameset came without its {missing} image")
    rgb = np.array(color.get_data(), dtype=np.uint8, copy=True)
    depth_raw = np.array(depth.get_data(), dtype=np.uint16, copy=True)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[:2] != depth_raw.shape:
        raise DatasetError(
            f"realsense: colour {rgb.shape} and aligned depth {depth_raw.shape} do not match "
            "(expected H×W×3 rgb8 and H×W z16)"
        )
    if not depth_scale_m > 0:
        raise DatasetError(f"realsense: the device reports a depth scale of {depth_scale_m} m per unit")
    return rgb, depth_raw, float(frames.get_timestamp()) / 1000.0


class RealSenseSequence(Sequence):
    """``n_frames`` frames of a running RealSense pipeline (see the module docstring).

    Args:
        pipeline: a started ``rs.pipeline`` (``wait_for_frames(timeout_ms)``, ``stop()``).
        align: ``rs.align(rs.stream.color)`` (``process(frames)``).
        camera: the colour stream's intrinsics; with distortion coefficients the frames are
            undistorted (colour bilinear, depth nearest) and ``camera`` is the undistorted pinhole.
        depth_scale_m: metres per raw depth unit (the depth sensor's ``get_depth_scale()``).
        n_frames: frames to capture.
        serial: the device's serial number (the sequence's name).
    """

    format_name = "realsense"

    def __init__(self, pipeline, align, camera: Camera, depth_scale_m: float, n_frames: int,
                 serial: str) -> None:
        self._undistorter = Undistorter(camera) if camera.distortion is not None else None
        pinhole = self._undistorter.camera if self._undistorter else camera
        super().__init__(Path(f"realsense-{serial}"), pinhole, 1.0 / depth_scale_m)
        self._pipeline = pipeline
        self._align = align
        self._n_frames = int(n_frames)
        self._depth_scale_m = float(depth_scale_m)
        self._captured: list[tuple[np.ndarray, np.ndarray, float] | DatasetError] = []
        self._silent: DatasetError | None = None
        self._running = True

    def __len__(self) -> int:
        return self._n_frames

    @property
    def timestamps(self) -> np.ndarray:
        known: list[float] = []
        for item in self._captured:  # a failed frame gets the time one period after the one before
            after_last = (known[-1] if known else 0.0) + 1 / STREAM_FPS
            known.append(item[2] if isinstance(item, tuple) else after_last)
        start = known[-1] if known else 0.0
        predicted = start + np.arange(1, self._n_frames - len(known) + 1) / STREAM_FPS
        return np.concatenate([np.asarray(known, np.float64), predicted])

    def _load(self, index: int) -> Frame:
        while len(self._captured) <= index:
            self._capture()
        item = self._captured[index]
        if isinstance(item, DatasetError):
            raise item
        rgb, depth_raw, timestamp = item
        frame = Frame(index, timestamp, rgb, depth_raw.astype(np.float32) * np.float32(self._depth_scale_m))
        return frame if self._undistorter is None else self._undistorter.frame(frame)

    def _capture(self) -> None:
        """Captures the next frame into its slot; a frame that fails keeps its slot as the error
        (once the camera has sent nothing for FRAME_TIMEOUT_MS, every later frame fails at once)."""
        try:
            if self._silent is not None:
                raise self._silent
            try:
                frames = self._pipeline.wait_for_frames(FRAME_TIMEOUT_MS)
            except RuntimeError as exc:
                self._silent = DatasetError(f"{self.name}: no frame from the camera within "
                                            f"{FRAME_TIMEOUT_MS / 1000:.0f} s ({exc})")
                raise self._silent from exc
            self._captured.append(images_from_frameset(self._align.process(frames), self._depth_scale_m))
        except DatasetError as exc:
            self._captured.append(exc)
        finally:
            if len(self._captured) == self._n_frames:
                self.close()

    def close(self) -> None:
        """Stops the camera (once); frames already captured stay readable."""
        if self._running:
            self._running = False
            self._pipeline.stop()


def open_realsense(uri: str | Path, n_frames: int | None, rs=None) -> RealSenseSequence:
    """Starts the RealSense camera named by ``uri`` (``realsense://[SERIAL]``) for ``n_frames``.

    Args:
        uri: ``realsense://`` (the only camera connected) or ``realsense://SERIAL``.
        n_frames: frames to capture (``--max-frames``); required.
        rs: the pyrealsense2 module (tests pass a fake); imported when None.

    Raises:
        DatasetError: pyrealsense2 is missing, ``n_frames`` is not given, no camera (or none with
            that serial) is connected, several are and none is named, or the streams cannot start.
    """
    wanted = serial_of(uri)
    uri = f"realsense://{wanted or ''}"  # as the user typed it (a Path folds the slashes)
    if not n_frames:
        raise DatasetError(f"{uri}: a live camera needs --max-frames N, the number of frames to capture "
                           f"({STREAM_FPS} a second)")
    rs = import_pyrealsense2() if rs is None else rs
    serials = [device.get_info(rs.camera_info.serial_number) for device in rs.context().query_devices()]
    if not serials:
        raise DatasetError(f"{uri}: no RealSense camera is connected")
    if wanted is None and len(serials) > 1:
        raise DatasetError(f"{uri}: {len(serials)} RealSense cameras are connected ({', '.join(serials)}); "
                           "name one as realsense://SERIAL")
    if wanted is not None and wanted not in serials:
        raise DatasetError(
            f"{uri}: no RealSense camera with serial {wanted} (connected: {', '.join(serials)})"
        )
    serial = wanted or serials[0]
    config = rs.config()
    config.enable_device(serial)
    config.enable_stream(rs.stream.color, STREAM_WIDTH, STREAM_HEIGHT, rs.format.rgb8, STREAM_FPS)
    config.enable_stream(rs.stream.depth, STREAM_WIDTH, STREAM_HEIGHT, rs.format.z16, STREAM_FPS)
    pipeline = rs.pipeline()
    try:
        profile = pipeline.start(config)
    except RuntimeError as exc:
        raise DatasetError(f"{uri}: the camera {serial} cannot stream {STREAM_WIDTH}×{STREAM_HEIGHT} colour "
                           f"and depth at {STREAM_FPS} Hz ({exc})") from exc
    depth_scale_m = float(profile.get_device().first_depth_sensor().get_depth_scale())
    intrinsics = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
    camera = camera_from_intrinsics(rs, intrinsics)
    logger.info("RealSense %s: %s, %.6f m per depth unit", serial, camera, depth_scale_m)
    return RealSenseSequence(pipeline, rs.align(rs.stream.color), camera, depth_scale_m, n_frames, serial)
