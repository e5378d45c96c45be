"""Replica in the NICE-SLAM layout: ``results/frameNNNNNN.jpg``, ``results/depthNNNNNN.png``,
``traj.txt`` (one row-major 4×4 camera-to-world per line, row N for frame N).

Depth is 6553.5 units per metre. The intrinsics come from ``cam_params.json``
(``{"camera": {"w", "h", "fx", "fy", "cx", "cy", "scale"}}``, in the scene folder or its parent, as
the NICE-SLAM download has it), else the NICE-SLAM Replica camera (600, 600, 599.5, 339.5; 1200×680).
Replica has no timestamps: frame N is at N / 30 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mgslam.datasets.calibration import camera_from_mapping, parse_calibration_text
from mgslam.datasets.file_sequence import FileSequence, FrameFiles, require_folder, resolve_depth_scale
from mgslam.datasets.numbered import NOMINAL_RATE_HZ, numbered_files, paired_numbers, read_matrix_rows
from mgslam.errors import DatasetError
from mgslam.io.input_file import read_text_file
from mgslam.types import Camera

REPLICA_DEPTH_SCALE = 6553.5
REPLICA_CAMERA = Camera(600.0, 600.0, 599.5, 339.5, 1200, 680, None)


def _replica_camera(path: Path) -> tuple[Camera, float | None, str]:
    for source in (path / "cam_params.json", path.parent / "cam_params.json"):
        if source.is_file():
            document = parse_calibration_text(read_text_file(source, "camera file", strict_utf8=True), source)
            params = document.get("camera") if isinstance(document, dict) else None
            if not isinstance(params, dict) or not {"w", "h"} <= params.keys():
                raise DatasetError(
                    f'{source}: expected {{"camera": {{"w", "h", "fx", "fy", "cx", "cy", "scale"}}}}'
                )
            values = {k: params[k] for k in ("fx", "fy", "cx", "cy") if k in params}
            values |= {"width": params["w"], "height": params["h"], "depth_scale": params.get("scale")}
            camera, depth_scale = camera_from_mapping(values, source)
            return camera, depth_scale, str(source)
    return REPLICA_CAMERA, None, "the NICE-SLAM Replica camera (no cam_params.json)"


def open_replica(
    path: str | Path,
    *,
    depth_scale: float | None = None,
    camera: Camera | None = None,
    undistort: bool = True,
    strict: bool = False,
) -> FileSequence:
    """Opens a Replica scene folder (the one holding ``results/`` and ``traj.txt``).

    Args:
        depth_scale: depth units per metre, overriding ``cam_params.json`` / 6553.5.
        camera: intrinsics overriding ``cam_params.json`` / the NICE-SLAM camera.
        undistort: undistort frames when the camera has distortion coefficients.
        strict: refuse frames listed out of timestamp order or with repeated timestamps instead
            of sorting them (see :class:`FileSequence`).
    """
    path = require_folder(path, "Replica scene")
    results = require_folder(path / "results", "Replica results")
    colour = numbered_files(results, r"frame(\d+)\.(?:jpg|jpeg|png)")
    depth = numbered_files(results, r"depth(\d+)\.png")
    numbers = paired_numbers(colour, depth, "colour frames (frameNNNNNN.jpg)", results)
    trajectory = path / "traj.txt"
    if not trajectory.is_file():
        raise DatasetError(f"{trajectory}: Replica trajectory file not found")
    poses = read_matrix_rows(trajectory)
    if numbers[-1] >= len(poses):
        raise DatasetError(
            f"{trajectory}: has {len(poses)} poses but {results} holds frame {numbers[-1]} "
            "(one line per frame)"
        )
    file_camera, file_scale, camera_source = _replica_camera(path)
    files = [FrameFiles(n / NOMINAL_RATE_HZ, colour[n], depth[n]) for n in numbers]
    frame_poses = [poses[n] for n in numbers]
    return FileSequence(
        path,
        format_name="replica",
        files=files,
        camera=camera or file_camera,
        camera_source="the camera override" if camera else camera_source,
        depth_scale=resolve_depth_scale(depth_scale, file_scale or REPLICA_DEPTH_SCALE),
        timestamp_source=f"frame number / {NOMINAL_RATE_HZ:g} Hz (Replica has no timestamps)",
        frame_poses=frame_poses,
        ground_truth=(np.array([f.timestamp_s for f in files]), np.stack(frame_poses)),
        undistort=undistort,
        strict=strict,
    )
