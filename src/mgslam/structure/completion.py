"""Structure completion of one map: calibration, planes, boundary, holes, new Gaussians, colours.

The map is rotated into the Manhattan frame only here; the completed map is returned in the run's
world frame (the input's Gaussians unchanged, the new ones appended and flagged).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from mgslam.config.structure import StructureConfig
from mgslam.errors import MgslamError
from mgslam.geometry import matrix_to_quat_xyzw
from mgslam.io.line_landmarks import LineLandmarks
from mgslam.io.ply_gaussians import GaussianArrays, rgb_to_sh_dc, sh_dc_to_rgb
from mgslam.io.structure_file import StructureCalibration, StructurePlane
from mgslam.mapping.semantics import SEMANTIC_CODES
from mgslam.structure.boundary import room_boundary
from mgslam.structure.calibration import UP_AXIS, calibrate
from mgslam.structure.colours import knn_colours, rasterise
from mgslam.structure.frame import ManhattanGaussians, to_manhattan
from mgslam.structure.holes import SurfaceGrid, dbscan_inliers, surface_density
from mgslam.structure.inpaint import inpaint_texture
from mgslam.structure.pointnet import pointnet_colours
from mgslam.structure.refine import PlanePoints, refine_axes
from mgslam.structure.surfaces import find_planes, plane_members
from mgslam.types import SEMANTIC_CLASSES

logger = logging.getLogger(__name__)
TARGET_KINDS = ("floor", "ceiling")


class StructureError(MgslamError):
    """Structure completion cannot run on this input (no floor, no lines)."""


@dataclass
class SurfaceResult:
    """One completed surface: its plane, density grid, observed and new Gaussians (Manhattan x, y)."""

    plane: StructurePlane
    grid: SurfaceGrid
    observed_xy: np.ndarray
    observed_rgb: np.ndarray
    new_xy: np.ndarray
    new_rgb: np.ndarray
    n_outliers: int
    timings_s: dict[str, float] = field(default_factory=dict)
    colour_stats: dict = field(default_factory=dict)


@dataclass
class CompletionResult:
    """The completed map (world frame), which Gaussians were added, and ``structure.json``'s content."""

    gaussians: GaussianArrays
    added: np.ndarray
    calibration: StructureCalibration
    surfaces: list[SurfaceResult]
    timings_s: dict[str, float]

    @property
    def n_added(self) -> int:
        return int(self.added.sum())


def surface_colours(
    method: str, observed_xy, observed_rgb, grid: SurfaceGrid, holes: np.ndarray, config: StructureConfig
) -> tuple[np.ndarray, dict]:
    """Colours (K×3, [0, 1]) of the hole cells ``holes`` of ``grid`` by ``method`` (knn, pointnet, patch)."""
    query = grid.centres_m(holes)
    if method == "knn":
        return knn_colours(observed_xy, observed_rgb, query, config.knn_k), {}
    if method == "pointnet":
        return pointnet_colours(
            observed_xy,
            observed_rgb,
            query,
            epochs=config.pointnet_epochs,
            batch=config.pointnet_batch,
            budget_s=config.pointnet_budget_s,
            seed=config.seed,
        )
    texture, known = rasterise(
        observed_xy, observed_rgb, np.ones(len(observed_xy)), grid.lo_m, grid.spacing_m, grid.holes.shape
    )
    filled = inpaint_texture(texture, known, config.patch_size_px, np.random.default_rng(config.seed))
    return filled[holes], {}


def _surface_members(
    m: ManhattanGaussians, plane: StructurePlane, band_m: float, use_labels: bool
) -> np.ndarray:
    near = np.abs(m.means_m[:, plane.axis] - plane.offset_m) <= band_m
    if use_labels and plane.source == "semantic" and m.classes is not None:
        near &= m.classes == SEMANTIC_CLASSES[plane.kind]
    return near


def _complete_surface(
    m: ManhattanGaussians,
    rgb: np.ndarray,
    plane: StructurePlane,
    lo,
    hi,
    config: StructureConfig,
    use_labels: bool,
) -> SurfaceResult:
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    members = np.flatnonzero(_surface_members(m, plane, config.plane_band_m, use_labels))
    keep = dbscan_inliers(m.means_m[members], config.dbscan_eps_m, config.dbscan_min_samples)
    n_outliers = int((~keep).sum())
    members = members[keep]
    # The plane's height: the median of its flat Gaussians facing up (not of the wall tops, lamps or
    # rug edges inside its band), else of all its members.
    facing = members[plane_members(m, plane, config.plane_band_m, config)[members]]
    heights = m.means_m[facing if len(facing) else members, plane.axis]
    offset = float(np.median(heights)) if len(heights) else plane.offset_m
    plane = StructurePlane(plane.kind, plane.axis, offset, len(members), plane.source)
    timings["dbscan"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    xy = m.means_m[members, :2]
    grid = surface_density(
        xy,
        m.covariances[members][:, :2, :2],
        m.opacity[members],
        lo,
        hi,
        config.grid_spacing_m,
        config.density_threshold,
        config.density,
    )
    timings["density"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    # A surface with no observed Gaussian left has no colours to continue: nothing is added to it.
    holes = grid.holes if len(members) else np.zeros_like(grid.holes)
    new_rgb, stats = np.zeros((0, 3)), {}
    if holes.any():
        new_rgb, stats = surface_colours(config.colour_method, xy, rgb[members], grid, holes, config)
    timings[f"colour_{config.colour_method}"] = time.perf_counter() - t0
    return SurfaceResult(
        plane,
        grid,
        xy,
        rgb[members],
        grid.centres_m(holes),
        np.clip(new_rgb, 0, 1),
        n_outliers,
        timings,
        stats,
    )


def _new_gaussians(
    surface: SurfaceResult,
    R_wm: np.ndarray,
    opacity: float,
    config: StructureConfig,
    semantic_dim: int | None,
) -> GaussianArrays:
    k = len(surface.new_xy)
    centres = np.column_stack([surface.new_xy, np.full(k, surface.plane.offset_m)])
    sigma = 0.5 * config.grid_spacing_m
    log_scales = np.log(np.array([sigma, sigma, config.new_thickness_m], np.float32))
    quat = matrix_to_quat_xyzw(R_wm).astype(np.float32)
    logit = np.float32(np.log(opacity / (1 - opacity)))
    semantics = None
    if semantic_dim is not None:
        semantics = np.zeros((k, semantic_dim), np.float32)
        semantics[:, :3] = SEMANTIC_CODES[surface.plane.kind]
    return GaussianArrays(
        means=(centres @ R_wm.T).astype(np.float32),
        log_scales=np.tile(log_scales, (k, 1)),
        quats_xyzw=np.tile(quat, (k, 1)),
        opacity_logits=np.full(k, logit, np.float32),
        sh_dc=rgb_to_sh_dc(surface.new_rgb).astype(np.float32),
        semantics=semantics,
        anchor_kf=None,
    )


def concatenate(a: GaussianArrays, parts: list[GaussianArrays]) -> GaussianArrays:
    """``a`` followed by ``parts``, flagged ``added`` (semantics and anchors kept where ``a`` has them;
    new anchors -1)."""
    every = [a, *parts]

    def cat(name):
        return np.concatenate([getattr(g, name) for g in every]).astype(np.float32)

    anchors = None
    if a.anchor_kf is not None:
        anchors = np.concatenate([a.anchor_kf, *[np.full(len(p), -1, np.int32) for p in parts]]).astype(
            np.int32
        )
    added = np.concatenate([np.zeros(len(a), bool), *[np.ones(len(p), bool) for p in parts]])
    return GaussianArrays(
        means=cat("means"),
        log_scales=cat("log_scales"),
        quats_xyzw=cat("quats_xyzw"),
        opacity_logits=cat("opacity_logits"),
        sh_dc=cat("sh_dc"),
        semantics=cat("semantics") if a.semantics is not None else None,
        anchor_kf=anchors,
        added=added,
    )


def _room_in_frame(
    gaussians: GaussianArrays,
    world_from_cam: np.ndarray,
    R_wm: np.ndarray,
    config: StructureConfig,
    use_labels: bool,
) -> tuple[ManhattanGaussians, np.ndarray, list[StructurePlane]]:
    """The map and the camera centres (K×3) in the Manhattan frame ``R_wm``, and the room's planes."""
    m = to_manhattan(gaussians, R_wm, config.flat_ratio)
    cameras_m = np.asarray(world_from_cam)[:, :3, 3] @ R_wm
    return m, cameras_m, find_planes(m, cameras_m, config, use_labels=use_labels)


def complete_structure(
    gaussians: GaussianArrays,
    lines: LineLandmarks,
    world_from_cam: np.ndarray,
    config: StructureConfig,
    *,
    use_labels: bool = True,
) -> CompletionResult:
    """Completes the floor and ceiling of a map.

    Args:
        gaussians: the map (world frame).
        lines: the tracker's 3D line landmarks (world frame).
        world_from_cam: K×4×4 camera poses of the trajectory (world frame).
        config: the stage's settings.
        use_labels: use the semantic channels when the map has them (False: geometry path).

    Raises:
        StructureError: no lines, no floor found, or an empty map.
    """
    timings: dict[str, float] = {}
    if len(gaussians) == 0:
        raise StructureError("the map has no Gaussians")
    if len(lines) == 0:
        raise StructureError("the run has no 3D line landmarks, so the room boundary is unknown")
    t0 = time.perf_counter()
    calib = calibrate(lines, gaussians, world_from_cam, config)
    R_wm = calib.R_world_from_manhattan
    timings["calibration"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    m, cameras_m, planes = _room_in_frame(gaussians, world_from_cam, R_wm, config, use_labels)
    axes_source = calib.source
    if config.refine_axes and planes:
        band = config.refine_band_m
        fits = [PlanePoints(p.axis, m.means_m[plane_members(m, p, band, config)]) for p in planes]
        R_wm = R_wm @ refine_axes(fits)
        m, cameras_m, planes = _room_in_frame(gaussians, world_from_cam, R_wm, config, use_labels)
        axes_source += "+planes"
    timings["planes"] = time.perf_counter() - t0
    floor = next((p for p in planes if p.kind == "floor"), None)
    if floor is None:
        raise StructureError("no floor found below the camera path (neither labelled nor a large flat plane)")
    long = lines.lengths_m > config.min_line_length_m
    endpoints = lines.endpoints_in_world[long if long.any() else slice(None)].reshape(-1, 3) @ R_wm
    lo, hi = room_boundary(endpoints, planes, cameras_m[:, :2].mean(axis=0))
    rgb = np.clip(sh_dc_to_rgb(gaussians.sh_dc), 0, 1).astype(np.float64)
    surfaces, parts = [], []
    semantic_dim = None if gaussians.semantics is None else gaussians.semantics.shape[1]
    for plane in (p for p in planes if p.kind in TARGET_KINDS):
        surface = _complete_surface(m, rgb, plane, lo, hi, config, use_labels)
        members = _surface_members(m, surface.plane, config.plane_band_m, use_labels)
        opacity = float(np.clip(np.median(m.opacity[members]) if members.any() else 0.9, 0.05, 0.995))
        parts.append(_new_gaussians(surface, R_wm, opacity, config, semantic_dim))
        surfaces.append(surface)
        for name, seconds in surface.timings_s.items():
            timings[name] = timings.get(name, 0.0) + seconds
        logger.info(
            "%s: %d Gaussians added (%d outliers removed)",
            plane.kind,
            len(surface.new_xy),
            surface.n_outliers,
        )
    completed = concatenate(gaussians, parts)
    added = completed.added
    final_planes = tuple(s.plane for s in surfaces) + tuple(p for p in planes if p.kind == "wall")
    counts = {
        "lines": len(lines),
        "lines_used": calib.n_votes,
        "axis_inliers": calib.n_inliers,
        "gaussians": len(gaussians),
        "added": int(added.sum()),
    }
    counts |= {f"added_{s.plane.kind}": len(s.new_xy) for s in surfaces}
    heights = {s.plane.kind: s.plane.offset_m for s in surfaces}
    structure = StructureCalibration(
        R_world_from_manhattan=R_wm,
        up_axis=UP_AXIS,
        planes=final_planes,
        boundary_min_m=np.array([lo[0], lo[1], heights["floor"]]),
        boundary_max_m=np.array([hi[0], hi[1], heights.get("ceiling", float(cameras_m[:, UP_AXIS].max()))]),
        counts=counts,
        axes_source=axes_source,
        extra={
            "colour_method": config.colour_method,
            "grid_spacing_m": config.grid_spacing_m,
            "density_threshold": config.density_threshold,
            "density": config.density,
            "semantic_labels_used": bool(use_labels and any(p.source == "semantic" for p in planes)),
        },
    )
    return CompletionResult(completed, added, structure, surfaces, timings)
