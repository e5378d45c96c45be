"""ICL-NUIM in its TUM-compatible release: ``rgb/N.png``, ``depth/N.png``, ``associations.txt``
(``N depth/N.png N rgb/N.png``) and the ground truth ``*.gt.freiburg`` (``N tx ty tz qx qy qz qw``).

Depth is 5000 units per metre. The "timestamps" are frame numbers; frames are delivered at
N / 30 s (ICL-NUIM renders 30 Hz). ICL-NUIM's camera has fy = -480: its camera y axis points
up. Frames here use the OpenCV camera (fy = +480, y down), so every ground-truth pose is converted
as ``S · T · S`` with ``S = diag(1, -1, 1, 1)``: a proper rotation, in the ICL world mirrored in y.
(With the raw poses, frame-to-frame depth reprojection on office kt0 is off by centimetres; with
the converted ones by 1–2 mm; the tests check this.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mgslam.datasets.file_sequence import FileSequence, FrameFiles, require_folder, resolve_depth_scale
from mgslam.datasets.ground_truth import poses_at, sorted_by_time
from mgslam.datasets.tum import tum_frame_files
from mgslam.errors import DatasetError
from mgslam.io.trajectory import read_tum_trajectory
from mgslam.types import Camera

ICL_DEPTH_SCALE = 5000.0
ICL_RATE_HZ = 30.0
#: ICL-NUIM's published intrinsics are (481.20, -480.0, 319.5, 239.5); this is their OpenCV form.
ICL_CAMERA = Camera(481.20, 480.0, 319.5, 239.5, 640, 480, None)
_FLIP_Y = np.diag([1.0, -1.0, 1.0, 1.0])


def icl_to_opencv(world_from_cam_icl: np.ndarray) -> np.ndarray:
    """ICL-NUIM (y-up camera) poses, one 4×4 or N×4×4, to OpenCV camera poses: ``S · T · S``."""
    return _FLIP_Y @ world_from_cam_icl @ _FLIP_Y


def icl_ground_truth_file(path: Path) -> Path | None:
    """The single ``*.gt.freiburg`` in ``path``, ``None`` when there is none."""
    found = sorted(path.glob("*.gt.freiburg"))
    if len(found) > 1:
        raise DatasetError(
            f"{path}: several ground-truth files ({', '.join(p.name for p in found)}); keep one"
        )
    return found[0] if found else None


def open_icl_nuim(
    path: str | Path,
    *,
    depth_scale: float | None = None,
    camera: Camera | None = None,
    undistort: bool = True,
    strict: bool = False,
) -> FileSequence:
    """Opens an ICL-NUIM TUM-compatible folder (``associations.txt``, ``rgb/``, ``depth/``).

    Args:
        depth_scale: depth units per metre (default 5000).
        camera: OpenCV-convention intrinsics (fy > 0) overriding the ICL-NUIM camera.
        undistort: undistort frames when the camera has distortion coefficients.
        strict: refuse frames listed out of timestamp order or with repeated timestamps instead
            of sorting them (see :class:`FileSequence`).
    """
    path = require_folder(path, "ICL-NUIM")
    if not (path / "associations.txt").is_file():
        raise DatasetError(f"{path / 'associations.txt'}: ICL-NUIM association file not found")
    numbered, _ = tum_frame_files(path)
    files = [FrameFiles(f.timestamp_s / ICL_RATE_HZ, f.rgb, f.depth) for f in numbered]
    gt_file = icl_ground_truth_file(path)
    ground_truth = frame_poses = None
    if gt_file is not None:
        numbers, poses_icl = read_tum_trajectory(gt_file)
        stamps, poses = sorted_by_time(numbers / ICL_RATE_HZ, icl_to_opencv(poses_icl))
        ground_truth = (stamps, poses)
        frame_poses = poses_at(
            stamps, poses, np.array([f.timestamp_s for f in files]), max_dt_s=0.1 / ICL_RATE_HZ
        )
    return FileSequence(
        path,
        format_name="icl-nuim",
        files=files,
        camera=camera or ICL_CAMERA,
        camera_source="the camera override" if camera else "the ICL-NUIM camera (481.2, 480, 319.5, 239.5)",
        depth_scale=resolve_depth_scale(depth_scale, ICL_DEPTH_SCALE),
        timestamp_source=f"associations.txt frame numbers / {ICL_RATE_HZ:g} Hz",
        frame_poses=frame_poses,
        ground_truth=ground_truth,
        undistort=undistort,
        strict=strict,
    )
