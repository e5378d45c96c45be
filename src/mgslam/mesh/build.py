"""The mesh stage of one run folder: ``mesh.ply`` by the configured method, and the TSDF baseline.

``sugar`` (paper §III-D): the map is made flat and opaque (:mod:`~mgslam.mesh.flat`), refined with
the SDF and floor-normal regularisers (:mod:`~mgslam.mesh.refine`), then sampled on its level set
and reconstructed by screened Poisson (:mod:`~mgslam.mesh.extract`). ``tsdf``: the rendered views
fused in a TSDF (:mod:`~mgslam.mesh.tsdf`). Both read the same rendered views. With
``write_baseline`` a sugar run also writes ``mesh_tsdf.ply`` for the evaluation.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from mgslam.config.mesh import MeshConfig
from mgslam.errors import DatasetError
from mgslam.io.ply_mesh import TriangleMeshArrays, write_mesh_ply
from mgslam.mesh.extract import (
    inside_boundary,
    level_set_points,
    mesh_to_arrays,
    planarise_mesh_floor,
    poisson_surface,
    trim_mesh,
)
from mgslam.mesh.flat import FlatGaussians
from mgslam.mesh.floor import FloorReference, find_floor, planarise_floor
from mgslam.mesh.inputs import MeshInputs, read_mesh_inputs
from mgslam.mesh.refine import RefineStats, refine_flat_gaussians
from mgslam.mesh.tsdf import tsdf_mesh
from mgslam.mesh.views import RenderedView, render_views
from mgslam.types import Camera
from mgslam.utils.memory import peak_resident_bytes
from mgslam.utils.threads import torch_threads

logger = logging.getLogger(__name__)

#: The configured method's mesh; any other method built beside it goes to ``mesh_<method>.ply``.
MESH_FILE = "mesh.ply"


def mesh_file_name(method: str, primary: str) -> str:
    """File name of ``method``'s mesh in a run folder whose configured method is ``primary``."""
    return MESH_FILE if method == primary else f"mesh_{method}.ply"


@dataclass
class MeshResult:
    """One extracted mesh and how it was made."""

    method: str
    mesh: TriangleMeshArrays
    timings_s: dict[str, float] = field(default_factory=dict)
    refine: RefineStats | None = None
    cpu_s: dict[str, float] = field(default_factory=dict)
    floor_source: str | None = None
    path: Path | None = None

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "n_vertices": self.mesh.n_vertices,
            "n_triangles": self.mesh.n_triangles,
            "timings_s": self.timings_s,
            "cpu_s": self.cpu_s,
            "refine": None if self.refine is None else self.refine.to_dict(),
            "floor_source": self.floor_source,
            "path": None if self.path is None else self.path.name,
        }


class Stopwatch:
    """Wall and CPU seconds (``time.process_time``: every thread of the process) of named laps."""

    def __init__(self) -> None:
        self.wall_s: dict[str, float] = {}
        self.cpu_s: dict[str, float] = {}
        self._wall, self._cpu = time.perf_counter(), time.process_time()

    def lap(self, name: str) -> None:
        """Books the time since the previous lap (or the start) under ``name``."""
        wall, cpu = time.perf_counter(), time.process_time()
        self.wall_s[name], self.cpu_s[name] = wall - self._wall, cpu - self._cpu
        self._wall, self._cpu = wall, cpu


def sugar_mesh(
    inputs: MeshInputs,
    views: list[RenderedView],
    floor: FloorReference | None,
    config: MeshConfig,
    seed: int = 0,
) -> MeshResult:
    """Flat Gaussians, regularised refinement, level-set points, Poisson (paper §III-D); with a floor
    reference and ``config.floor_planarise``, the floor's points and vertices are made planar."""
    clock = Stopwatch()
    flat = FlatGaussians(inputs.gaussians, config.prune_opacity, config.opaque_opacity, config.flat_scale_m)
    if len(flat) == 0:
        raise DatasetError(
            f"{inputs.map_path}: no Gaussian is opaque enough to mesh (opacity >= {config.prune_opacity})"
        )
    stats = refine_flat_gaussians(flat, views, inputs.camera, floor, config, seed=seed)
    clock.lap("refine")
    generator = torch.Generator().manual_seed(seed + 1)
    points, normals, colours, rows = level_set_points(
        flat, config.surface_points, inputs.world_from_cam[:, :3, 3], generator
    )
    added = inputs.gaussians.added
    observed = np.ones(len(points), bool) if added is None else ~added[flat.source_index.numpy()][rows]
    if inputs.structure is not None:  # completion's Gaussians outside the room boundary are outliers
        keep = observed | inside_boundary(points, inputs.structure, config.boundary_margin_m)
        points, normals, colours, observed = points[keep], normals[keep], colours[keep], observed[keep]
    if config.floor_planarise and floor is not None:
        moved = planarise_floor(
            points, normals, floor, config.floor_planarise_band_m, config.floor_planarise_tilt_deg
        )
        logger.info("floor: %d of %d surface points moved onto the floor plane", moved.sum(), len(points))
    clock.lap("sample")
    mesh, densities = poisson_surface(points, normals, colours, config)
    clock.lap("poisson")
    mesh = trim_mesh(mesh, densities, points, colours, config, inputs.structure, observed)
    if config.floor_planarise and floor is not None:
        moved = planarise_mesh_floor(
            mesh, floor, config.floor_planarise_band_m, config.floor_planarise_tilt_deg
        )
        logger.info("floor: %d of %d mesh vertices moved onto the floor plane", moved, len(mesh.vertices))
    clock.lap("trim")
    return MeshResult("sugar", mesh_to_arrays(mesh), clock.wall_s, stats, cpu_s=clock.cpu_s)


def baseline_mesh(inputs: MeshInputs, views: list[RenderedView], config: MeshConfig) -> MeshResult:
    """The TSDF baseline of the same views."""
    clock = Stopwatch()
    mesh = tsdf_mesh(views, inputs.camera, config.tsdf_voxel_m, config.tsdf_trunc_voxels, config.max_depth_m)
    clock.lap("tsdf")
    return MeshResult("tsdf", mesh_to_arrays(mesh), clock.wall_s, cpu_s=clock.cpu_s)


def build_meshes(
    run_root: str | Path,
    camera: Camera,
    config: MeshConfig,
    *,
    methods: tuple[str, ...] | None = None,
    background: tuple[float, float, float] = (0.0, 0.0, 0.0),
    seed: int = 0,
) -> dict[str, MeshResult]:
    """Builds the meshes of ``methods`` for a run folder and writes each (see :func:`mesh_file_name`).

    Args:
        run_root: the run folder (map.ply or map_completed.ply, keyframes.txt, optional structure.json).
        camera: the run's camera (full size; the views use ``config.resolution_scale`` of it).
        config: the mesh settings.
        methods: which meshes to build (default: ``config.method``, plus ``tsdf`` beside ``sugar``
            when ``config.write_baseline``); ``config.method``'s goes to mesh.ply.
        background: RGB the map is rendered on.
        seed: seed of every random draw.

    Raises:
        DatasetError: a run file is missing or malformed, or the map is empty.
    """
    if methods is None:
        methods = (config.method,) + (("tsdf",) if config.method == "sugar" and config.write_baseline else ())
    with torch_threads(config.threads):
        return _build_meshes(run_root, camera, config, methods, background, seed)


def _build_meshes(
    run_root: str | Path,
    camera: Camera,
    config: MeshConfig,
    methods: tuple[str, ...],
    background: tuple[float, float, float],
    seed: int,
) -> dict[str, MeshResult]:
    start = time.perf_counter()
    clock = Stopwatch()
    inputs = read_mesh_inputs(run_root, camera, config)
    floor = find_floor(inputs.gaussians, inputs.world_from_cam, inputs.structure, seed=seed)
    views = render_views(
        inputs.gaussians,
        inputs.camera,
        inputs.world_from_cam,
        floor,
        floor_band_m=config.floor_band_m,
        max_depth_m=config.max_depth_m,
        background=background,
    )
    clock.lap("views")
    results = {}
    for method in methods:
        result = (
            sugar_mesh(inputs, views, floor, config, seed)
            if method == "sugar"
            else baseline_mesh(inputs, views, config)
        )
        result.timings_s["views"], result.cpu_s["views"] = clock.wall_s["views"], clock.cpu_s["views"]
        result.floor_source = None if floor is None else floor.source
        result.path = path = Path(run_root) / mesh_file_name(method, config.method)
        write_mesh_ply(
            path, result.mesh, comment=f"mgslam mesh ({method}) of {inputs.map_path.name}, world frame"
        )
        logger.info(
            "wrote %s: %d vertices, %d triangles", path, result.mesh.n_vertices, result.mesh.n_triangles
        )
        results[method] = result
    logger.info(
        "mesh stage: %.1f s, peak RSS %.0f MB", time.perf_counter() - start, peak_resident_bytes() / 2**20
    )
    return results
