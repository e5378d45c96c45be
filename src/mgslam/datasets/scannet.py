"""ScanNet frames as exported by its SensReader: ``color/N.jpg``, ``depth/N.png``, ``pose/N.txt``,
``intrinsic/intrinsic_color.txt`` and ``intrinsic/intrinsic_depth.txt``.

Depth is 1000 units per metre (millimetres). Colour (1296×968 in ScanNet) is resized to the depth
resolution (640×480) when they differ, and the depth intrinsics describe the delivered frames
(``intrinsic_depth.txt``; else ``intrinsic_color.txt`` scaled to the depth size). A pose file with
``-inf`` or NaN entries marks a frame whose ground truth is invalid: that frame has no
``world_from_cam`` and is left out of :meth:`ground_truth`. ScanNet has no timestamps: frame N
is at N / 30 s.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mgslam.datasets.file_sequence import (
    FileSequence,
    FrameFiles,
    require_files,
    require_folder,
    resolve_depth_scale,
)
from mgslam.datasets.imagefiles import read_checked_depth, read_checked_rgb
from mgslam.datasets.numbered import NOMINAL_RATE_HZ, numbered_files, paired_numbers
from mgslam.errors import DatasetError
from mgslam.io.input_file import read_text_file
from mgslam.types import Camera

SCANNET_DEPTH_SCALE = 1000.0


def read_matrix_file(path: Path) -> np.ndarray:
    """A 4×4 matrix written as 16 whitespace-separated numbers (non-finite values are kept)."""
    try:
        values = [float(v) for v in read_text_file(path, "matrix file").split()]
    except ValueError as exc:
        raise DatasetError(f"{path}: not a number ({exc})") from exc
    if len(values) != 16:
        raise DatasetError(f"{path}: expected a 4x4 matrix (16 numbers), got {len(values)} numbers")
    return np.asarray(values, dtype=np.float64).reshape(4, 4)


def _read_pose(path: Path) -> np.ndarray | None:
    pose = read_matrix_file(path)
    return pose if np.all(np.isfinite(pose)) else None


def _scannet_camera(
    intrinsic: Path, depth_size: tuple[int, int], colour_size: tuple[int, int]
) -> tuple[Camera, str]:
    width, height = depth_size
    depth_file, colour_file = intrinsic / "intrinsic_depth.txt", intrinsic / "intrinsic_color.txt"
    if depth_file.is_file():
        K, source, sx, sy = read_matrix_file(depth_file), depth_file, 1.0, 1.0
    elif colour_file.is_file():
        K, source = read_matrix_file(colour_file), colour_file
        sx, sy = width / colour_size[0], height / colour_size[1]
    else:
        raise DatasetError(f"{intrinsic}: neither intrinsic_depth.txt nor intrinsic_color.txt found")
    fx, fy, cx, cy = K[0, 0] * sx, K[1, 1] * sy, (K[0, 2] + 0.5) * sx - 0.5, (K[1, 2] + 0.5) * sy - 0.5
    if not all(math.isfinite(v) for v in (fx, fy, cx, cy)) or fx <= 0 or fy <= 0:
        raise DatasetError(f"{source}: intrinsic matrix has non-positive or non-finite focal lengths")
    note = str(source) if sx == 1.0 and sy == 1.0 else f"{source} scaled to {width}x{height}"
    return Camera(fx, fy, cx, cy, width, height, None), note


def open_scannet(
    path: str | Path,
    *,
    depth_scale: float | None = None,
    camera: Camera | None = None,
    undistort: bool = True,
    strict: bool = False,
) -> FileSequence:
    """Opens an exported ScanNet scene folder (the one holding ``color/`` and ``depth/``).

    Args:
        depth_scale: depth units per metre (default 1000).
        camera: intrinsics of the depth-sized frames, overriding ``intrinsic/``.
        undistort: undistort frames when the camera has distortion coefficients.
        strict: refuse frames listed out of timestamp order or with repeated timestamps instead
            of sorting them (see :class:`FileSequence`).
    """
    path = require_folder(path, "ScanNet scene")
    colour_dir = require_folder(path / "color", "ScanNet colour")
    depth_dir = require_folder(path / "depth", "ScanNet depth")
    colour = numbered_files(colour_dir, r"(\d+)\.(?:jpg|jpeg|png)")
    depth = numbered_files(depth_dir, r"(\d+)\.png")
    numbers = paired_numbers(colour, depth, "colour frames (color/N.jpg)", colour_dir)
    scale = resolve_depth_scale(depth_scale, SCANNET_DEPTH_SCALE)
    if camera is None:
        first = numbers[0]
        depth_h, depth_w = read_checked_depth(depth[first], scale).shape
        colour_h, colour_w = read_checked_rgb(colour[first]).shape[:2]
        camera, camera_source = _scannet_camera(
            require_folder(path / "intrinsic", "ScanNet intrinsic"), (depth_w, depth_h), (colour_w, colour_h)
        )
    else:
        camera_source = "the camera override"
    files = [FrameFiles(n / NOMINAL_RATE_HZ, colour[n], depth[n]) for n in numbers]
    frame_poses = None
    ground_truth = None
    pose_dir = path / "pose"
    if pose_dir.is_dir():
        pose_files = [pose_dir / f"{n}.txt" for n in numbers]
        require_files(pose_files, pose_dir)
        frame_poses = [_read_pose(p) for p in pose_files]
        valid = [i for i, p in enumerate(frame_poses) if p is not None]
        if valid:
            ground_truth = (
                np.array([files[i].timestamp_s for i in valid]),
                np.stack([frame_poses[i] for i in valid]),
            )
    return FileSequence(
        path,
        format_name="scannet",
        files=files,
        camera=camera,
        camera_source=camera_source,
        depth_scale=scale,
        timestamp_source=f"frame number / {NOMINAL_RATE_HZ:g} Hz (ScanNet exports have no timestamps)",
        frame_poses=frame_poses,
        ground_truth=ground_truth,
        undistort=undistort,
        strict=strict,
        resize_rgb_to_depth=True,
    )
