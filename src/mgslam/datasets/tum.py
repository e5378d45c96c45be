"""TUM RGB-D benchmark folders: ``rgb.txt``, ``depth.txt``, optional ``associations.txt`` and
``groundtruth.txt``; depth 5000 units per metre.

Colour and depth are taken from ``associations.txt`` when it exists, otherwise associated by
timestamp (nearest unique pairs within 0.02 s). A frame's timestamp is its colour timestamp; its
ground truth is the mocap trajectory interpolated to that time. The TUM folders ship no
calibration: the published Freiburg 1/2/3 colour calibrations are used when the folder name says
which camera it is (``freiburg1`` / ``fr1`` ...), the ROS default (525, 525, 319.5, 239.5) otherwise.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np

from mgslam.datasets.file_sequence import (
    FileSequence,
    FrameFiles,
    require_files,
    require_folder,
    resolve_depth_scale,
)
from mgslam.datasets.ground_truth import poses_at, sorted_by_time
from mgslam.datasets.lists import read_timestamped_list
from mgslam.errors import DatasetError
from mgslam.io.association import DEFAULT_MAX_DT_S, associate_timestamps
from mgslam.io.trajectory import read_tum_trajectory
from mgslam.types import Camera

logger = logging.getLogger(__name__)

TUM_DEPTH_SCALE = 5000.0

#: Colour calibrations published with the TUM RGB-D benchmark (fx fy cx cy, k1 k2 p1 p2 k3).
TUM_CAMERAS = {
    "freiburg1": Camera(517.3, 516.5, 318.6, 255.3, 640, 480, (0.2624, -0.9531, -0.0054, 0.0026, 1.1633)),
    "freiburg2": Camera(520.9, 521.0, 325.1, 249.7, 640, 480, (0.2312, -0.7849, -0.0033, -0.0001, 0.9172)),
    "freiburg3": Camera(535.4, 539.2, 320.1, 247.6, 640, 480, None),
}
#: The ROS / OpenNI default for Kinect-class sensors, used when the camera is not known.
ROS_DEFAULT_CAMERA = Camera(525.0, 525.0, 319.5, 239.5, 640, 480, None)


def tum_default_camera(path: Path) -> tuple[Camera, str]:
    """The calibration a TUM folder most likely needs, and a note saying why."""
    match = re.search(r"(?:freiburg|fr)([123])(?![0-9])", Path(path).resolve().name.lower())
    if match:
        key = f"freiburg{match.group(1)}"
        return TUM_CAMERAS[key], f"the TUM {key} calibration (from the folder name)"
    return ROS_DEFAULT_CAMERA, "the ROS default Kinect intrinsics (folder name gives no TUM camera)"


def tum_frame_files(path: Path, max_dt_s: float = DEFAULT_MAX_DT_S) -> tuple[list[FrameFiles], str]:
    """The frames of a folder with TUM lists, and the list that defined their timestamps.

    Uses ``associations.txt`` (``t rgb t depth`` or ICL-NUIM's ``t depth t rgb``) when present, else
    associates ``rgb.txt`` with ``depth.txt`` within ``max_dt_s``. Checks that every file exists.
    """
    associations = path / "associations.txt"
    if associations.exists() or associations.is_symlink():
        records = read_timestamped_list(associations, min_columns=4, timestamp_columns=(2,))
        _warn_about_far_pairs(associations, records, max_dt_s)
        depth_first = _is_depth_path(records[0][1][0])
        files = []
        for stamp, (first_file, second_stamp, second_file, *_) in records:
            rgb_stamp, rgb_file, depth_file = (
                (float(second_stamp), second_file, first_file)
                if depth_first
                else (stamp, first_file, second_file)
            )
            files.append(FrameFiles(rgb_stamp, path / rgb_file, path / depth_file))
        require_files([f.rgb for f in files], associations)
        require_files([f.depth for f in files], associations)
        return files, associations.name
    rgb_list, depth_list = path / "rgb.txt", path / "depth.txt"
    rgb = read_timestamped_list(rgb_list)
    depth = read_timestamped_list(depth_list)
    rgb_index, depth_index = associate_timestamps(
        np.array([r[0] for r in rgb]), np.array([d[0] for d in depth]), max_dt_s=max_dt_s
    )
    if len(rgb_index) == 0:
        raise DatasetError(
            f"{rgb_list}: no colour timestamp has a depth timestamp in {depth_list} within {max_dt_s} s"
        )
    if len(rgb_index) < len(rgb):
        logger.info(
            "%s: %d of %d colour frames have no depth within %g s; skipped",
            rgb_list,
            len(rgb) - len(rgb_index),
            len(rgb),
            max_dt_s,
        )
    files = [
        FrameFiles(rgb[i][0], path / rgb[i][1][0], path / depth[j][1][0])
        for i, j in zip(rgb_index, depth_index, strict=True)
    ]
    require_files([f.rgb for f in files], rgb_list)
    require_files([f.depth for f in files], depth_list)
    return files, rgb_list.name


def _warn_about_far_pairs(associations: Path, records: list, max_dt_s: float) -> None:
    """Warns when rows pair colour and depth taken more than ``max_dt_s`` apart (a wrong association)."""
    gaps = np.abs([stamp - float(columns[1]) for stamp, columns in records])
    far = np.flatnonzero(gaps > max_dt_s)
    if len(far):
        worst = int(far[np.argmax(gaps[far])])
        logger.warning(
            "%s: %d of %d rows pair images taken more than %g s apart (largest gap %.3f s, row %d)",
            associations,
            len(far),
            len(records),
            max_dt_s,
            gaps[worst],
            worst + 1,
        )


def _is_depth_path(entry: str) -> bool:
    return "depth" in Path(entry).parts[0].lower()


def tum_ground_truth(
    path: Path, frame_timestamps_s: np.ndarray
) -> tuple[tuple[np.ndarray, np.ndarray] | None, list[np.ndarray | None] | None]:
    """``groundtruth.txt`` (when present) and its poses at the frame timestamps."""
    gt_file = path / "groundtruth.txt"
    if not (gt_file.exists() or gt_file.is_symlink()):
        return None, None
    stamps, poses = sorted_by_time(*read_tum_trajectory(gt_file))
    return (stamps, poses), poses_at(stamps, poses, frame_timestamps_s)


def open_tum(
    path: str | Path,
    *,
    depth_scale: float | None = None,
    camera: Camera | None = None,
    undistort: bool = True,
    strict: bool = False,
) -> FileSequence:
    """Opens a TUM RGB-D folder.

    Args:
        depth_scale: depth units per metre (default 5000).
        camera: intrinsics (and distortion) overriding the TUM default.
        undistort: undistort frames when the camera has distortion coefficients.
        strict: refuse frames listed out of timestamp order or with repeated timestamps instead
            of sorting them (see :class:`FileSequence`).
    """
    path = require_folder(path, "TUM RGB-D")
    files, listing = tum_frame_files(path)
    if camera is None:
        camera, camera_source = tum_default_camera(path)
    else:
        camera_source = "the camera override"
    gt, frame_poses = tum_ground_truth(path, np.array([f.timestamp_s for f in files]))
    return FileSequence(
        path,
        format_name="tum",
        files=files,
        camera=camera,
        camera_source=camera_source,
        depth_scale=resolve_depth_scale(depth_scale, TUM_DEPTH_SCALE),
        timestamp_source=listing,
        frame_poses=frame_poses,
        ground_truth=gt,
        undistort=undistort,
        strict=strict,
    )
