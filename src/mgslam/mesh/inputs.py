"""What the mesh stage reads from a run folder: the (completed) map, the keyframe views, the structure.

``map_completed.ply`` (written by structure completion) is used when present, else ``map.ply``;
``structure.json`` is optional. The views are the keyframes of ``keyframes.txt`` (at most
``max_views``, evenly spread), rendered through the run's camera scaled to ``resolution_scale``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mgslam.config.mesh import MeshConfig
from mgslam.errors import DatasetError
from mgslam.io.ply_gaussians import GaussianArrays, read_gaussian_ply
from mgslam.io.run_dir import RunDirectory
from mgslam.io.structure_file import StructureCalibration, read_structure
from mgslam.io.trajectory import read_tum_trajectory
from mgslam.types import Camera

logger = logging.getLogger(__name__)

#: Written by structure completion (issue 12); the mesh stage prefers it to map.ply.
COMPLETED_MAP_NAME = "map_completed.ply"
STRUCTURE_NAME = "structure.json"


@dataclass
class MeshInputs:
    """Everything the mesh stage needs, read from one run folder.

    Attributes:
        map_path: the Gaussian PLY that was read.
        gaussians: its Gaussians (N >= 1).
        camera: the run's camera at the mesh resolution (pinhole, no distortion).
        world_from_cam: V×4×4 poses of the views (keyframes, metres).
        structure: ``structure.json`` of the run, or None.
    """

    map_path: Path
    gaussians: GaussianArrays
    camera: Camera
    world_from_cam: np.ndarray
    structure: StructureCalibration | None


def evenly_spread(n: int, limit: int) -> np.ndarray:
    """Indices of at most ``limit`` of ``n`` items, evenly spread (all when ``limit`` is 0)."""
    if limit <= 0 or n <= limit:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, limit)).astype(int))


def read_map(run_root: str | Path) -> tuple[Path, GaussianArrays]:
    """The map the mesh stage uses (map_completed.ply, else map.ply) and its Gaussians.

    Raises:
        DatasetError: the folder does not exist, has neither file, or the map is empty.
    """
    root = Path(run_root)
    if not root.is_dir():
        raise DatasetError(f"{root}: run folder not found")
    completed = root / COMPLETED_MAP_NAME
    map_path = completed if completed.is_file() else RunDirectory(root).map_ply
    if not map_path.is_file():
        raise DatasetError(f"{map_path}: not found; the run folder has no Gaussian map (run with --no-map?)")
    gaussians = read_gaussian_ply(map_path)
    if len(gaussians) == 0:
        raise DatasetError(f"{map_path}: the Gaussian map is empty, there is no surface to mesh")
    return map_path, gaussians


def read_mesh_inputs(run_root: str | Path, camera: Camera, config: MeshConfig) -> MeshInputs:
    """Reads the map, the keyframe views and the structure of a run folder.

    Raises:
        DatasetError: the folder does not exist or has no map.ply (nor map_completed.ply), the map
            is empty, or keyframes.txt is missing or malformed (one sentence naming the file).
    """
    root = Path(run_root)
    map_path, gaussians = read_map(root)
    files = RunDirectory(root)
    _, world_from_cam = read_tum_trajectory(files.keyframes)
    world_from_cam = world_from_cam[evenly_spread(len(world_from_cam), config.max_views)]
    structure_path = root / STRUCTURE_NAME
    structure = read_structure(structure_path) if structure_path.is_file() else None
    scaled = camera.undistorted()
    if config.resolution_scale != 1.0:
        scaled = scaled.scaled(config.resolution_scale)
    logger.info(
        "mesh inputs: %s (%d Gaussians), %d views at %dx%d, structure %s",
        map_path.name,
        len(gaussians),
        len(world_from_cam),
        scaled.width,
        scaled.height,
        "yes" if structure is not None else "no",
    )
    return MeshInputs(map_path, gaussians, scaled, world_from_cam, structure)
