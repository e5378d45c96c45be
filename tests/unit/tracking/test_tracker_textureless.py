"""The harder textureless preset: the depth term keeps every frame tracked (the issue's failure)."""

from __future__ import annotations

import dataclasses

import pytest

from mgslam.config.tracking import tracking_preset
from mgslam.datasets import open_sequence
from mgslam.datasets.synthetic import SynthConfig, synthesize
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


@pytest.mark.slow
def test_fast_turns_in_the_bare_room_keep_every_frame(tmp_path):
    """bare_fast seed 1 to frame 215 (fast turns, 2-40 point inliers from frame 160): before the
    keyframe depth maps were block medians and depth-tracked keyframes were held in BA, frames
    204-239 were lost (ATE 16.4 cm on all 240 frames)."""
    synthesize(SynthConfig(preset="bare_fast", seed=1, first_frames=215, heldout_views=0), tmp_path)
    states, ate_m = _run(open_sequence(tmp_path), tracking_preset("default"))
    assert len(states) == 215 and STATE_LOST not in states
    assert ate_m < 0.01
