"""Figures of structure completion against a synthetic scene's ground truth (``scene/mesh.ply``).

All distances are measured in the run's world frame after a rigid alignment of the trajectory
(the ground-truth mesh and views are moved by ``est_world_from_gt_world``): its rotation is the
mean rotation between the estimated and the true camera orientations, its translation moves the
true camera centroid onto the estimated one (:func:`mgslam.geometry.pose_alignment`). The ATE's
fit of the positions alone leaves the tilt loose when the camera stays at one height (on the
``partial`` runs 0.8 to 1.1 degree off the orientations' fit, which lifts one end of a 7 m room
12 cm above the other and put the completed ceiling outside the room box);
the camera orientations are what the map was built with and fix the tilt to the tracker's
rotation error. ``ate_alignment_angle_deg`` is the rotation angle between the two fits, and
``observed_floor_tilt_deg`` checks the choice on the map alone: the tilt of the plane fitted to the
input map's floor-labelled Gaussians, under this alignment and under the ATE's. Definitions:

- completion ratio of the floor / ceiling: share of ``N_SAMPLES`` area-uniform samples of the true
  floor (ceiling) faces within ``THRESHOLD_M`` of a Gaussian centre of opacity >= ``MIN_OPACITY``;
  ``_visited``: the same over the rooms the ground-truth trajectory enters (a room behind a door
  the camera never looked through cannot be completed);
- precision: share of those Gaussians within ``THRESHOLD_M`` of a sample of any true surface;
- accuracy / completion (NICE-SLAM, cm): mean distance Gaussians → true samples / samples → Gaussians;
- Manhattan axis error (deg): the largest angle between a true axis and its nearest estimated axis
  (undirected);
- added Gaussians outside the room: farther than ``THRESHOLD_M`` outside every room's box;
- top-down PSNR: held-out views looking straight down at unobserved floor (``heldout_topdown/``),
  rendered from ``map.ply`` (before) and ``map_completed.ply`` (after) at the aligned pose.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

from mgslam.datasets.base import Sequence
from mgslam.datasets.detect import open_sequence
from mgslam.datasets.synthetic.ply import read_labelled_mesh_ply
from mgslam.errors import EvaluationError
from mgslam.eval.image import psnr
from mgslam.eval.run_evaluation import (
    est_from_gt_alignment,
    evaluate_run_trajectory,
    gaussian_params_from_ply,
    read_run,
)
from mgslam.eval.trajectory import TrajectoryEvaluation
from mgslam.geometry import invert
from mgslam.io.ply_gaussians import GaussianArrays, read_gaussian_ply
from mgslam.io.run_dir import RunDirectory
from mgslam.io.structure_file import read_structure
from mgslam.mapping.semantics import decode_semantics
from mgslam.render import render
from mgslam.types import SEMANTIC_CLASSES

N_SAMPLES = 200_000
THRESHOLD_M = 0.05
MIN_OPACITY = 0.3


@dataclass(frozen=True)
class SurfaceFigures:
    """Figures of one map (before or after completion)."""

    floor_completion: float
    ceiling_completion: float
    floor_completion_visited: float
    ceiling_completion_visited: float
    precision: float
    accuracy_cm: float
    completion_cm: float
    n_gaussians: int


@dataclass(frozen=True)
class StructureEvaluation:
    """Before/after figures, the axis error and the top-down PSNR of one completed run."""

    before: SurfaceFigures
    after: SurfaceFigures
    axis_error_deg: float
    ate_alignment_angle_deg: float
    observed_floor_tilt_deg: float | None
    observed_floor_tilt_ate_alignment_deg: float | None
    n_added: int
    n_added_outside_room: int
    topdown_psnr_before_db: float | None
    topdown_psnr_after_db: float | None
    n_topdown_views: int
    visited_rooms: tuple[str, ...]

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class StructureSection:
    """The ``structure_completion`` section of a run's evaluation: the figures of
    :func:`evaluate_structure`, or None where the data set has no scene mesh (the report still shows
    the top-down pictures)."""

    figures: StructureEvaluation | None
    key: str = "structure_completion"
    title: str = "Structure completion"

    def to_dict(self) -> dict:
        return {"ground_truth": False} if self.figures is None else self.figures.to_dict()


def sample_mesh(
    vertices: np.ndarray, triangles: np.ndarray, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``(points n×3, face index n)``: area-uniform samples of a triangle mesh."""
    tri = vertices[triangles].astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    faces = rng.choice(len(tri), n, p=area / area.sum())
    u, v = rng.uniform(size=(2, n))
    flip = u + v > 1
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    t = tri[faces]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0]), faces


def axis_error_deg(R_est: np.ndarray, R_true: np.ndarray) -> float:
    """Largest angle (deg) between a column of ``R_true`` and its nearest column of ``R_est`` (undirected)."""
    cosines = np.abs(np.asarray(R_true).T @ np.asarray(R_est)).max(axis=1)
    return float(np.rad2deg(np.arccos(np.clip(cosines.min(), -1.0, 1.0))))


def est_from_gt_pose_alignment(evaluation: TrajectoryEvaluation) -> np.ndarray:
    """4×4 ``est_world_from_gt_world`` from the associated poses' orientations and centroids
    (:func:`mgslam.geometry.pose_alignment`)."""
    return invert(evaluation.pose_alignment().matrix())


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (deg) of the rotation ``a bᵀ`` between two 3×3 rotations."""
    cosine = (np.trace(np.asarray(a)[:3, :3] @ np.asarray(b)[:3, :3].T) - 1) / 2
    return float(np.rad2deg(np.arccos(np.clip(cosine, -1.0, 1.0))))


def plane_tilt_deg(points: np.ndarray, up: np.ndarray) -> float:
    """Angle (deg) between the normal of the least-squares plane through N×3 ``points`` and ``up``."""
    centred = np.asarray(points, np.float64) - np.mean(points, axis=0)
    normal = np.linalg.svd(centred, full_matrices=False)[2][-1]
    cosine = abs(float(normal @ up)) / float(np.linalg.norm(up))
    return float(np.rad2deg(np.arccos(np.clip(cosine, 0.0, 1.0))))


def _observed_floor_tilt_deg(gaussians: GaussianArrays, est_from_gt: np.ndarray, up_in_gt: np.ndarray):
    """Tilt of the map's floor-labelled Gaussians against the true up axis moved by ``est_from_gt``;
    None without semantic channels or with fewer than 3 floor Gaussians."""
    if gaussians.semantics is None:
        return None
    floor = decode_semantics(gaussians.semantics) == SEMANTIC_CLASSES["floor"]
    if floor.sum() < 3:
        return None
    return plane_tilt_deg(gaussians.means[floor], est_from_gt[:3, :3] @ up_in_gt)


def _figures(
    gaussians: GaussianArrays, samples: np.ndarray, labels: np.ndarray, visited: np.ndarray | None = None
) -> SurfaceFigures:
    opacity = 1 / (1 + np.exp(-gaussians.opacity_logits.astype(np.float64)))
    centres = gaussians.means[opacity >= MIN_OPACITY].astype(np.float64)
    to_map, _ = cKDTree(centres).query(samples, distance_upper_bound=1.0)
    to_truth, _ = cKDTree(samples).query(centres, distance_upper_bound=1.0)
    to_map, to_truth = np.minimum(to_map, 1.0), np.minimum(to_truth, 1.0)

    visited = np.ones(len(samples), bool) if visited is None else visited

    def ratio(kind: str, where: np.ndarray | bool = True) -> float:
        chosen = (labels == SEMANTIC_CLASSES[kind]) & where
        return float(np.mean(to_map[chosen] < THRESHOLD_M)) if chosen.any() else float("nan")

    return SurfaceFigures(
        floor_completion=ratio("floor"),
        ceiling_completion=ratio("ceiling"),
        floor_completion_visited=ratio("floor", visited),
        ceiling_completion_visited=ratio("ceiling", visited),
        precision=float(np.mean(to_truth < THRESHOLD_M)),
        accuracy_cm=100 * float(to_truth.mean()),
        completion_cm=100 * float(to_map.mean()),
        n_gaussians=len(centres),
    )


def _in_rooms(points_m: np.ndarray, rooms: list[dict], margin_m: float) -> np.ndarray:
    """N bool: Manhattan points inside one of the rooms' boxes grown by ``margin_m``."""
    inside = np.zeros(len(points_m), bool)
    for room in rooms:
        lo = np.array([*room["lo_m"], 0.0]) - margin_m
        hi = np.array([*room["hi_m"], room["height_m"]]) + margin_m
        inside |= np.all((points_m >= lo) & (points_m <= hi), axis=1)
    return inside


def _topdown_psnr(run_dir: Path, views: Sequence, est_from_gt: np.ndarray, background) -> tuple[list, list]:
    before_params = gaussian_params_from_ply(RunDirectory(run_dir).map_ply)
    after_params = gaussian_params_from_ply(RunDirectory(run_dir).map_completed_ply)
    _, gt_poses = views.ground_truth()
    before, after = [], []
    for index in range(len(views)):
        frame = views[index]
        pose = est_from_gt @ gt_poses[index]
        with torch.no_grad():
            for params, out in ((before_params, before), (after_params, after)):
                rgb = render(params, views.camera, pose, background=background).color.clamp(0, 1).numpy()
                out.append(psnr(rgb.astype(np.float64), frame.rgb))
    return before, after


def evaluate_structure(run_dir: str | Path, sequence: Sequence) -> StructureEvaluation:
    """Completion figures of a completed run on a synthetic sequence (``mgslam synth`` output).

    Raises:
        EvaluationError: no ground truth, no scene mesh, or the run was not completed.
    """
    run_dir = Path(run_dir)
    files = RunDirectory(run_dir)
    mesh_path = sequence.path / "scene" / "mesh.ply"
    manhattan_path = sequence.path / "scene" / "manhattan.json"
    if not mesh_path.is_file() or not manhattan_path.is_file():
        raise EvaluationError(
            f"{sequence.path}: no scene/mesh.ply and scene/manhattan.json (not an mgslam synth set)"
        )
    run = read_run(run_dir)
    trajectory, note = evaluate_run_trajectory(run, sequence)
    if trajectory is None:
        raise EvaluationError(note)
    est_from_gt = est_from_gt_pose_alignment(trajectory)
    vertices, triangles, face_labels, _ = read_labelled_mesh_ply(mesh_path)
    manhattan = json.loads(manhattan_path.read_text(encoding="utf-8"))
    gt_samples, faces = sample_mesh(vertices, triangles, N_SAMPLES, np.random.default_rng(0))
    samples = gt_samples @ est_from_gt[:3, :3].T + est_from_gt[:3, 3]
    labels = face_labels[faces]
    world_from_manhattan = np.asarray(manhattan["world_from_manhattan"], np.float64)
    gt_cameras_m = sequence.ground_truth()[1][:, :3, 3] @ world_from_manhattan
    visited_rooms = [r for r in manhattan["rooms"] if _in_rooms(gt_cameras_m, [r], 0.0).any()]
    visited = _in_rooms(gt_samples @ world_from_manhattan, visited_rooms, THRESHOLD_M)
    before_map, after_map = read_gaussian_ply(files.map_ply), read_gaussian_ply(files.map_completed_ply)
    structure = read_structure(files.structure_json)
    R_true = est_from_gt[:3, :3] @ np.asarray(manhattan["world_from_manhattan"], np.float64)
    added = after_map.added if after_map.added is not None else np.zeros(len(after_map), bool)
    gt_from_est = np.linalg.inv(est_from_gt)
    added_gt = after_map.means[added].astype(np.float64) @ gt_from_est[:3, :3].T + gt_from_est[:3, 3]
    added_manhattan = added_gt @ world_from_manhattan
    topdown = sequence.path / "heldout_topdown"
    psnr_before = psnr_after = None
    n_views = 0
    if topdown.is_dir():
        views = open_sequence(topdown)
        before, after = _topdown_psnr(run_dir, views, est_from_gt, run.background)
        n_views = len(before)
        psnr_before, psnr_after = float(np.mean(before)), float(np.mean(after))
    up_in_gt = world_from_manhattan[:, 2]
    ate_from_gt = est_from_gt_alignment(trajectory)
    return StructureEvaluation(
        before=_figures(before_map, samples, labels, visited),
        after=_figures(after_map, samples, labels, visited),
        axis_error_deg=axis_error_deg(structure.R_world_from_manhattan, R_true),
        ate_alignment_angle_deg=rotation_angle_deg(est_from_gt, ate_from_gt),
        observed_floor_tilt_deg=_observed_floor_tilt_deg(before_map, est_from_gt, up_in_gt),
        observed_floor_tilt_ate_alignment_deg=_observed_floor_tilt_deg(before_map, ate_from_gt, up_in_gt),
        n_added=int(added.sum()),
        n_added_outside_room=int((~_in_rooms(added_manhattan, manhattan["rooms"], THRESHOLD_M)).sum()),
        topdown_psnr_before_db=psnr_before,
        topdown_psnr_after_db=psnr_after,
        n_topdown_views=n_views,
        visited_rooms=tuple(r["name"] for r in visited_rooms),
    )
