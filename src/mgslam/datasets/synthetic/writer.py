"""Writes a synthetic sequence in the shared layout (see ../shared/data/README.md "Common layout").

::

    rgb/NNNNNN.png  depth/NNNNNN.png (uint16, depth_scale units per metre)  semantic/NNNNNN.png (uint8)
    rgb.txt  depth.txt  semantic.txt  groundtruth.txt (TUM, camera-to-world, OpenCV axes)
    intrinsics.json  camera.yaml  README.md

The whole data set is written into a temporary sibling folder and renamed into place at the end,
so an interrupted run never leaves a half-written data set under the requested name.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import cv2
import numpy as np

from mgslam.errors import DatasetError
from mgslam.io.trajectory import write_tum_trajectory
from mgslam.types import Camera
from mgslam.utils.atomic import atomic_write_text

#: Files whose presence marks a folder as written by this module (it may then be replaced).
MARKERS = ("scene/manhattan.json", "scene/config.yaml")


def frame_stem(index: int) -> str:
    return f"{index:06d}"


def write_frame_images(
    folder: Path,
    index: int,
    rgb: np.ndarray,
    depth_m: np.ndarray,
    semantics: np.ndarray,
    depth_scale: float,
    png_compression: int,
) -> None:
    """Writes the three PNGs of one frame (cv2.imwrite releases the GIL, so threads overlap)."""
    stem = frame_stem(index)
    params = [cv2.IMWRITE_PNG_COMPRESSION, png_compression]
    depth_units = np.round(depth_m * depth_scale)
    depth_units[(depth_units < 0) | (depth_units > 65535)] = 0
    for sub, image in (
        ("rgb", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)),
        ("depth", depth_units.astype(np.uint16)),
        ("semantic", semantics),
    ):
        path = folder / sub / f"{stem}.png"
        if not cv2.imwrite(str(path), image, params):
            raise DatasetError(f"{path}: could not write the image (disk full or folder missing?)")


def make_frame_folders(folder: Path) -> None:
    for sub in ("rgb", "depth", "semantic"):
        (folder / sub).mkdir(parents=True, exist_ok=True)


def _listing(kind: str, title: str, sub: str, timestamps_s: np.ndarray) -> str:
    lines = [f"# {kind}", f"# dataset: {title}", "# timestamp filename"]
    lines += [f"{ts:.6f} {sub}/{frame_stem(i)}.png" for i, ts in enumerate(timestamps_s)]
    return "\n".join(lines) + "\n"


def write_sequence_metadata(
    folder: Path,
    camera: Camera,
    depth_scale: float,
    timestamps_s: np.ndarray,
    world_from_cam: np.ndarray,
    title: str,
    readme: str,
) -> None:
    """Writes the listings, ground truth, intrinsics and README of one sequence folder."""
    atomic_write_text(folder / "rgb.txt", _listing("color images", title, "rgb", timestamps_s))
    atomic_write_text(folder / "depth.txt", _listing("depth maps", title, "depth", timestamps_s))
    atomic_write_text(folder / "semantic.txt", _listing("semantic labels", title, "semantic", timestamps_s))
    write_tum_trajectory(
        folder / "groundtruth.txt",
        timestamps_s,
        world_from_cam,
        header=f"ground truth trajectory, camera-to-world, OpenCV camera axes (x right, y down, z forward)\n"
        f"dataset: {title}",
    )
    intrinsics = camera.undistorted().to_dict() | {
        "depth_scale": depth_scale,
        "depth_registered_to_rgb": True,
        "camera_convention": "OpenCV (x right, y down, z forward)",
        "note": "synthetic pinhole camera, no distortion (mgslam synth)",
    }
    atomic_write_text(folder / "intrinsics.json", json.dumps(intrinsics, indent=2) + "\n")
    yaml_lines = ["# pinhole, no distortion; depth_scale = depth PNG units per metre"]
    yaml_lines += [
        f"{k}: {intrinsics[k]}" for k in ("fx", "fy", "cx", "cy", "width", "height", "depth_scale")
    ]
    atomic_write_text(folder / "camera.yaml", "\n".join(yaml_lines) + "\n")
    atomic_write_text(folder / "README.md", readme)


def staging_folder(out_dir: Path) -> Path:
    """A fresh temporary folder beside ``out_dir``; fails early when ``out_dir`` may not be replaced."""
    out_dir = Path(out_dir)
    if out_dir.exists():
        if not out_dir.is_dir():
            raise DatasetError(f"{out_dir}: exists and is not a folder; choose another --out")
        if any(out_dir.iterdir()) and not all((out_dir / m).is_file() for m in MARKERS):
            raise DatasetError(
                f"{out_dir}: folder is not empty and not a synthetic data set; choose another --out"
            )
    staging = out_dir.parent / f".{out_dir.name}.partial-{os.getpid()}"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    return staging


def commit_folder(staging: Path, out_dir: Path) -> None:
    """Replaces ``out_dir`` (empty or a previous synthetic data set) by ``staging``."""
    out_dir = Path(out_dir)
    if out_dir.exists():
        shutil.rmtree(out_dir)
    os.replace(staging, out_dir)
