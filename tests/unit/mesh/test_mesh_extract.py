"""Level-set samples of flat Gaussians and the structure-boundary trim (closed forms)."""

import math

import numpy as np
import torch
from tests.unit.mesh.scenes import plane_gaussians

from mgslam.io.structure_file import StructureCalibration
from mgslam.mesh.extract import LEVEL, inside_boundary, level_set_points
from mgslam.mesh.flat import FlatGaussians


def test_level_set_points_lie_on_each_gaussians_ellipse_with_normals_towards_the_camera():
    arrays = plane_gaussians(np.zeros(3), np.eye(3)[0], np.eye(3)[1], (1.0, 0.5), 0.25, (0.2, 0.4, 0.6))
    flat = FlatGaussians(arrays, 0.5, 0.99, 1e-3)
    cameras = np.array([[0.5, 0.25, -2.0]])  # below the plane: normals must point down
    points, normals, colours = level_set_points(flat, 20_000, cameras, torch.Generator().manual_seed(0))
    assert points.shape == (20_000, 3)
    assert np.all(np.abs(points[:, 2]) < 1e-9)
    assert np.allclose(normals, [0.0, 0.0, -1.0])
    assert np.allclose(colours, (0.2, 0.4, 0.6), atol=1e-6)
    # every point within sqrt(-2 log LEVEL) sigma of some Gaussian centre; they fill that disc
    sigma = 0.6 * 0.25
    radius = math.sqrt(-2 * math.log(LEVEL)) * sigma
    offsets = points[:, None, :2] - arrays.means[None, :, :2]
    nearest = np.linalg.norm(offsets, axis=2).min(axis=1)
    assert nearest.max() <= radius + 1e-6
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
