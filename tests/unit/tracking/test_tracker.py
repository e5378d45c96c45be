"""End-to-end tracking on ICL-NUIM office kt0 (../shared/data) and its synthetic twin, the first
frames of the embedded ``room`` preset (so that a fresh clone checks tracking too)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mgslam.config.tracking import tracking_preset
from mgslam.datasets import open_sequence
from mgslam.errors import ConfigError
from mgslam.eval.trajectory import absolute_trajectory_error, associate_poses
from mgslam.tracking import STATE_INIT, STATE_LOST, STATE_OK, Tracker
from mgslam.types import Camera


def _ate_m(sequence, timestamps, poses) -> float:
    gt_ts, gt_poses = sequence.ground_truth()
    pairs = associate_poses(gt_ts, gt_poses, timestamps, poses)
    return absolute_trajectory_error(pairs.gt_world_from_cam, pairs.est_world_from_cam).stats.rmse


@pytest.fixture(params=["synthetic_room", pytest.param("icl_office_kt0", marks=pytest.mark.shared_data)])
def icl(request, shared_sequence):
    """A sequence of 110+ frames with ground truth: ICL office kt0, or the synthetic twin."""
    if request.param == "synthetic_room":
        return request.getfixturevalue("synthetic_room")
    return open_sequence(shared_sequence(request.param))


def test_tracks_36_frames_of_icl_within_1cm(icl):
    # Every third frame: faster motion, so that keyframes are made and bundle-adjusted.
    with Tracker(icl.camera, tracking_preset("default")) as tracker:
        results = [tracker.track(icl[i]) for i in range(0, 108, 3)]
        timestamps, poses, states = tracker.trajectory()
        keyframes = tracker.keyframes()
        points = tracker.map_points()
    assert results[0].state == STATE_INIT and results[0].is_keyframe
    assert all(r.state == STATE_OK for r in results[1:])
    assert min(r.n_point_inliers for r in results[1:]) >= 100
    assert states == [r.state for r in results]
    assert _ate_m(icl, timestamps, poses) < 0.01
    # The online estimates are close to the final (bundle-adjusted) trajectory.
    online = np.array([r.world_from_cam for r in results])
    assert _ate_m(icl, timestamps, online) < 0.015
    assert keyframes[0].id == 0 and len(keyframes) >= 3
    np.testing.assert_allclose(keyframes[0].world_from_cam, np.eye(4), atol=1e-12)
    assert len(points) > 500 and np.isfinite(points).all()
    assert {"extract", "track", "local_map", "total"} <= set(results[5].timings_ms)
    # Keyframes hand their fused segments (px, inside the image) to the mapper's line loss.
    segments = [r.line_segments_px for r in results if r.is_keyframe]
    assert all(s.ndim == 2 and s.shape[1] == 4 for s in segments) and sum(len(s) for s in segments) > 10
    assert all((s[:, 0::2] >= 0).all() and (s[:, 0::2] < icl.camera.width).all() for s in segments)


def test_black_and_depthless_frames_are_lost_and_tracking_continues(icl):
    frames = [icl[i] for i in range(16)]
    black, no_depth = 6, 10
    frames[black] = dataclasses.replace(frames[black], rgb=np.zeros_like(frames[black].rgb))
    frames[no_depth] = dataclasses.replace(frames[no_depth], depth=np.zeros_like(frames[no_depth].depth))
    config = dataclasses.replace(tracking_preset("default"), offline=False)
    tracker = Tracker(icl.camera, config)
    try:
        results = [tracker.track(f) for f in frames]
        tracker.wait_for_mapping(timeout_s=60)
        updates = tracker.pop_pose_updates()
        timestamps, poses, states = tracker.trajectory()
    finally:
        tracker.close()
    lost = [i for i, r in enumerate(results) if r.state == STATE_LOST]
    assert lost == [black, no_depth]
    assert all(np.isfinite(r.world_from_cam).all() for r in results)
    ok = [i for i, s in enumerate(states) if s != STATE_LOST]
    assert len(ok) == 14 and states[0] == STATE_INIT
    assert _ate_m(icl, timestamps[ok], poses[ok]) < 0.01
    # Lost frames report the motion-model prediction, which is close on this smooth sequence.
    assert _ate_m(icl, timestamps, poses) < 0.02
    assert all(np.isfinite(p).all() for p in updates.values())
    assert tracker.pop_pose_updates() == {}


def test_a_sequence_starting_without_depth_initialises_later(icl):
    frames = [icl[i] for i in range(4)]
    frames[0] = dataclasses.replace(frames[0], depth=np.zeros_like(frames[0].depth))
    with Tracker(icl.camera, tracking_preset("default")) as tracker:
        states = [tracker.track(f).state for f in frames]
    assert states == [STATE_LOST, STATE_INIT, STATE_OK, STATE_OK]


def test_distorted_camera_is_rejected():
    camera = Camera(500.0, 500.0, 319.5, 239.5, 640, 480, distortion=(0.1, 0.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match="undistort"):
        Tracker(camera)


def test_relocalises_after_a_jump(icl):
    # Frames 0..14, then frame 30: too far from the last tracked frame for the motion model or
    # the reference keyframe, so the tracker must relocalise against its keyframes.
    frames = [icl[i] for i in range(15)] + [icl[30], icl[31]]
    with Tracker(icl.camera, tracking_preset("default")) as tracker:
        results = [tracker.track(f) for f in frames]
        timestamps, poses, _ = tracker.trajectory()
    assert results[-2].state == STATE_OK and results[-1].state == STATE_OK
    assert results[-2].n_point_inliers >= 50
    assert _ate_m(icl, timestamps, poses) < 0.01


def test_offline_runs_are_deterministic(icl):
    frames = [icl[i] for i in range(0, 60, 3)]
    runs = []
    for _ in range(2):
        with Tracker(icl.camera, tracking_preset("default")) as tracker:
            for f in frames:
                tracker.track(f)
            runs.append(tracker.trajectory()[1])
    np.testing.assert_array_equal(runs[0], runs[1])
