"""Level-set samples of flat Gaussians and the structure-boundary trim (closed forms)."""

import math

import numpy as np
import pytest
import torch
from tests.unit.mesh.scenes import plane_gaussians

from mgslam.config.mesh import MeshConfig
from mgslam.io.structure_file import StructureCalibration
from mgslam.mesh.extract import LEVEL, inside_boundary, level_set_points, planarise_mesh_floor, trim_mesh
from mgslam.mesh.flat import FlatGaussians
from mgslam.mesh.floor import FloorReference


def test_level_set_points_lie_on_each_gaussians_ellipse_with_normals_towards_the_camera():
    arrays = plane_gaussians(np.zeros(3), np.eye(3)[0], np.eye(3)[1], (1.0, 0.5), 0.25, (0.2, 0.4, 0.6))
    flat = FlatGaussians(arrays, 0.5, 0.99, 1e-3)
    cameras = np.array([[0.5, 0.25, -2.0]])  # below the plane: normals must point down
    points, normals, colours, rows = level_set_points(flat, 20_000, cameras, torch.Generator().manual_seed(0))
    assert points.shape == (20_000, 3)
    assert np.all(np.abs(points[:, 2]) < 1e-9)
    assert np.allclose(normals, [0.0, 0.0, -1.0])
    assert np.allclose(colours, (0.2, 0.4, 0.6), atol=1e-6)
    # every point within sqrt(-2 log LEVEL) sigma of some Gaussian centre; they fill that disc
    sigma = 0.6 * 0.25
    radius = math.sqrt(-2 * math.log(LEVEL)) * sigma
    own = np.linalg.norm(points[:, :2] - arrays.means[rows, :2], axis=1)  # rows: each point's Gaussian
    assert own.max() <= radius + 1e-6
    offsets = points[:, None, :2] - arrays.means[None, :, :2]
    nearest = np.linalg.norm(offsets, axis=2).min(axis=1)
    assert nearest.max() > 0.9 * (0.25 / 2)  # the discs are filled out, not only their centres


def test_inside_boundary_is_a_box_in_the_manhattan_frame_with_a_margin():
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # manhattan x = world y
    structure = StructureCalibration(
        R, 2, boundary_min_m=np.array([0.0, 0.0, 0.0]), boundary_max_m=np.array([4.0, 2.0, 3.0])
    )
    world = np.array([[-1.0, 3.9, 1.0], [-1.0, 4.05, 1.0], [-1.0, 4.5, 1.0], [1.0, 1.0, 1.0]])
    # manhattan coordinates are R.T @ world: (y, -x, z)
    assert list(inside_boundary(world, structure, margin_m=0.1)) == [True, True, False, False]
    assert inside_boundary(world, StructureCalibration(R, 2), 0.0).all()


def _plane_mesh(x_max: float, n: int = 20):
    """An open3d grid over [0, x_max] x [0, 1] at z = 0 and its vertices."""
    import open3d as o3d

    xs, ys = np.meshgrid(np.linspace(0, x_max, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    vertices = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    k = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).ravel()
    triangles = np.concatenate(
        [np.column_stack([k, k + n + 1, k + 1]), np.column_stack([k + 1, k + n + 1, k + n + 2])]
    )
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(triangles)
    )
    return mesh, vertices


def test_the_boundary_trims_only_surface_that_no_observed_sample_supports():
    """A 2 m strip whose far half lies outside a 1 m boundary: samples of mapped Gaussians keep their
    surface wherever it is; where only completion's samples lie, the boundary cuts."""
    structure = StructureCalibration(
        np.eye(3), 2, boundary_min_m=np.array([0.0, 0.0, -1.0]), boundary_max_m=np.array([1.0, 1.0, 1.0])
    )
    config = MeshConfig(density_trim_quantile=0.0, support_radius_m=0.1, boundary_margin_m=0.0)
    for observed_far, kept_max_x in ((True, 2.0), (False, 1.0)):
        mesh, vertices = _plane_mesh(2.0)
        points = vertices.copy()
        observed = np.ones(len(points), bool)
        observed[points[:, 0] > 1.0] = observed_far
        colours = np.full_like(points, 0.5)
        trimmed = trim_mesh(mesh, np.ones(len(vertices)), points, colours, config, structure, observed)
        assert np.asarray(trimmed.vertices)[:, 0].max() == pytest.approx(kept_max_x)


def test_planarise_mesh_floor_flattens_a_bumpy_floor_and_leaves_a_raised_step(rng):
    """A 2 m x 1 m grid at z = 0 with 4 mm bumps, and a step 0.2 m up over x > 1.5: the floor
    vertices end on one plane with normals straight up; the step's vertices stay where they were."""
    import open3d as o3d

    mesh, vertices = _plane_mesh(2.0, n=40)
    vertices = vertices.copy()
    floor_part = vertices[:, 0] <= 1.5
    vertices[floor_part, 2] = rng.normal(0.0, 0.004, floor_part.sum())
    vertices[~floor_part, 2] = 0.2
    mesh.vertices = o3d.utility.Vector3dVector(vertices)
    mesh.compute_vertex_normals()
    tilt_before = np.degrees(np.arccos(np.abs(np.asarray(mesh.vertex_normals)[floor_part, 2])))
    assert tilt_before.mean() > 5.0  # the bumps are real
    reference = FloorReference(np.array([0.0, 0.0, 1.0]), 0.01, "structure", False)
    moved = planarise_mesh_floor(mesh, reference, band_m=0.03, max_tilt_deg=45.0)
    after, normals = np.asarray(mesh.vertices), np.asarray(mesh.vertex_normals)
    assert moved == np.sum(floor_part & (vertices[:, 0] < 1.5 - 1e-9))  # the seam column is tilted
    inner = vertices[:, 0] < 1.45
    assert np.ptp(after[inner, 2]) < 1e-12 and abs(after[inner, 2][0]) < 0.002  # median of the bumps
    assert np.allclose(np.abs(normals[inner, 2]), 1.0)
    assert np.array_equal(after[~floor_part], vertices[~floor_part])
