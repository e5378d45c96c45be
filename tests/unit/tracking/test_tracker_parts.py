"""The tracker's parts alone: motion model, keyframe policy, trajectory history, landmark creation."""

from __future__ import annotations

import dataclasses

import numpy as np

from mgslam.config.tracking import TrackingConfig
from mgslam.geometry import exp_se3, invert
from mgslam.tracking.history import TrajectoryHistory
from mgslam.tracking.keyframe_policy import KeyframeEvidence, need_keyframe
from mgslam.tracking.landmark_creation import add_landmarks
from mgslam.tracking.landmarks import LandmarkTable
from mgslam.tracking.map import Keyframe
from mgslam.tracking.motion_model import MotionModel


def test_motion_model_extrapolates_constant_velocity_and_forgets_across_gaps():
    step = exp_se3(np.array([0.01, 0.0, 0.02, 0.0, 0.03, 0.0]))
    pose0 = exp_se3(np.array([0.1, 0.2, 0.3, 0.1, 0.0, 0.2]))
    model = MotionModel(max_gap=5)
    assert not model.usable(0, 1)
    np.testing.assert_array_equal(model.predict(0, pose0, 1), pose0)  # no velocity: the last pose
    model.update(0, pose0, 2, step @ step @ pose0)  # two frames apart: half per frame
    np.testing.assert_allclose(model.velocity, step, atol=1e-12)
    np.testing.assert_allclose(model.predict(2, pose0, 5), step @ step @ step @ pose0, atol=1e-12)
    assert model.usable(2, 7) and not model.usable(2, 8) and not model.usable(2, 2)
    model.update(2, pose0, 9, pose0)  # beyond max_gap: no velocity
    assert model.velocity is None


def _evidence(**kw) -> KeyframeEvidence:
    base = dict(
        frames_since_keyframe=10, frames_since_relocalisation=1000, n_keyframes=10, n_inliers=300,
        reference_tracked=350, tracked_close=200, untracked_close=10, depth_overlap_low=False,
        mapper_idle=True, mapper_queued=0,
    )  # fmt: skip
    return KeyframeEvidence(**(base | kw))


def test_keyframe_policy_conditions():
    c = TrackingConfig()
    assert not need_keyframe(_evidence(), c)  # tracks 86% of the reference's landmarks
    assert need_keyframe(_evidence(n_inliers=200), c)  # below 75%, mapping idle
    assert not need_keyframe(_evidence(n_inliers=200, mapper_idle=False, mapper_queued=0), c)
    assert need_keyframe(_evidence(n_inliers=200, mapper_idle=False, frames_since_keyframe=30), c)
    assert not need_keyframe(_evidence(n_inliers=12), c)  # too few inliers for the feature rule ...
    assert need_keyframe(_evidence(n_inliers=12, depth_overlap_low=True), c)  # ... depth overlap is
    assert not need_keyframe(_evidence(depth_overlap_low=True, mapper_idle=False, mapper_queued=3), c)
    assert not need_keyframe(_evidence(n_inliers=200, frames_since_relocalisation=5, n_keyframes=40), c)
    strict = dataclasses.replace(c, kf_min_frames=20)
    assert not need_keyframe(_evidence(n_inliers=200, frames_since_keyframe=10), strict)


def _keyframe(kf_id: int, cam_from_world: np.ndarray) -> Keyframe:
    return Keyframe(kf_id, kf_id, float(kf_id), cam_from_world, None, None, np.zeros(0), np.zeros(0))


def test_history_follows_the_reference_keyframe_after_bundle_adjustment():
    kf = _keyframe(0, exp_se3(np.array([0.0, 0.1, 0.0, 0.0, 0.1, 0.0])))
    frame = exp_se3(np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.02])) @ kf.cam_from_world
    history = TrajectoryHistory()
    history.add_tracked(0.0, "ok", kf, frame)
    history.add_lost(0.1, "lost", np.eye(4))
    _, poses, states = history.trajectory()
    np.testing.assert_allclose(poses[0], invert(frame), atol=1e-12)
    correction = exp_se3(np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0]))
    kf.cam_from_world = kf.cam_from_world @ correction  # local BA moves the keyframe
    ts, poses, states = history.trajectory()
    np.testing.assert_allclose(poses[0], invert(frame @ correction), atol=1e-12)
    np.testing.assert_array_equal(poses[1], np.eye(4))
    assert states == ["ok", "lost"] and list(ts) == [0.0, 0.1]


def test_new_landmarks_carry_distance_scale_and_viewing_direction():
    table = LandmarkTable(3)
    centre = np.array([1.0, 0.0, 0.0])
    x = np.array([[1.0, 0.0, 2.0], [4.0, 4.0, 0.0]])
    ids = add_landmarks(
        table, 7, np.array([3, 5]), x, x, np.zeros((2, 32), np.uint8), np.array([1.0, 1.44]), centre
    )
    np.testing.assert_allclose(table.max_distance_m[ids], [2.0, 5.0 * 1.44])
    np.testing.assert_allclose(table.normal[ids], [[0, 0, 1], [0.6, 0.8, 0]])
    np.testing.assert_allclose(table.geometry[ids], x)
    assert table.alive[ids].all()
