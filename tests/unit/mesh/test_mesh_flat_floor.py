"""Flat Gaussians and the floor reference (structure, labels, geometry, none)."""

import dataclasses
import logging

import numpy as np
import torch
from tests.unit.mesh.scenes import box_room, box_room_views

from mgslam.geometry import quat_xyzw_to_matrix
from mgslam.io.structure_file import StructureCalibration, StructurePlane
from mgslam.mesh.flat import FlatGaussians, facing_normals
from mgslam.mesh.floor import FloorReference, find_floor, planarise_floor


def test_flat_gaussians_pin_the_smallest_axis_and_prune_transparent_ones(rng):
    arrays = box_room(spacing_m=0.2)
    n = len(arrays)
    arrays.log_scales[:] = np.log(rng.uniform(0.01, 0.1, size=(n, 3))).astype(np.float32)
    arrays.quats_xyzw[:] = rng.normal(size=(n, 4)).astype(np.float32)
    arrays.opacity_logits[: n // 4] = -3.0  # opacity 0.05: pruned
    flat = FlatGaussians(arrays, prune_opacity=0.5, opaque_opacity=0.99, flat_scale_m=1e-3)
    assert len(flat) == n - n // 4
    keep = np.arange(n // 4, n)
    axis = np.argmin(arrays.log_scales[keep], axis=1)
    scales = torch.exp(flat.log_scales()).detach().numpy()
    assert np.allclose(scales[np.arange(len(keep)), axis], 1e-3)
    others = np.ones_like(scales, bool)
    others[np.arange(len(keep)), axis] = False
    assert np.allclose(scales[others], np.exp(arrays.log_scales[keep])[others], rtol=1e-6)
    expected = np.stack(
        [
            quat_xyzw_to_matrix(q / np.linalg.norm(q))[:, a]
            for q, a in zip(arrays.quats_xyzw[keep].astype(float), axis, strict=True)
        ]
    )
    assert np.allclose(flat.normals().detach().numpy(), expected, atol=1e-5)
    assert torch.allclose(torch.sigmoid(flat.render_params().opacity_logits), torch.tensor(0.99))
    # the pinned axis gets no gradient
    flat.log_scales().sum().backward()
    assert torch.all(flat.log_scales_free.grad[torch.from_numpy(~others)] == 0)


def test_facing_normals_point_at_the_camera():
    normals = torch.tensor([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    means = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, 5.0]])
    faced = facing_normals(normals, means, torch.tensor([0.0, 0.0, 2.0]))
    assert torch.equal(faced, torch.tensor([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]))


def _tilted(up: np.ndarray, arrays):
    """The box room rotated so that its up axis becomes ``up`` (returns map and poses)."""
    z = up / np.linalg.norm(up)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    poses = box_room_views()
    poses[:, :3, :] = R @ poses[:, :3, :]
    moved = dataclasses.replace(arrays, means=(arrays.means @ R.T).astype(np.float32))
    return moved, poses, R


def test_floor_from_labels_and_from_geometry_find_the_tilted_floor():
    up = np.array([0.2, -0.1, 1.0])
    arrays, poses, R = _tilted(up, box_room(spacing_m=0.1))
    labelled = find_floor(arrays, poses, None)
    assert labelled.source == "semantic" and labelled.labelled
    assert np.degrees(np.arccos(labelled.up_in_world @ R[:, 2])) < 0.1
    assert abs(labelled.height_m) < 1e-3
    unlabelled = find_floor(dataclasses.replace(arrays, semantics=None), poses, None)
    assert unlabelled.source == "geometry" and not unlabelled.labelled
    assert np.degrees(np.arccos(unlabelled.up_in_world @ R[:, 2])) < 0.5
    assert abs(unlabelled.height_m) < 0.01


def test_floor_from_structure_uses_its_up_axis_and_floor_plane():
    arrays = box_room(spacing_m=0.2)
    R = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # Manhattan axis 1 is world z
    structure = StructureCalibration(R, up_axis=1, planes=(StructurePlane("floor", 1, 0.02),))
    floor = find_floor(arrays, box_room_views(), structure)
    assert floor.source == "structure"
    assert np.allclose(floor.up_in_world, [0, 0, 1]) and floor.height_m == 0.02


def test_no_floor_without_labels_structure_or_plane_below_the_cameras(caplog):
    arrays = box_room(spacing_m=0.2)
    below = arrays.means[:, 2] < 1.0
    walls_only = dataclasses.replace(
        arrays,
        means=arrays.means[~below],
        log_scales=arrays.log_scales[~below],
        quats_xyzw=arrays.quats_xyzw[~below],
        opacity_logits=arrays.opacity_logits[~below],
        sh_dc=arrays.sh_dc[~below],
        semantics=None,
    )
    with caplog.at_level(logging.WARNING):
        assert find_floor(walls_only, box_room_views(), None) is None
    assert "floor-normal term is skipped" in caplog.text


def test_planarise_floor_moves_only_near_level_floor_samples_onto_one_plane_of_normal_up(rng):
    """A floor at 0.31 m along a tilted up axis with 5 mm height noise and normals up to 10 deg off;
    a wall through the floor and a table top 0.7 m up must stay where they are."""
    up = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    side = np.cross(up, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    reference = FloorReference(up, 0.30, "structure", False)  # 1 cm below the floor's true height
    n = 2000
    in_plane = rng.uniform(-2, 2, (n, 2)) @ np.stack([side, np.cross(up, side)])
    floor_points = in_plane + (0.31 + rng.normal(0, 0.005, n))[:, None] * up
    tilt = np.radians(rng.uniform(0, 10, n))
    floor_normals = np.cos(tilt)[:, None] * up + np.sin(tilt)[:, None] * side
    floor_normals[: n // 2] *= -1  # the sign is kept
    wall_points = in_plane[:200] + rng.uniform(0.0, 0.02, 200)[:, None] * up
    table_points = in_plane[:200] + 0.7 * up
    points = np.concatenate([floor_points, wall_points, table_points])
    normals = np.concatenate([floor_normals, np.tile(side, (200, 1)), np.tile(up, (200, 1))])
    before_points, before_normals = points.copy(), normals.copy()
    moved = planarise_floor(points, normals, reference, band_m=0.03, max_tilt_deg=20.0)
    assert moved.tolist() == [True] * n + [False] * 400
    heights = points[:n] @ up
    assert np.allclose(heights, np.median(before_points[:n] @ up), atol=1e-12)
    assert abs(heights[0] - 0.31) < 1e-3
    # each sample moved along up only, by its own height offset
    offsets = points[:n] - before_points[:n]
    assert np.allclose(np.cross(offsets, up), 0.0, atol=1e-12)
    assert np.allclose(normals[:n], up * np.sign(before_normals[:n] @ up)[:, None])
    assert np.array_equal(points[n:], before_points[n:]) and np.array_equal(normals[n:], before_normals[n:])
