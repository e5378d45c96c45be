"""Mesh metrics on closed forms: a box against itself, shifted, and tilted floors."""

import numpy as np
import pytest

from mgslam.eval.mesh_pictures import shaded_view
from mgslam.eval.mesh_quality import GroundTruthMesh, evaluate_mesh, sample_surface
from mgslam.io.ply_mesh import TriangleMeshArrays
from mgslam.types import SEMANTIC_CLASSES, Camera


def _box(size=(2.0, 2.0, 2.0), n=8):
    """A closed box of n×n quads per face: vertices, triangles, per-face labels (floor = z 0)."""
    verts, tris, labels = [], [], []
    grid = np.linspace(0, 1, n + 1)
    for axis in range(3):
        for side in (0.0, 1.0):
            a, b = [i for i in range(3) if i != axis]
            base = len(verts)
            for u in grid:
                for v in grid:
                    p = np.zeros(3)
                    p[axis], p[a], p[b] = side, u, v
                    verts.append(p * np.asarray(size))
            for i in range(n):
                for j in range(n):
                    k = base + i * (n + 1) + j
                    tris += [[k, k + 1, k + n + 2], [k, k + n + 2, k + n + 1]]
                    floor = axis == 2 and side == 0.0
                    labels += [SEMANTIC_CLASSES["floor" if floor else "wall"]] * 2
    return np.array(verts), np.array(tris), np.array(labels, np.uint8)


def _truth(vertices, triangles, labels):
    rng = np.random.default_rng(0)
    points, normals, faces = sample_surface(vertices, triangles, 50_000, rng)
    seen = np.ones(len(points), bool)
    return GroundTruthMesh(
        vertices, triangles, labels, np.array([0.0, 0.0, 1.0]), points, normals, labels[faces], seen, seen
    )


def _mesh(vertices, triangles, up_normals=False):
    normals = np.tile([0.0, 0.0, 1.0], (len(vertices), 1)) if up_normals else vertices - vertices.mean(0)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    return TriangleMeshArrays(
        vertices.astype(np.float32),
        triangles.astype(np.int32),
        normals.astype(np.float32),
        np.full((len(vertices), 3), 128, np.uint8),
    )


def test_a_mesh_scored_against_itself_is_perfect():
    v, t, labels = _box()
    quality = evaluate_mesh(_mesh(v, t, up_normals=True), _truth(v, t, labels))
    s = quality.surface
    assert s.accuracy_cm < 1e-3 and s.completion_cm < 1e-3
    assert s.fscore_5cm == 1.0 and s.fscore_2cm == 1.0 and s.completion_ratio == 1.0
    assert s.normal_consistency == pytest.approx(1.0, abs=1e-6)
    assert quality.floor.completion_ratio == 1.0 and quality.floor.normal_error_deg < 1e-3


def test_a_shifted_mesh_has_the_shift_as_error_and_fails_the_2cm_threshold():
    v, t, labels = _box()
    moved = v + np.array([0.0, 0.0, 0.03])  # 3 cm up: top and bottom faces 3 cm off
    quality = evaluate_mesh(_mesh(moved, t, up_normals=True), _truth(v, t, labels))
    s = quality.surface
    assert s.fscore_5cm > 0.95  # everything within 5 cm
    assert 0.6 < s.precision_2cm < 0.73  # top and bottom (a third of the area) are 3 cm off
    assert quality.floor.accuracy_cm == pytest.approx(3.0, abs=0.05)
    # the same shift, undone by gt_from_mesh, scores perfectly
    down = np.eye(4)
    down[2, 3] = -0.03
    assert evaluate_mesh(_mesh(moved, t), _truth(v, t, labels), down).surface.fscore_2cm == 1.0


def test_floor_normal_error_is_the_tilt_of_the_vertex_normals():
    v, t, labels = _box()
    mesh = _mesh(v, t, up_normals=True)
    tilt = np.radians(5.0)
    mesh.normals[:] = np.array([np.sin(tilt), 0.0, np.cos(tilt)], np.float32)
    assert evaluate_mesh(mesh, _truth(v, t, labels)).floor.normal_error_deg == pytest.approx(5.0, abs=1e-3)


def test_shaded_view_shows_the_mesh_in_its_colour_on_white():
    v, t, _ = _box()
    mesh = _mesh(v - 1.0, t)  # box centred at the origin
    camera = Camera(40.0, 40.0, 15.5, 11.5, 32, 24)
    pose = np.eye(4)
    pose[2, 3] = -5.0  # looking along +z at the box
    image = shaded_view(mesh, camera, pose)
    assert image.shape == (24, 32, 3)
    assert np.all(np.abs(image[12, 16].astype(int) - 128) <= 1)  # facing the camera: full shade
    assert np.all(image[0, 0] == 255)


def _floor_mesh(tilt_deg: float, n: int = 40) -> TriangleMeshArrays:
    """A 1.6 m square floor grid at z = 0 rotated by ``tilt_deg`` about the x axis through its centre,
    with the vertex normals Open3D computes from its triangles (as the mesh stage writes them)."""
    import open3d as o3d

    grid = np.linspace(0.2, 1.8, n + 1)
    uu, vv = np.meshgrid(grid, grid, indexing="ij")
    vertices = np.column_stack([uu.ravel(), vv.ravel(), np.zeros(uu.size)])
    t = np.radians(tilt_deg)
    rotation = np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])
    vertices = (vertices - [1.0, 1.0, 0.0]) @ rotation.T + [1.0, 1.0, 0.0]
    k = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).ravel()
    triangles = np.concatenate(
        [np.column_stack([k, k + n + 1, k + 1]), np.column_stack([k + 1, k + n + 1, k + n + 2])]
    )
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(triangles)
    )
    mesh.compute_vertex_normals()
    return TriangleMeshArrays(
        vertices.astype(np.float32),
        triangles.astype(np.int32),
        np.asarray(mesh.vertex_normals, np.float32),
        np.full((len(vertices), 3), 128, np.uint8),
    )


@pytest.mark.parametrize("tilt_deg", [0.0, 3.0])
def test_floor_normal_error_of_a_meshed_floor_is_its_tilt(tilt_deg):
    """Closed form: a flat floor mesh scores 0 deg, the same floor tilted by 3 deg scores 3 deg (the
    floor of a 2 m box; the tilted edges stay within the 5 cm floor-vertex band)."""
    v, t, labels = _box()
    floor = evaluate_mesh(_floor_mesh(tilt_deg), _truth(v, t, labels)).floor
    assert floor.n_floor_vertices > 1000
    assert floor.normal_error_deg == pytest.approx(tilt_deg, abs=1e-3)
