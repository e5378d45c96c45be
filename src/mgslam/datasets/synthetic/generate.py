"""``synthesize``: build a preset scene, plan the camera path, render, add noise, write the data set.

Random streams (all from ``config.seed``): ``[seed, 0]`` the scene, ``[seed, 1]`` the camera path,
``[seed, 2]`` the held-out views, ``[seed, 3, i]`` the depth noise of frame i,
``[seed, 4]`` the held-out top-down floor views (``heldout_topdown/``, over floor the trajectory
did not observe), so the output is
byte-identical for a seed whatever the number of writer threads.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from mgslam.config import dump_yaml
from mgslam.datasets.synthetic.camera_path import FreeSpace, heldout_candidates, plan_path
from mgslam.datasets.synthetic.config import SynthConfig
from mgslam.datasets.synthetic.coverage import ObservedSurface
from mgslam.datasets.synthetic.noise import add_depth_noise
from mgslam.datasets.synthetic.ply import write_labelled_mesh_ply
from mgslam.datasets.synthetic.presets import PRESETS
from mgslam.datasets.synthetic.raycast import Renderer, View
from mgslam.datasets.synthetic.scene import Scene
from mgslam.datasets.synthetic.stats import FloorGrid, SynthSummary, orb_keypoints
from mgslam.datasets.synthetic.topdown import topdown_poses
from mgslam.datasets.synthetic.writer import (
    commit_folder,
    make_frame_folders,
    staging_folder,
    write_frame_images,
    write_sequence_metadata,
)
from mgslam.errors import ConfigError
from mgslam.types import SEMANTIC_CLASSES, Camera
from mgslam.utils import StageTimer
from mgslam.utils.atomic import atomic_write_text

logger = logging.getLogger(__name__)
ORB_EVERY = 10
HELDOUT_MIN_MEDIAN_DEPTH_M = 1.0
#: share of a held-out view's surface that the trajectory must have observed (see coverage.py)
HELDOUT_MIN_COVERAGE = 0.99


def synth_camera(config: SynthConfig) -> Camera:
    """The pinhole camera of a config: focal length scaled with the width, centred principal point."""
    focal = config.focal_px_at_640 * config.width / 640.0
    return Camera(
        focal, focal, (config.width - 1) / 2.0, (config.height - 1) / 2.0, config.width, config.height
    )


def build_scene(config: SynthConfig) -> Scene:
    """The scene of ``config.preset`` for ``config.seed`` (Manhattan frame)."""
    if config.preset not in PRESETS:
        raise ConfigError(f"unknown synthetic preset {config.preset!r}; choose one of {', '.join(PRESETS)}")
    return PRESETS[config.preset](np.random.default_rng([config.seed, 0]), config.texture_size_px)


@dataclass
class _FrameResult:
    floor_cells: np.ndarray
    material_counts: np.ndarray
    orb: int | None


class _FrameJob:
    """Renders and degrades a frame (calling thread) and writes its PNGs (any thread)."""

    def __init__(self, config: SynthConfig, scene: Scene, renderer: Renderer, grid: FloorGrid, folder: Path):
        self.config, self.scene, self.renderer, self.grid, self.folder = config, scene, renderer, grid, folder
        self._sub_dirs = renderer.camera.pixel_rays(step=2)

    def render(
        self, index: int, manhattan_from_cam: np.ndarray, noisy: bool, stats: bool, timer: StageTimer
    ) -> tuple[_FrameResult, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The frame's statistics and its ``(rgb, depth_m, semantics)`` images."""
        with timer.stage("render"):
            view = self.renderer.render(manhattan_from_cam)
        with timer.stage("noise"):
            depth = view.depth_m
            if noisy:
                rng = np.random.default_rng([self.config.seed, 3, index])
                depth = add_depth_noise(depth, self.renderer.camera.fx, self.config.depth_noise, rng)
        with timer.stage("stats"):
            n_materials = len(self.scene.materials) + 1
            result = _FrameResult(np.zeros(0, np.int64), np.zeros(n_materials, np.int64), None)
            if stats:
                result.floor_cells = self.grid.cells(self._floor_xy(view, manhattan_from_cam))
                result.material_counts = np.bincount(view.material.ravel() + 1, minlength=n_materials)
                result.orb = orb_keypoints(view.rgb) if index % ORB_EVERY == 0 else None
        return result, (view.rgb, depth, view.semantics)

    def write(self, index: int, images: tuple[np.ndarray, np.ndarray, np.ndarray]) -> float:
        """Writes the PNGs of one frame; returns the milliseconds it took."""
        start = time.perf_counter()
        rgb, depth, semantics = images
        write_frame_images(
            self.folder, index, rgb, depth, semantics, self.config.depth_scale, self.config.png_compression
        )
        return (time.perf_counter() - start) * 1e3

    def _floor_xy(self, view: View, manhattan_from_cam: np.ndarray) -> np.ndarray:
        """Manhattan x, y of the floor pixels (every second row and column)."""
        depth = view.depth_m[::2, ::2]
        floor = (view.semantics[::2, ::2] == SEMANTIC_CLASSES["floor"]) & (depth > 0)
        points = self._sub_dirs[floor] * depth[floor][:, None]
        return (points @ manhattan_from_cam[:3, :3].T + manhattan_from_cam[:3, 3])[:, :2]


def _run_frames(
    job: _FrameJob,
    poses: np.ndarray,
    noisy: bool,
    stats: bool,
    write_threads: int,
    progress: Callable[[int, int], None] | None,
    timer: StageTimer,
) -> list[_FrameResult]:
    """Renders every pose in the calling thread (the ray caster uses all cores) while a pool of
    ``write_threads`` encodes and writes the PNGs (cv2 releases the GIL); 0 writes inline."""
    results = []
    if write_threads == 0:
        for i, pose in enumerate(poses):
            result, images = job.render(i, pose, noisy, stats, timer)
            timer.add("write", job.write(i, images))
            results.append(result)
            if progress is not None:
                progress(len(results), len(poses))
        return results
    pending: deque[Future] = deque()
    with ThreadPoolExecutor(max_workers=write_threads, thread_name_prefix="synth-write") as pool:
        for i, pose in enumerate(poses):
            result, images = job.render(i, pose, noisy, stats, timer)
            pending.append(pool.submit(job.write, i, images))
            while len(pending) > 2 * write_threads:  # bounded memory when writing lags behind
                timer.add("write", pending.popleft().result())
            results.append(result)
            if progress is not None:
                progress(len(results), len(poses))
        while pending:
            timer.add("write", pending.popleft().result())
    return results


def _select_heldout(
    config: SynthConfig,
    free: FreeSpace,
    renderer: Renderer,
    trajectory: np.ndarray,
    observed: ObservedSurface | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Held-out poses off the trajectory (K×4×4, Manhattan frame) and the coverage of each (K).

    A candidate's view must be open (median depth above 1 m, few near pixels); candidates whose
    surface the trajectory observed (coverage >= ``HELDOUT_MIN_COVERAGE``) are taken first, in the
    order drawn; when too few are, the best covered of the rest fill up, with a warning.
    """
    rng = np.random.default_rng([config.seed, 2])
    if config.heldout_views == 0:
        return np.zeros((0, 4, 4)), np.zeros(0)
    candidates, coverage = [], []
    for pose in heldout_candidates(free, trajectory, rng, 8 * config.heldout_views):
        depth = renderer.cast(pose)["t"]
        if np.median(depth) > HELDOUT_MIN_MEDIAN_DEPTH_M and np.mean((depth > 0) & (depth < 0.5)) < 0.02:
            candidates.append(pose)
            coverage.append(observed.coverage(pose))
            if sum(c >= HELDOUT_MIN_COVERAGE for c in coverage) == config.heldout_views:
                break
    coverage_arr = np.asarray(coverage, np.float64)
    good = coverage_arr >= HELDOUT_MIN_COVERAGE
    # Well-covered candidates in the order drawn, then the others best covered first.
    chosen = np.lexsort((np.where(good, 0.0, -coverage_arr), ~good))[: config.heldout_views]
    if good.sum() < config.heldout_views:
        logger.warning(
            "only %d of %d held-out views see surfaces the trajectory observed (>= %.0f%% covered)",
            good.sum(),
            config.heldout_views,
            100 * HELDOUT_MIN_COVERAGE,
        )
    return np.asarray(candidates).reshape(-1, 4, 4)[chosen], coverage_arr[chosen]


def _world(scene: Scene, manhattan_from_cam: np.ndarray) -> np.ndarray:
    world_from_manhattan = np.eye(4)
    world_from_manhattan[:3, :3] = scene.world_from_manhattan
    return world_from_manhattan @ manhattan_from_cam


def _noise_text(config: SynthConfig, heldout: bool) -> str:
    if heldout or not config.noise:
        return "noise-free (exact ray-cast z-depth)"
    n = config.depth_noise
    return (
        f"Kinect-like noise: sigma = {n.sigma_base_m} + {n.sigma_quad_per_m} (z - {n.sigma_offset_m})^2 m, "
        f"disparity quantised to {n.disparity_subpixel} px (baseline {n.baseline_m} m), "
        f"invalid beyond {n.max_depth_m} m, below {n.min_depth_m} m and at depth edges"
    )


def _readme(
    config: SynthConfig,
    scene: Scene,
    camera: Camera,
    n_frames: int,
    heldout_coverage: np.ndarray | None = None,
) -> str:
    """The data set's README; ``heldout_coverage`` (one share per view) makes it the held-out one."""
    heldout = heldout_coverage is not None
    kind = "held-out views (off the trajectory, noise-free depth)" if heldout else "trajectory frames"
    classes = ", ".join(f"{v} {k}" for k, v in SEMANTIC_CLASSES.items())
    rows = [
        ("frames", f"{n_frames} at {config.fps:g} Hz (timestamp = index / {config.fps:g})"),
        ("resolution", f"{camera.width} x {camera.height}"),
        ("rgb", "`rgb/NNNNNN.png`, 8-bit RGB, Lambertian shading"),
        (
            "depth",
            f"`depth/NNNNNN.png`, uint16, {config.depth_scale:g} units per metre, 0 = invalid; "
            + _noise_text(config, heldout),
        ),
        ("semantic", f"`semantic/NNNNNN.png`, uint8: {classes}"),
        (
            "intrinsics",
            f"fx {camera.fx:.2f}, fy {camera.fy:.2f}, cx {camera.cx}, cy {camera.cy}, no distortion",
        ),
        ("ground truth", "`groundtruth.txt`, TUM, camera-to-world, OpenCV axes (x right, y down, z forward)"),
        ("rooms", f"{', '.join(r.name for r in scene.rooms)}; {len(scene.doors)} door(s)"),
    ]
    if heldout:
        shares = ", ".join(f"{100 * c:.0f}%" for c in heldout_coverage)
        rows.append(("coverage", f"share of each view's surface the trajectory's depth observed: {shares}"))
    command = f"mgslam synth --preset {config.preset} --seed {config.seed}"
    lines = [
        f"# synthetic {config.preset} (seed {config.seed}) — {kind}",
        "",
        f"Generated by `{command}` (mgslam.datasets.synthetic).",
        "",
        "| | |",
        "|---|---|",
    ]
    lines += [f"| {key} | {value} |" for key, value in rows]
    lines += [
        "",
        "The world frame is the Manhattan frame rotated by `scene/manhattan.json` (world_from_manhattan);",
        "in the Manhattan frame z is up and the floor is at z = 0. `scene/mesh.ply` is the full scene",
        "mesh in the world frame with a per-face semantic label.",
        "",
    ]
    return "\n".join(lines)


def synthesize(
    config: SynthConfig,
    out_dir: str | Path,
    progress: Callable[[int, int], None] | None = None,
    timer: StageTimer | None = None,
) -> SynthSummary:
    """Generates the data set of ``config`` into ``out_dir`` and returns its summary.

    Args:
        progress: called with ``(frames done, frames in total)`` after each trajectory frame.
        timer: collects per-stage timings (``scene``, ``path``, ``lighting``, ``render``, ``noise``,
            ``stats``, ``write`` (in the writer threads), ``heldout``, ``files``).

    Raises:
        ConfigError: for an unknown preset; DatasetError: when ``out_dir`` may not be replaced.
    """
    timer = timer or StageTimer()
    out_dir = Path(out_dir).resolve()
    staging = staging_folder(out_dir)
    try:
        summary = _generate(config, staging, progress, timer)
        commit_folder(staging, out_dir)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    logger.info(
        "synthetic %s seed %d: %d frames written to %s", config.preset, config.seed, summary.frames, out_dir
    )
    return summary


def _generate(
    config: SynthConfig, staging: Path, progress: Callable[[int, int], None] | None, timer: StageTimer
) -> SynthSummary:
    with timer.stage("scene"):
        scene = build_scene(config)
    n_frames = config.frames or scene.default_frames
    config = replace(config, frames=n_frames)
    camera = synth_camera(config)
    with timer.stage("path"):
        free = FreeSpace(scene)
        path = plan_path(scene, n_frames, config.fps, np.random.default_rng([config.seed, 1]), free)
    if config.first_frames is not None and config.first_frames < n_frames:
        n_frames = config.first_frames
        path = replace(
            path,
            manhattan_from_cam=path.manhattan_from_cam[:n_frames],
            timestamps_s=path.timestamps_s[:n_frames],
        )
    with timer.stage("lighting"):
        renderer = Renderer(
            scene,
            camera,
            config.shadows,
            threads=1 if config.write_threads else 0,
            blur_sigma_px=config.blur_sigma_px,
        )
    grid = FloorGrid(scene)
    make_frame_folders(staging)
    job = _FrameJob(config, scene, renderer, grid, staging)
    results = _run_frames(
        job, path.manhattan_from_cam, config.noise, True, config.write_threads, progress, timer
    )

    with timer.stage("heldout"):
        n = config.depth_noise
        observed = (
            ObservedSurface(renderer, path.manhattan_from_cam, n.min_depth_m, n.max_depth_m)
            if config.heldout_views or config.topdown_views
            else None
        )
        heldout, coverage = _select_heldout(config, free, renderer, path.manhattan_from_cam, observed)
        if len(heldout) < config.heldout_views:
            logger.warning(
                "only %d of %d held-out views found off the trajectory", len(heldout), config.heldout_views
            )
        heldout_folder = staging / "heldout"
        if len(heldout):
            make_frame_folders(heldout_folder)
            heldout_job = _FrameJob(config, scene, renderer, grid, heldout_folder)
            _run_frames(heldout_job, heldout, False, False, config.write_threads, None, StageTimer())
    with timer.stage("topdown"):
        topdown, topdown_coverage = topdown_poses(
            scene, free, observed, np.random.default_rng([config.seed, 4]), config.topdown_views
        )
        if len(topdown) < config.topdown_views:
            logger.warning("only %d of %d top-down views over unseen floor found", len(topdown),
                           config.topdown_views)
        if len(topdown):
            make_frame_folders(staging / "heldout_topdown")
            topdown_job = _FrameJob(config, scene, renderer, grid, staging / "heldout_topdown")
            _run_frames(topdown_job, topdown, False, False, config.write_threads, None, StageTimer())
    summary = _summary(config, scene, path.length_m, grid, results, coverage)
    with timer.stage("files"):
        title = f"synthetic {config.preset} seed {config.seed} (mgslam synth)"
        trajectory = _world(scene, path.manhattan_from_cam)
        readme = _readme(config, scene, camera, n_frames)
        write_sequence_metadata(
            staging, camera, config.depth_scale, path.timestamps_s, trajectory, title, readme
        )
        if len(heldout):
            readme = _readme(config, scene, camera, len(heldout), coverage)
            timestamps = np.arange(len(heldout)) / config.fps
            write_sequence_metadata(
                heldout_folder,
                camera,
                config.depth_scale,
                timestamps,
                _world(scene, heldout),
                f"{title} held-out views",
                readme,
            )
        if len(topdown):
            write_sequence_metadata(
                staging / "heldout_topdown",
                camera,
                config.depth_scale,
                np.arange(len(topdown)) / config.fps,
                _world(scene, topdown),
                f"{title} held-out top-down floor views",
                _readme(config, scene, camera, len(topdown), topdown_coverage),
            )
        _write_scene_files(staging / "scene", config, scene, summary)
    return summary


def _summary(
    config: SynthConfig,
    scene: Scene,
    length_m: float,
    grid: FloorGrid,
    results: list[_FrameResult],
    heldout_coverage: np.ndarray,
) -> SynthSummary:
    counts = np.sum([r.material_counts for r in results], axis=0)[1:]
    share = counts / max(1, counts.sum())
    plain = sum(share[i] for i, m in enumerate(scene.materials) if not m.textured)
    by_name: dict[str, float] = {}
    for material, s in zip(scene.materials, share, strict=True):
        by_name[material.name] = by_name.get(material.name, 0.0) + float(s)
    lo, hi = scene.extent_m
    return SynthSummary(
        preset=config.preset,
        seed=config.seed,
        frames=len(results),
        heldout_views=len(heldout_coverage),
        heldout_min_coverage=float(heldout_coverage.min()) if len(heldout_coverage) else 0.0,
        width=config.width,
        height=config.height,
        extent_m=tuple(float(v) for v in hi - lo),
        path_length_m=length_m,
        floor_area_m2=scene.floor_area_m2,
        floor_seen_fraction=grid.seen_fraction(np.concatenate([r.floor_cells for r in results])),
        plain_pixel_fraction=float(plain),
        orb_keypoints_median=float(np.median([r.orb for r in results if r.orb is not None])),
        material_pixel_share={k: round(v, 4) for k, v in by_name.items()},
        noise=config.noise,
    )


def _write_scene_files(folder: Path, config: SynthConfig, scene: Scene, summary: SynthSummary) -> None:
    mesh = scene.mesh
    colours = np.array([m.image.reshape(-1, 3).mean(axis=0) for m in scene.materials])[mesh.materials]
    write_labelled_mesh_ply(
        folder / "mesh.ply",
        mesh.vertices_m @ scene.world_from_manhattan.T,
        mesh.triangles,
        mesh.labels,
        np.clip(colours + 0.5, 0, 255).astype(np.uint8),
        comment=f"mgslam synthetic {config.preset} seed {config.seed}: full scene mesh, world frame, metres",
    )
    manhattan = {
        "world_from_manhattan": scene.world_from_manhattan.tolist(),
        "up_axis_in_manhattan": [0.0, 0.0, 1.0],
        "floor_height_m": 0.0,
        "rooms": [
            {"name": r.name, "lo_m": list(r.lo_m), "hi_m": list(r.hi_m), "height_m": r.height_m}
            for r in scene.rooms
        ],
        "doors": [
            {
                "rooms": [d.room_a, d.room_b],
                "axis": d.axis,
                "centre_m": d.centre_m,
                "width_m": d.width_m,
                "height_m": d.height_m,
            }
            for d in scene.doors
        ],
        "note": "world points = world_from_manhattan @ manhattan points; Manhattan z is up, floor at z = 0",
    }
    atomic_write_text(folder / "manhattan.json", json.dumps(manhattan, indent=2) + "\n")
    atomic_write_text(folder / "config.yaml", dump_yaml(config))
    atomic_write_text(folder / "stats.json", json.dumps(asdict(summary), indent=2) + "\n")
