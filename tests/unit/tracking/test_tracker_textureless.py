"""The harder textureless preset: the depth term keeps every frame tracked (the issue's failure)."""

from __future__ import annotations

import dataclasses

from mgslam.config.tracking import tracking_preset
from mgslam.eval.trajectory import absolute_trajectory_error, associate_poses
from mgslam.tracking import STATE_LOST, Tracker


def _run(sequence, config):
    with Tracker(sequence.camera, config) as tracker:
        states = [tracker.track(frame).state for frame in sequence]
        timestamps, poses, _ = tracker.trajectory()
    gt_ts, gt_poses = sequence.ground_truth()
    pairs = associate_poses(gt_ts, gt_poses, timestamps, poses)
    return states, absolute_trajectory_error(pairs.gt_world_from_cam, pairs.est_world_from_cam).stats.rmse


def test_bare_room_is_tracked_without_a_lost_frame(synthetic_bare):
    states, ate_m = _run(synthetic_bare, tracking_preset("default"))
    assert len(states) == 60 and STATE_LOST not in states
    assert ate_m < 0.015


def test_without_the_depth_term_the_bare_room_is_lost(synthetic_bare):
    """Points and lines alone lose most of these 60 frames (kept as proof the preset is hard)."""
    base = tracking_preset("default")
    states, _ = _run(
        synthetic_bare, dataclasses.replace(base, depth=dataclasses.replace(base.depth, enabled=False))
    )
    assert states.count(STATE_LOST) > 20
