"""Tracking on a synthetic sequence with Kinect-like depth noise (generated; slow)."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.config.tracking import tracking_preset
from mgslam.datasets import open_sequence
from mgslam.datasets.synthetic import SynthConfig, synthesize
from mgslam.eval.trajectory import absolute_trajectory_error, associate_poses
from mgslam.tracking import STATE_LOST, Tracker


@pytest.mark.slow
def test_synthetic_room_with_noise_within_1cm_and_never_lost(tmp_path):
    # 120 frames over the preset's whole path: 2.5x the default speed.
    synthesize(SynthConfig(preset="room", seed=3, frames=120, heldout_views=0, texture_size_px=512), tmp_path)
    seq = open_sequence(tmp_path)
    with Tracker(seq.camera, tracking_preset("default")) as tracker:
        states = [tracker.track(frame).state for frame in seq]
        timestamps, poses, _ = tracker.trajectory()
    assert STATE_LOST not in states
    gt_ts, gt_poses = seq.ground_truth()
    pairs = associate_poses(gt_ts, gt_poses, timestamps, poses)
    ate = absolute_trajectory_error(pairs.gt_world_from_cam, pairs.est_world_from_cam)
    assert ate.stats.count == 120
    assert ate.stats.rmse < 0.01
    assert np.isfinite(poses).all()
