"""Mesh quality against a synthetic scene's ground-truth mesh (NICE-SLAM definitions, DESIGN.md).

Both meshes are sampled uniformly by area (``MESH_SAMPLES`` points each). Distances are exact
point-to-triangle distances to the other mesh (Open3D ``RaycastingScene.compute_closest_points``).

- **accuracy** (cm): mean distance of the predicted samples to the ground truth;
- **completion** (cm): mean distance of the ground-truth samples to the prediction;
  **completion ratio**: share of those closer than 5 cm;
- **precision / recall / F-score** at 5 cm and at 2 cm (the share of predicted samples within the
  threshold, of ground-truth samples within it, and their harmonic mean);
- **normal consistency**: mean ``|n_pred · n_gt|`` at the closest points, averaged both ways.

The ground truth is restricted to the surface the ground-truth trajectory saw (every
``VISIBILITY_EVERY``-th pose, ray-cast visibility within ``VISIBILITY_MAX_DEPTH_M``), as mesh
evaluations of SLAM do: nothing can reconstruct what no camera looked at. Floor figures use the
faces labelled *floor*: completion over the whole floor of the rooms the camera path enters (seen
or not, so that structure completion is measured), accuracy and the normal error (the mean angle
between the vertex normal and the true up axis) over predicted vertices whose closest ground-truth
face is floor.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import open3d as o3d

from mgslam.datasets.synthetic.ply import read_labelled_mesh_ply
from mgslam.errors import DatasetError
from mgslam.io.ply_mesh import TriangleMeshArrays
from mgslam.types import SEMANTIC_CLASSES, Camera

MESH_SAMPLES = 200_000
THRESHOLDS_CM = (5.0, 2.0)
VISIBILITY_EVERY = 5
VISIBILITY_MAX_DEPTH_M = 6.0
#: A ground-truth sample is visible when the ray from a camera hits within this of it.
VISIBILITY_TOLERANCE_M = 0.02
MESH_PROTOCOL = (
    f"mesh: {MESH_SAMPLES} area-uniform samples per mesh, exact point-to-triangle distances; accuracy, "
    "completion (cm), completion ratio (< 5 cm), precision/recall/F-score at 5 and 2 cm, normal "
    f"consistency; ground truth restricted to the surface the GT trajectory saw (every {VISIBILITY_EVERY}th "
    f"pose, ray-cast, <= {VISIBILITY_MAX_DEPTH_M:g} m); floor completion over the whole floor of the rooms "
    "the path enters; floor normal error = mean angle of floor vertex normals to the true up axis"
)


@dataclass(frozen=True)
class SurfaceScores:
    """Accuracy / completion figures of one mesh against one ground-truth region."""

    accuracy_cm: float
    completion_cm: float
    completion_ratio: float
    precision_5cm: float
    recall_5cm: float
    fscore_5cm: float
    precision_2cm: float
    recall_2cm: float
    fscore_2cm: float
    normal_consistency: float

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class FloorScores:
    """Floor-only figures (see the module docstring)."""

    accuracy_cm: float
    completion_cm: float
    completion_ratio: float
    fscore_5cm: float
    normal_error_deg: float
    n_floor_vertices: int

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class MeshQuality:
    """Everything measured on one mesh."""

    n_vertices: int
    n_triangles: int
    surface: SurfaceScores | None
    floor: FloorScores | None

    def to_dict(self) -> dict:
        return {
            "n_vertices": self.n_vertices,
            "n_triangles": self.n_triangles,
            "surface": None if self.surface is None else self.surface.to_dict(),
            "floor": None if self.floor is None else self.floor.to_dict(),
        }


def sample_surface(
    vertices: np.ndarray, triangles: np.ndarray, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` points uniform by area on a triangle mesh: ``(points n×3, face normals n×3, face ids n)``."""
    v = np.asarray(vertices, np.float64)[np.asarray(triangles)]
    cross = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    if len(area) == 0 or area.sum() <= 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, np.int64)
    faces = rng.choice(len(area), size=n, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random(n)), rng.random(n)
    tri = v[faces]
    points = (
        (1 - r1)[:, None] * tri[:, 0] + (r1 * (1 - r2))[:, None] * tri[:, 1] + (r1 * r2)[:, None] * tri[:, 2]
    )
    normals = cross[faces] / np.maximum(2 * area[faces], 1e-30)[:, None]
    return points, normals, faces


class _Closest:
    """Closest points on a triangle mesh (exact), with the face normal there."""

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray) -> None:
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(vertices, np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(triangles, np.uint32)),
        )
        v = np.asarray(vertices, np.float64)[np.asarray(triangles)]
        cross = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        self.face_normals = cross / np.maximum(np.linalg.norm(cross, axis=1), 1e-30)[:, None]

    def query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(distance n, face id n)`` of the closest surface point of each query point."""
        if len(points) == 0:
            return np.zeros(0), np.zeros(0, np.int64)
        result = self.scene.compute_closest_points(o3d.core.Tensor(np.ascontiguousarray(points, np.float32)))
        closest = result["points"].numpy().astype(np.float64)
        faces = result["primitive_ids"].numpy().astype(np.int64)
        return np.linalg.norm(points - closest, axis=1), faces


@dataclass
class GroundTruthMesh:
    """The scene mesh of a synthetic data set, in its world frame, with its evaluation regions.

    Attributes:
        vertices, triangles, labels: the labelled mesh (``scene/mesh.ply``).
        up_in_world: (3,) true up axis.
        points, normals, labels_of_points: ``MESH_SAMPLES`` area-uniform samples.
        observed: per sample, whether the ground-truth trajectory saw it.
        in_rooms: per sample, whether it lies in a room the camera path enters.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    labels: np.ndarray
    up_in_world: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    labels_of_points: np.ndarray
    observed: np.ndarray
    in_rooms: np.ndarray

    def closest(self) -> _Closest:
        return _Closest(self.vertices, self.triangles)


def _visible(
    points: np.ndarray, scene: o3d.t.geometry.RaycastingScene, camera: Camera, world_from_cam: np.ndarray
) -> np.ndarray:
    """Per point: inside the view, within range, and not hidden behind other surface."""
    cam_from_world = np.linalg.inv(world_from_cam)
    in_cam = points @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    z = in_cam[:, 2]
    z_safe = np.where(z > 1e-6, z, 1.0)
    u = camera.fx * in_cam[:, 0] / z_safe + camera.cx
    v = camera.fy * in_cam[:, 1] / z_safe + camera.cy
    candidate = (
        (z > 0.1)
        & (z < VISIBILITY_MAX_DEPTH_M)
        & (u >= -0.5)
        & (u <= camera.width - 0.5)
        & (v >= -0.5)
        & (v <= camera.height - 0.5)
    )
    idx = np.flatnonzero(candidate)
    if len(idx) == 0:
        return candidate
    origin = world_from_cam[:3, 3]
    offsets = points[idx] - origin
    distance = np.linalg.norm(offsets, axis=1)
    rays = np.concatenate([np.broadcast_to(origin, offsets.shape), offsets / distance[:, None]], axis=1)
    hit = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    visible = np.zeros(len(points), bool)
    visible[idx] = hit >= distance - VISIBILITY_TOLERANCE_M
    return visible


def load_ground_truth(
    dataset_path: str | Path, camera: Camera, gt_world_from_cam: np.ndarray, seed: int = 0
) -> GroundTruthMesh | None:
    """The ground truth of a synthetic data set (``scene/mesh.ply`` and ``scene/manhattan.json``), or
    None when the data set has no scene mesh."""
    scene_dir = Path(dataset_path) / "scene"
    mesh_path, manhattan_path = scene_dir / "mesh.ply", scene_dir / "manhattan.json"
    if not mesh_path.is_file():
        return None
    vertices, triangles, labels, _ = read_labelled_mesh_ply(mesh_path)
    try:
        manhattan = json.loads(manhattan_path.read_text(encoding="utf-8"))
        world_from_manhattan = np.asarray(manhattan["world_from_manhattan"], np.float64)
        rooms = [(np.asarray(r["lo_m"], float), np.asarray(r["hi_m"], float)) for r in manhattan["rooms"]]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DatasetError(f"{manhattan_path}: expected world_from_manhattan and rooms ({exc})") from None
    rng = np.random.default_rng(seed)
    points, normals, faces = sample_surface(vertices, triangles, MESH_SAMPLES, rng)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(triangles.astype(np.uint32))
    )
    observed = np.zeros(len(points), bool)
    for pose in gt_world_from_cam[::VISIBILITY_EVERY]:
        observed |= _visible(points, scene, camera, pose)
    in_manhattan = points @ world_from_manhattan
    cams = gt_world_from_cam[:, :3, 3] @ world_from_manhattan
    in_rooms = np.zeros(len(points), bool)
    for lo, hi in rooms:
        entered = np.any(np.all((cams[:, :2] >= lo) & (cams[:, :2] <= hi), axis=1))
        if entered:
            in_rooms |= np.all((in_manhattan[:, :2] >= lo) & (in_manhattan[:, :2] <= hi), axis=1)
    return GroundTruthMesh(
        vertices,
        triangles,
        labels,
        world_from_manhattan[:, 2].copy(),
        points,
        normals,
        labels[faces],
        observed,
        in_rooms,
    )


def _scores(
    pred_to_gt: np.ndarray, gt_to_pred: np.ndarray, normal_dots: tuple[np.ndarray, np.ndarray]
) -> SurfaceScores:
    values = {}
    for tau in THRESHOLDS_CM:
        precision = float(np.mean(pred_to_gt < tau / 100))
        recall = float(np.mean(gt_to_pred < tau / 100))
        f = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
        key = f"{tau:g}cm"
        values |= {f"precision_{key}": precision, f"recall_{key}": recall, f"fscore_{key}": f}
    return SurfaceScores(
        accuracy_cm=100 * float(np.mean(pred_to_gt)),
        completion_cm=100 * float(np.mean(gt_to_pred)),
        completion_ratio=float(np.mean(gt_to_pred < 0.05)),
        normal_consistency=0.5 * (float(np.mean(normal_dots[0])) + float(np.mean(normal_dots[1]))),
        **values,
    )


def evaluate_mesh(
    mesh: TriangleMeshArrays, truth: GroundTruthMesh, gt_from_mesh: np.ndarray | None = None, seed: int = 0
) -> MeshQuality:
    """Scores ``mesh`` (in the run's world; ``gt_from_mesh`` 4×4 maps it into the ground truth's)."""
    vertices = np.asarray(mesh.vertices, np.float64)
    vertex_normals = np.asarray(mesh.normals, np.float64)
    if gt_from_mesh is not None:
        vertices = vertices @ gt_from_mesh[:3, :3].T + gt_from_mesh[:3, 3]
        vertex_normals = vertex_normals @ gt_from_mesh[:3, :3].T
    if mesh.n_triangles == 0:
        return MeshQuality(mesh.n_vertices, 0, None, None)
    rng = np.random.default_rng(seed)
    pred_points, pred_normals, _ = sample_surface(vertices, mesh.triangles, MESH_SAMPLES, rng)
    gt_closest, pred_closest = truth.closest(), _Closest(vertices, mesh.triangles)
    pred_to_gt, gt_face = gt_closest.query(pred_points)
    seen = truth.observed
    gt_to_pred, pred_face = pred_closest.query(truth.points)
    dots_pred = np.abs((pred_normals * gt_closest.face_normals[gt_face]).sum(1))
    dots_gt = np.abs((truth.normals * pred_closest.face_normals[pred_face]).sum(1))
    surface = _scores(pred_to_gt, gt_to_pred[seen], (dots_pred, dots_gt[seen]))
    floor = _floor_scores(vertices, vertex_normals, pred_to_gt, gt_face, gt_to_pred, truth, gt_closest)
    return MeshQuality(mesh.n_vertices, mesh.n_triangles, surface, floor)


def _floor_scores(
    vertices, vertex_normals, pred_to_gt, gt_face, gt_to_pred, truth: GroundTruthMesh, gt_closest: _Closest
) -> FloorScores | None:
    floor_id = SEMANTIC_CLASSES["floor"]
    region = (truth.labels_of_points == floor_id) & truth.in_rooms
    if not region.any():
        return None
    floor_pred = truth.labels[gt_face] == floor_id
    v_dist, v_face = gt_closest.query(vertices)
    floor_vertices = (truth.labels[v_face] == floor_id) & (v_dist < 0.05)
    unit = vertex_normals[floor_vertices] / np.maximum(
        np.linalg.norm(vertex_normals[floor_vertices], axis=1, keepdims=True), 1e-12
    )
    angles = np.degrees(np.arccos(np.clip(np.abs(unit @ truth.up_in_world), 0, 1)))
    precision = float(np.mean(pred_to_gt[floor_pred] < 0.05)) if floor_pred.any() else 0.0
    recall = float(np.mean(gt_to_pred[region] < 0.05))
    return FloorScores(
        accuracy_cm=100 * float(np.mean(pred_to_gt[floor_pred])) if floor_pred.any() else float("nan"),
        completion_cm=100 * float(np.mean(gt_to_pred[region])),
        completion_ratio=recall,
        fscore_5cm=2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0,
        normal_error_deg=float(np.mean(angles)) if len(angles) else float("nan"),
        n_floor_vertices=int(floor_vertices.sum()),
    )


def run_mesh_files(run_root: str | Path) -> dict[str, Path]:
    """The meshes of a run folder by file name: ``mesh.ply`` and any ``mesh_<method>.ply``."""
    root = Path(run_root)
    return {path.name: path for path in sorted(root.glob("mesh*.ply")) if path.is_file()}


def evaluate_run_meshes(
    run_root: str | Path,
    dataset_path: str | Path,
    camera: Camera,
    gt_world_from_cam: np.ndarray,
    gt_from_est: np.ndarray | None,
) -> dict | None:
    """Scores every mesh of a run against its synthetic data set's scene mesh.

    Args:
        run_root: the run folder (``mesh.ply``, ``mesh_tsdf.ply``, ...).
        dataset_path: the data set (``scene/mesh.ply``, ``scene/manhattan.json``).
        camera: the data set's camera; ``gt_world_from_cam``: its ground-truth poses (N×4×4).
        gt_from_est: 4×4 map from the run's world into the ground truth's (the trajectory's pose
            alignment, :meth:`mgslam.eval.trajectory.TrajectoryEvaluation.pose_alignment`).

    Returns:
        ``{"protocol", "meshes": {file name: MeshQuality.to_dict()}}``, or None when the run has no
        mesh or the data set no scene mesh.
    """
    from mgslam.io.ply_mesh import read_mesh_ply

    files = run_mesh_files(run_root)
    if not files:
        return None
    truth = load_ground_truth(dataset_path, camera, gt_world_from_cam)
    if truth is None:
        return None
    quality = {name: evaluate_mesh(read_mesh_ply(f), truth, gt_from_est) for name, f in files.items()}
    meshes = {name: q.to_dict() for name, q in quality.items()}
    return {"protocol": MESH_PROTOCOL, "aligned": gt_from_est is not None, "meshes": meshes}


@dataclass
class MeshSection:
    """The ``mesh`` section of a run's evaluation: :func:`evaluate_run_meshes`'s scores."""

    scores: dict
    key: str = "mesh"
    title: str = "Mesh"

    def to_dict(self) -> dict:
        return self.scores
