"""What ``mgslam view`` shows, read from a run folder or a bare PLY file (no viser needed here).

A run folder gives the Gaussian map (``map.ply``), the Gaussians structure completion added
(``map_completed.ply`` rows with ``added``), the mesh (``mesh.ply``), every frame's pose
(``trajectory.txt``) and the keyframes (``keyframes.txt``) with their images when the dataset the
run was made on (``metrics.json`` ``run.dataset``, or ``--data``) can be opened. A bare PLY file is
a 3DGS map (it has ``f_dc_0``) or a triangle mesh (it has faces).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from mgslam.datasets import open_sequence
from mgslam.errors import DatasetError
from mgslam.io.association import associate_timestamps
from mgslam.io.ply_gaussians import read_gaussian_ply
from mgslam.io.ply_mesh import TriangleMeshArrays, read_mesh_ply
from mgslam.io.run_dir import RunDirectory
from mgslam.io.trajectory import read_tum_trajectory
from mgslam.types import Camera
from mgslam.viewer.splats import Splats, splats_from_arrays

logger = logging.getLogger(__name__)

#: Bytes of a PLY file read to find its header.
_HEADER_BYTES = 65536


@dataclass
class SceneFiles:
    """Everything the viewer draws, as arrays.

    Attributes:
        name: the run folder's or file's name (page title).
        map_splats: the Gaussian map, or None.
        completed_splats: only the Gaussians added by structure completion, or None.
        mesh: the triangle mesh, or None.
        timestamps_s, world_from_cam: N seconds and N×4×4 camera-to-world poses (metres) of every
            frame (empty without trajectory.txt).
        keyframe_timestamps_s, keyframe_world_from_cam: the same for the K keyframes.
        keyframe_images: K uint8 RGB thumbnails (None where the frame could not be read); empty
            when the dataset is not available.
        camera: intrinsics of the frames (frusta shapes), or None when unknown.
        notes: what could not be shown and why (one sentence each).
    """

    name: str
    map_splats: Splats | None = None
    completed_splats: Splats | None = None
    mesh: TriangleMeshArrays | None = None
    timestamps_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    world_from_cam: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    keyframe_timestamps_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    keyframe_world_from_cam: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    keyframe_images: list[np.ndarray | None] = field(default_factory=list)
    camera: Camera | None = None
    notes: list[str] = field(default_factory=list)

    def is_empty(self) -> bool:
        return self.map_splats is None and self.mesh is None and not len(self.world_from_cam)


def ply_kind(path: Path) -> str:
    """``"gaussians"`` (a 3DGS map) or ``"mesh"`` (a PLY with faces), from the header.

    Raises:
        DatasetError: the file is missing, not a PLY, or neither kind.
    """
    try:
        with open(path, "rb") as stream:
            head = stream.read(_HEADER_BYTES)
    except FileNotFoundError as exc:
        raise DatasetError(f"{path}: file not found") from exc
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read it ({exc.strerror})") from exc
    if not head.startswith(b"ply") or b"end_header" not in head:
        raise DatasetError(f"{path}: not a PLY file (no 'ply' ... 'end_header' header)")
    header = head[: head.index(b"end_header")].decode("ascii", "replace").split()
    if "f_dc_0" in header:
        return "gaussians"
    if "face" in header:
        return "mesh"
    raise DatasetError(f"{path}: neither a 3DGS map (no f_dc_0 property) nor a triangle mesh (no faces)")


def load_scene(path: str | Path, *, data: str | Path | None = None, image_width_px: int = 320) -> SceneFiles:
    """Reads a run folder or a bare map/mesh PLY.

    Args:
        path: a run folder, or a ``.ply`` file.
        data: the dataset folder the run was made on (keyframe images and intrinsics); default: the
            one named in the run's metrics.json, when it still exists.
        image_width_px: width of the keyframe thumbnails.

    Raises:
        DatasetError: the path is missing, a file in it is malformed, or it holds nothing to show.
    """
    path = Path(path)
    if path.is_file():
        scene = SceneFiles(name=path.name)
        if ply_kind(path) == "gaussians":
            arrays = read_gaussian_ply(path)
            scene.map_splats = splats_from_arrays(arrays)
            if arrays.added is not None and arrays.added.any():
                scene.completed_splats = scene.map_splats.subset(arrays.added)
        else:
            scene.mesh = read_mesh_ply(path)
        return scene
    if not path.is_dir():
        raise DatasetError(f"{path}: no such run folder or PLY file")
    scene = _load_run(RunDirectory(path, create=False), data, image_width_px)
    if scene.is_empty():
        raise DatasetError(f"{path}: not a run folder (no map.ply, mesh.ply or trajectory.txt)")
    return scene


def _load_run(files: RunDirectory, data: str | Path | None, image_width_px: int) -> SceneFiles:
    scene = SceneFiles(name=files.root.resolve().name)
    if files.map_ply.is_file():
        scene.map_splats = splats_from_arrays(read_gaussian_ply(files.map_ply))
    if files.map_completed_ply.is_file():
        completed = read_gaussian_ply(files.map_completed_ply)
        if completed.added is not None and completed.added.any():
            scene.completed_splats = splats_from_arrays(completed).subset(completed.added)
    if files.mesh_ply.is_file():
        scene.mesh = read_mesh_ply(files.mesh_ply)
    if files.trajectory.is_file():
        scene.timestamps_s, scene.world_from_cam = read_tum_trajectory(files.trajectory)
    if files.keyframes.is_file():
        scene.keyframe_timestamps_s, scene.keyframe_world_from_cam = read_tum_trajectory(files.keyframes)
    metrics = _read_json(files.metrics)
    dataset = Path(data) if data is not None else _dataset_path(metrics)
    if dataset is not None:
        _add_keyframe_images(scene, dataset, image_width_px)
    if scene.camera is None:
        scene.camera = _evaluated_camera(metrics)
    return scene


def _read_json(path: Path) -> dict:
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return {}
    return value if isinstance(value, dict) else {}


def _dataset_path(metrics: dict) -> Path | None:
    run = metrics.get("run")
    name = run.get("dataset") if isinstance(run, dict) else None
    return Path(name) if isinstance(name, str) and name else None


def _evaluated_camera(metrics: dict) -> Camera | None:
    """The intrinsics the evaluation recorded (``evaluation.dataset.camera``), when present."""
    try:
        c = metrics["evaluation"]["dataset"]["camera"]
        return Camera(float(c["fx"]), float(c["fy"]), float(c["cx"]), float(c["cy"]),
                      int(c["width"]), int(c["height"]))
    except (KeyError, TypeError, ValueError):
        return None


def _add_keyframe_images(scene: SceneFiles, dataset: Path, image_width_px: int) -> None:
    """The keyframes' colour images (thumbnails) and the camera, from the run's dataset."""
    try:
        sequence = open_sequence(dataset)
    except DatasetError as exc:
        scene.notes.append(f"keyframe images not shown: {exc}")
        return
    scene.camera = sequence.camera
    frames, keyframes = associate_timestamps(sequence.timestamps, scene.keyframe_timestamps_s)
    images: list[np.ndarray | None] = [None] * len(scene.keyframe_timestamps_s)
    for frame_index, keyframe in zip(frames, keyframes, strict=True):
        try:
            images[keyframe] = thumbnail(sequence[int(frame_index)].rgb, image_width_px)
        except DatasetError as exc:
            logger.warning("keyframe %d image not shown: %s", keyframe, exc)
    scene.keyframe_images = images


def thumbnail(rgb: np.ndarray, width_px: int) -> np.ndarray:
    """``rgb`` (H×W×3 uint8) resized to ``width_px`` wide (area filter), never enlarged."""
    height, width = rgb.shape[:2]
    if width <= width_px:
        return rgb
    size = (width_px, max(1, round(height * width_px / width)))
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
