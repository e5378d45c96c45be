"""A :class:`Sequence` over per-frame image files: the part every file-based loader shares.

A format module finds the files, the camera, the depth scale and the ground truth; this class
checks them once when the sequence is opened (listed files exist, the first frame decodes, depth
and colour sizes agree, the intrinsics fit the image, the depth scale gives plausible metres) and
checks every frame again when it is read.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mgslam.datasets.base import Sequence
from mgslam.datasets.calibration import check_camera_fits
from mgslam.datasets.frame_order import timestamp_order
from mgslam.datasets.imagefiles import read_checked_depth, read_checked_labels, read_checked_rgb
from mgslam.datasets.undistort import Undistorter
from mgslam.errors import ConfigError, DatasetError
from mgslam.types import SEMANTIC_CLASSES, Camera, Frame

logger = logging.getLogger(__name__)

#: Median depth of the first frame outside this range (metres) means a wrong depth scale.
PLAUSIBLE_MEDIAN_DEPTH_M = (0.05, 50.0)
#: How many missing files an error message names.
_MISSING_SHOWN = 3
_MAX_LABEL = max(SEMANTIC_CLASSES.values())


@dataclass(frozen=True)
class FrameFiles:
    """The files of one frame.

    Attributes:
        timestamp_s: the frame's time, seconds.
        rgb: colour image path.
        depth: depth image path (registered to the colour image).
        semantics: label image path (:data:`~mgslam.types.SEMANTIC_CLASSES` ids) or ``None``.
    """

    timestamp_s: float
    rgb: Path
    depth: Path
    semantics: Path | None = None


def require_folder(path: Path, what: str) -> Path:
    """``path`` as a :class:`Path`, or a :class:`DatasetError` when it is not a folder."""
    path = Path(path)
    if path.is_symlink() and not path.exists():
        raise DatasetError(f"{path}: {what} folder is a broken or looping symbolic link")
    if not path.exists():
        raise DatasetError(f"{path}: {what} folder not found")
    if not path.is_dir():
        raise DatasetError(f"{path}: expected a {what} folder, found a file")
    return path


def _is_file(path: Path) -> bool:
    """``path.is_file()``, and False where the OS refuses the name itself (too long, for one)."""
    try:
        return path.is_file()
    except OSError:
        return False


def require_files(paths: Iterable[Path], listed_in: Path | str) -> None:
    """Raises one :class:`DatasetError` naming ``listed_in`` and the first missing files."""
    paths = list(paths)
    missing = [p for p in paths if not _is_file(p)]
    if missing:
        shown = ", ".join(str(p) for p in missing[:_MISSING_SHOWN])
        more = f" and {len(missing) - _MISSING_SHOWN} more" if len(missing) > _MISSING_SHOWN else ""
        raise DatasetError(
            f"{listed_in}: {len(missing)} of {len(paths)} listed files are missing: {shown}{more}"
        )


def resolve_depth_scale(override: float | None, default: float) -> float:
    """The depth-scale override when given (checked), else ``default``."""
    if override is None:
        return float(default)
    value = float(override)
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(
            f"depth scale override must be a positive number of units per metre, got {override}"
        )
    return value


class FileSequence(Sequence):
    """Frames read lazily from image files.

    Frames are delivered in increasing timestamp order (see
    :func:`~mgslam.datasets.frame_order.timestamp_order`; ``strict`` refuses a list out of order or
    with repeated timestamps instead of sorting it).

    Attributes (beyond :class:`Sequence`):
        raw_camera: the calibration of the stored images (with distortion, if any).
        camera_source: where the intrinsics came from ("intrinsics.json", "the camera override", ...).
        timestamp_source: where the timestamps came from (files, or "frame index / 30 Hz").
        undistorting: whether frames are undistorted on reading.
        files: the per-frame :class:`FrameFiles`.
    """

    def __init__(
        self,
        path: Path,
        *,
        format_name: str,
        files: list[FrameFiles],
        camera: Camera,
        camera_source: str,
        depth_scale: float,
        timestamp_source: str,
        frame_poses: list[np.ndarray | None] | None = None,
        ground_truth: tuple[np.ndarray, np.ndarray] | None = None,
        undistort: bool = True,
        resize_rgb_to_depth: bool = False,
        strict: bool = False,
    ) -> None:
        if not files:
            raise DatasetError(f"{path}: the sequence has no frames")
        if frame_poses is not None and len(frame_poses) != len(files):
            raise DatasetError(f"{path}: {len(frame_poses)} ground-truth poses for {len(files)} frames")
        order = timestamp_order(
            [f.timestamp_s for f in files], f"{path} ({timestamp_source})", strict=strict
        )
        files = [files[i] for i in order]
        frame_poses = None if frame_poses is None else [frame_poses[i] for i in order]
        self._undistorter = Undistorter(camera) if undistort and camera.distortion is not None else None
        super().__init__(path, self._undistorter.camera if self._undistorter else camera, depth_scale)
        self.format_name = format_name
        self.raw_camera = camera
        self.camera_source = camera_source
        self.timestamp_source = timestamp_source
        self.undistorting = self._undistorter is not None
        self.files = files
        self._frame_poses = frame_poses
        self._ground_truth = ground_truth
        self._resize_rgb_to_depth = resize_rgb_to_depth
        self._timestamps = np.array([f.timestamp_s for f in files], dtype=np.float64)
        self._check_depth_scale(self._load(0))

    def __len__(self) -> int:
        return len(self.files)

    @property
    def timestamps(self) -> np.ndarray:
        return self._timestamps.copy()

    @property
    def has_semantics(self) -> bool:
        return self.files[0].semantics is not None

    def ground_truth(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self._ground_truth is None:
            return None
        stamps, poses = self._ground_truth
        return stamps.copy(), poses.copy()

    def frames_with_ground_truth(self) -> int:
        """How many frames carry a ground-truth pose."""
        return 0 if self._frame_poses is None else sum(p is not None for p in self._frame_poses)

    def _load(self, index: int) -> Frame:
        files = self.files[index]
        rgb = read_checked_rgb(files.rgb)
        depth = read_checked_depth(files.depth, self.depth_scale)
        height, width = depth.shape
        if self._resize_rgb_to_depth and rgb.shape[:2] != depth.shape:
            rgb = cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)
        if rgb.shape[:2] != depth.shape:
            raise DatasetError(
                f"{files.depth}: depth image is {width}x{height} but the colour image {files.rgb} is "
                f"{rgb.shape[1]}x{rgb.shape[0]}"
            )
        check_camera_fits(self.raw_camera, height, width, self.camera_source, files.rgb)
        semantics = None
        if files.semantics is not None:
            semantics = read_checked_labels(files.semantics)
            if semantics.shape != depth.shape:
                raise DatasetError(
                    f"{files.semantics}: label image is {semantics.shape[1]}x{semantics.shape[0]} but the "
                    f"colour image {files.rgb} is {width}x{height}"
                )
            if int(semantics.max()) > _MAX_LABEL:
                raise DatasetError(
                    f"{files.semantics}: label image has class id {int(semantics.max())}; "
                    f"known ids are 0..{_MAX_LABEL} ({', '.join(SEMANTIC_CLASSES)})"
                )
        pose = None if self._frame_poses is None else self._frame_poses[index]
        frame = Frame(
            index=index,
            timestamp=float(self._timestamps[index]),
            rgb=rgb,
            depth=depth,
            world_from_cam=None if pose is None else pose.copy(),
            semantics=semantics,
            extras={"rgb_path": files.rgb, "depth_path": files.depth},
        )
        return frame if self._undistorter is None else self._undistorter.frame(frame)

    def _check_depth_scale(self, frame: Frame) -> None:
        valid = frame.depth[frame.depth > 0]
        if valid.size == 0:
            logger.warning("%s: the first depth image has no valid pixels", self.files[0].depth)
            return
        median = float(np.median(valid))
        low, high = PLAUSIBLE_MEDIAN_DEPTH_M
        if not low <= median <= high:
            raise DatasetError(
                f"{self.files[0].depth}: median depth is {median:.4g} m with depth scale "
                f"{self.depth_scale:g} units per metre, outside {low:g}..{high:g} m; "
                "the depth scale looks wrong (override it)"
            )
