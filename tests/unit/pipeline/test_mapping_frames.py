"""MappingFrames: new surface makes a mapping frame, which follows its anchor keyframe's pose."""

from __future__ import annotations

import numpy as np

from mgslam.geometry import exp_se3
from mgslam.pipeline.mapping_frames import MAPPING_FRAME_ID_BASE, MappingFrames
from mgslam.types import Camera

CAMERA = Camera(fx=100.0, fy=100.0, cx=79.5, cy=59.5, width=160, height=120)
WALL = np.full((120, 160), 2.0, np.float32)  # a fronto-parallel wall 2 m away: views 3.2 m wide


def _shifted(x_m: float) -> np.ndarray:
    pose = np.eye(4)
    pose[0, 3] = x_m
    return pose


def test_a_view_of_new_surface_becomes_a_mapping_frame_once():
    frames = MappingFrames(CAMERA, min_seen_fraction=0.8)
    assert frames.propose(0.0, WALL, np.eye(4)) is None  # no keyframe to anchor to yet
    frames.add_keyframe(7, WALL, np.eye(4))
    assert frames.propose(0.1, WALL, _shifted(0.3)) is None  # 90% seen
    frame = frames.propose(0.2, WALL, _shifted(1.6))  # half of it is new
    assert frame is not None and frame.id == MAPPING_FRAME_ID_BASE and frame.anchor_kf == 7
    assert frames.propose(0.3, WALL, _shifted(1.6)) is None  # now it was seen
    assert [f.timestamp for f in frames.frames] == [0.2]


def test_a_mapping_frame_moves_rigidly_with_its_anchor_keyframe():
    frames = MappingFrames(CAMERA, min_seen_fraction=0.8)
    kf_pose = exp_se3(np.array([0.1, 0.0, 0.2, 0.0, 0.05, 0.0]))
    frames.add_keyframe(3, WALL, kf_pose)
    frame_pose = kf_pose @ _shifted(2.0)
    frame = frames.propose(1.0, WALL, frame_pose)
    assert frame is not None
    assert frames.update_keyframes({99: np.eye(4)}) == {}  # another keyframe: nothing moves
    new_kf_pose = exp_se3(np.array([0.0, 0.1, 0.0, 0.02, 0.0, 0.1])) @ kf_pose
    moved = frames.update_keyframes({3: new_kf_pose})
    np.testing.assert_allclose(moved[frame.id], new_kf_pose @ np.linalg.inv(kf_pose) @ frame_pose, atol=1e-12)
    np.testing.assert_allclose(frames.frames[0].world_from_cam, moved[frame.id])


def test_zero_threshold_maps_keyframes_only():
    frames = MappingFrames(CAMERA, min_seen_fraction=0.0)
    frames.add_keyframe(0, WALL, np.eye(4))
    assert frames.propose(0.5, WALL, _shifted(10.0)) is None
