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
    assert frames.propose(0, 0.0, WALL, np.eye(4)) is None  # no keyframe to anchor to yet
    frames.add_keyframe(7, WALL, np.eye(4))
    assert frames.propose(1, 0.1, WALL, _shifted(0.3)) is None  # 90% seen
    frame = frames.propose(2, 0.2, WALL, _shifted(1.6))  # half of it is new
    assert frame is not None and frame.id == MAPPING_FRAME_ID_BASE and frame.anchor_kf == 7
    assert frames.propose(3, 0.3, WALL, _shifted(1.6)) is None  # now it was seen
    assert [f.timestamp for f in frames.frames] == [0.2]


def test_a_mapping_frame_moves_rigidly_with_its_anchor_keyframe():
    frames = MappingFrames(CAMERA, min_seen_fraction=0.8)
    kf_pose = exp_se3(np.array([0.1, 0.0, 0.2, 0.0, 0.05, 0.0]))
    frames.add_keyframe(3, WALL, kf_pose)
    frame_pose = kf_pose @ _shifted(2.0)
    frame = frames.propose(10, 1.0, WALL, frame_pose)
    assert frame is not None
    assert frames.update_keyframes({99: np.eye(4)}) == {}  # another keyframe: nothing moves
    new_kf_pose = exp_se3(np.array([0.0, 0.1, 0.0, 0.02, 0.0, 0.1])) @ kf_pose
    moved = frames.update_keyframes({3: new_kf_pose})
    np.testing.assert_allclose(moved[frame.id], new_kf_pose @ np.linalg.inv(kf_pose) @ frame_pose, atol=1e-12)
    np.testing.assert_allclose(frames.frames[0].world_from_cam, moved[frame.id])


def test_zero_threshold_maps_keyframes_only():
    frames = MappingFrames(CAMERA, min_seen_fraction=0.0)
    frames.add_keyframe(0, WALL, np.eye(4))
    assert frames.propose(5, 0.5, WALL, _shifted(10.0)) is None


def _pan(frames: MappingFrames, shifts_m: list[float]) -> None:
    """Tracks frames 1.. at these x offsets (none new enough for min_seen_fraction 0.5)."""
    for index, x_m in enumerate(shifts_m, 1):
        assert frames.propose(index, 0.1 * index, WALL, _shifted(x_m), np.array([[index, 0, 0, 0]])) is None


# 30 % new on the right, 40 % new on the left, then 10 % (inside what the first two see).
PAN_M = [0.96, -1.28, 0.32]


def test_the_last_frames_new_surface_becomes_closing_frames_most_new_first():
    frames = MappingFrames(CAMERA, min_seen_fraction=0.5)
    frames.add_keyframe(4, WALL, np.eye(4))
    _pan(frames, PAN_M)
    picked = frames.closing_frames(min_seen_fraction=0.95, max_frames=3)
    assert [pending.index for pending, _ in picked] == [2, 1]  # frame 3 then sees it all
    pending, frame = picked[0]
    assert frame.anchor_kf == 4 and frame.id == MAPPING_FRAME_ID_BASE and frame.timestamp == 0.2
    np.testing.assert_allclose(frame.world_from_cam, _shifted(-1.28), atol=1e-12)
    np.testing.assert_array_equal(pending.line_segments_px, [[2, 0, 0, 0]])
    assert [f.id for f in frames.frames] == [MAPPING_FRAME_ID_BASE, MAPPING_FRAME_ID_BASE + 1]
    assert frames.closing_frames(0.95, 3) == []  # nothing left to pick


def test_closing_frames_respect_the_count_the_threshold_and_a_moved_anchor():
    frames = MappingFrames(CAMERA, min_seen_fraction=0.5)
    frames.add_keyframe(4, WALL, np.eye(4))
    _pan(frames, PAN_M)
    assert frames.closing_frames(0.0, 3) == []  # off
    assert frames.closing_frames(0.55, 3) == []  # 60 % or more of every frame was seen
    # Bundle adjustment moved the keyframe: the closing frame keeps its relative pose.
    moved_kf = exp_se3(np.array([0.0, 0.05, 0.0, 0.0, 0.0, 0.02]))
    frames.update_keyframes({4: moved_kf})
    ((pending, frame),) = frames.closing_frames(0.95, max_frames=1)
    assert pending.index == 2
    np.testing.assert_allclose(frame.world_from_cam, moved_kf @ _shifted(-1.28), atol=1e-12)


def test_a_mapped_frame_clears_the_closing_candidates():
    frames = MappingFrames(CAMERA, min_seen_fraction=0.5)
    frames.add_keyframe(4, WALL, np.eye(4))
    _pan(frames, PAN_M)
    frames.add_keyframe(5, WALL, _shifted(0.32))  # a later keyframe: only frames after it count
    assert frames.closing_frames(0.99, 3) == []
