"""Synthetic ground truth is self-consistent: depth, poses, labels and the Manhattan frame agree."""

from __future__ import annotations

import numpy as np
import pytest
from tests.unit.datasets.synthetic.synth_helpers import depth_residuals_m, manhattan, world_points

from mgslam.datasets import open_sequence
from mgslam.ops.pointcloud import backproject_depth
from mgslam.types import SEMANTIC_CLASSES


@pytest.mark.parametrize(("i", "j"), [(0, 1), (5, 7), (16, 17)])
def test_depth_reprojects_into_another_frame_within_a_millimetre(clean_room, i, j):
    path, _ = clean_room
    seq = open_sequence(path)
    residuals = depth_residuals_m(seq[i], seq[j], seq.camera)
    assert residuals.size > 0.1 * seq.camera.width * seq.camera.height
    assert np.median(residuals) < 1e-3
    # A wrong pose convention (here: the identity instead of frame j's pose) is centimetres off.
    wrong = seq[j]
    wrong.world_from_cam = seq[i].world_from_cam @ np.diag([1.0, -1.0, 1.0, 1.0]) @ np.eye(4)
    assert np.median(depth_residuals_m(seq[i], wrong, seq.camera)) > 1e-2


def test_labels_agree_with_geometry_in_the_manhattan_frame(clean_room):
    path, _ = clean_room
    seq = open_sequence(path)
    info = manhattan(path)
    manhattan_from_world = np.asarray(info["world_from_manhattan"]).T
    ceiling_m = {room["height_m"] for room in info["rooms"]}
    heights = {name: [] for name in ("floor", "ceiling", "wall")}
    for frame in (seq[k] for k in range(0, len(seq), 4)):
        points, flat = world_points(frame, seq.camera)
        z = (points @ manhattan_from_world.T)[:, 2]
        labels = frame.semantics.reshape(-1)[flat]
        for name in heights:
            heights[name].append(z[labels == SEMANTIC_CLASSES[name]])
    floor, ceiling, wall = (np.concatenate(heights[n]) for n in ("floor", "ceiling", "wall"))
    assert floor.size > 1000 and ceiling.size > 100 and wall.size > 1000
    # Floor pixels lie on z = 0 (rugs 4 mm above it); ceiling pixels at the room height (lamps 3 cm below).
    assert np.abs(floor).max() < 0.006
    assert np.min(np.abs(ceiling[:, None] - np.array(sorted(ceiling_m))[None]), axis=1).max() < 0.031
    assert wall.min() > -1e-3 and wall.max() < max(ceiling_m) + 1e-3


def test_wall_normals_are_horizontal_and_floor_normals_vertical(clean_room):
    path, _ = clean_room
    seq = open_sequence(path)
    up = np.asarray(manhattan(path)["world_from_manhattan"])[:, 2]
    frame = seq[5]
    _, normals, _ = backproject_depth(frame.depth, seq.camera.fx, seq.camera.fy, seq.camera.cx, seq.camera.cy)
    normals_world = normals.reshape(-1, 3) @ frame.world_from_cam[:3, :3].T
    labels = frame.semantics.reshape(-1)
    has_normal = np.linalg.norm(normals.reshape(-1, 3), axis=1) > 0.5
    floor = has_normal & (labels == SEMANTIC_CLASSES["floor"])
    wall = has_normal & (labels == SEMANTIC_CLASSES["wall"])
    assert np.median(normals_world[floor] @ up) > 0.999
    assert np.median(np.abs(normals_world[wall] @ up)) < 0.01


def test_manhattan_frame_is_an_arbitrary_rotation(clean_room):
    path, _ = clean_room
    rotation = np.asarray(manhattan(path)["world_from_manhattan"])
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(rotation) > 0
    # No Manhattan axis coincides with a world axis (the frame is not axis-aligned).
    assert np.abs(rotation).max() < 0.99
    np.testing.assert_allclose(open_sequence(path).world_from_manhattan(), rotation, atol=1e-9)
