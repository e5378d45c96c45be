"""Meshes of a box room with known faces: sugar within 1 cm of the box, floor normals up, TSDF non-empty."""

import dataclasses

import numpy as np
import pytest
import torch
from tests.unit.mesh.scenes import CAMERA, box_distance_m, box_room, box_room_views

from mgslam.config.mesh import MeshConfig
from mgslam.geometry import matrix_to_quat_xyzw
from mgslam.mesh.build import baseline_mesh, sugar_mesh
from mgslam.mesh.flat import FlatGaussians
from mgslam.mesh.floor import find_floor
from mgslam.mesh.inputs import MeshInputs
from mgslam.mesh.refine import refine_flat_gaussians
from mgslam.mesh.views import render_views

FAST = MeshConfig(refine_iters=10, surface_points=20_000, poisson_depth=8)
SIZE = (3.0, 2.4, 2.2)


@pytest.fixture(scope="module")
def box():
    arrays, poses = box_room(SIZE, spacing_m=0.08), box_room_views(SIZE)
    floor = find_floor(arrays, poses, None)
    views = render_views(arrays, CAMERA, poses, floor, floor_band_m=0.05, max_depth_m=6.0)
    inputs = MeshInputs(None, arrays, CAMERA, poses, None)
    return inputs, views, floor


def _box_samples(rng, n=20000):
    """Points on the box faces (uniform per face area)."""
    sx, sy, sz = SIZE
    faces = [(2, 0.0), (2, sz), (1, 0.0), (1, sy), (0, 0.0), (0, sx)]
    areas = np.array([sx * sy, sx * sy, sx * sz, sx * sz, sy * sz, sy * sz])
    which = rng.choice(6, size=n, p=areas / areas.sum())
    points = rng.uniform(0, 1, size=(n, 3)) * np.asarray(SIZE)
    for i, (axis, value) in enumerate(faces):
        points[which == i, axis] = value
    return points


def test_sugar_mesh_of_a_box_lies_within_a_centimetre_and_covers_the_seen_faces(box, rng):
    inputs, views, floor = box
    result = sugar_mesh(inputs, views, floor, FAST)
    vertices = result.mesh.vertices.astype(np.float64)
    assert result.mesh.n_triangles > 1000
    assert np.percentile(np.abs(box_distance_m(vertices, SIZE)), 99) < 0.01
    from scipy.spatial import cKDTree

    samples = _box_samples(rng)
    gaps = cKDTree(vertices).query(samples[samples[:, 2] < 1.5])[0]  # the views look down: no ceiling
    assert np.mean(gaps < 0.03) > 0.9  # a few patches no view sees
    # a flat floor whose normals are up (unsigned: Poisson may orient the whole surface inwards)
    on_floor = (vertices[:, 2] < 0.005) & np.all(
        (vertices[:, :2] > 0.1) & (vertices[:, :2] < np.array(SIZE[:2]) - 0.1), 1
    )
    assert on_floor.sum() > 100
    tilt = np.degrees(np.arccos(np.abs(result.mesh.normals[on_floor, 2].astype(np.float64))))
    assert tilt.mean() < 2.0
    colours = result.mesh.colors[on_floor].astype(float) / 255
    assert np.allclose(np.median(colours, axis=0), (0.6, 0.5, 0.4), atol=0.05)


def test_tsdf_baseline_of_the_box_is_a_non_empty_mesh_near_the_box(box):
    inputs, views, _ = box
    result = baseline_mesh(inputs, views, FAST)
    assert result.mesh.n_triangles > 1000
    assert np.median(np.abs(box_distance_m(result.mesh.vertices.astype(np.float64), SIZE))) < 0.03


def test_floor_normal_term_levels_tilted_floor_gaussians(box):
    inputs, views, floor = box
    arrays = inputs.gaussians
    # every floor Gaussian tilted by 8 degrees about the x axis (a coherent tilt, as a slanted floor)
    angle = np.radians(8.0)
    R = np.array([[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]])
    on_floor = arrays.means[:, 2] < 1e-3
    tilted = arrays.quats_xyzw.copy()
    tilted[on_floor] = matrix_to_quat_xyzw(R)
    arrays = dataclasses.replace(arrays, quats_xyzw=tilted.astype(np.float32))

    def mean_tilt(config):
        flat = FlatGaussians(arrays, 0.5, config.opaque_opacity, config.flat_scale_m)
        refine_flat_gaussians(flat, views, CAMERA, floor, config)
        normals = flat.normals().detach().numpy()[on_floor[flat.source_index.numpy()]]
        return np.degrees(np.arccos(np.clip(np.abs(normals[:, 2]), 0, 1))).mean()

    only_normal = dataclasses.replace(
        FAST,
        refine_iters=36,
        lambda_color=0,
        lambda_depth=0,
        lambda_sdf=0,
        lambda_normal=1.0,
        lr_rotation=1e-2,
    )
    without = dataclasses.replace(only_normal, lambda_normal=0.0)
    assert mean_tilt(without) == pytest.approx(8.0, abs=0.01)
    assert mean_tilt(only_normal) < 4.0


def test_refinement_reduces_the_sdf_of_gaussians_pushed_off_the_surface(box):
    inputs, views, floor = box
    arrays = inputs.gaussians
    on_floor = arrays.means[:, 2] < 1e-3
    lifted = arrays.means.copy()
    lifted[on_floor, 2] += 0.02  # every floor Gaussian 2 cm above the rendered floor
    config = dataclasses.replace(
        FAST,
        refine_iters=24,
        lambda_color=0,
        lambda_depth=0,
        lambda_normal=0,
        lambda_sdf=1.0,
        lr_position_m=1e-3,
    )
    flat = FlatGaussians(
        dataclasses.replace(arrays, means=lifted), 0.5, config.opaque_opacity, config.flat_scale_m
    )
    stats = refine_flat_gaussians(flat, views, CAMERA, floor, config)
    assert stats.last["sdf"] < stats.first["sdf"]
    heights = flat.means.detach().numpy()[on_floor[flat.source_index.numpy()], 2]
    assert torch.isfinite(torch.tensor(heights)).all()
