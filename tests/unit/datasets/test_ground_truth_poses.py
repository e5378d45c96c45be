import numpy as np
import pytest

from mgslam.datasets.ground_truth import poses_at
from mgslam.geometry import exp_se3, log_se3


def test_interpolates_between_close_samples_and_refuses_far_ones():
    stamps = np.array([0.0, 0.01, 0.02, 0.5])
    poses = np.stack([exp_se3(np.array([t, 0, 0, 0, 0, 10 * t])) for t in stamps])
    out = poses_at(stamps, poses, np.array([0.01, 0.015, 0.26, 0.515, -0.03, 0.49]))
    np.testing.assert_allclose(out[0], poses[1])  # exact sample
    twist = log_se3(out[1])  # halfway: rotation 0.15 rad about z (slerp), mean translation (linear)
    assert twist[3:] == pytest.approx([0, 0, 0.15])
    np.testing.assert_allclose(out[1][:3, 3], (poses[1][:3, 3] + poses[2][:3, 3]) / 2)
    assert out[2] is None  # inside a 0.48 s gap
    np.testing.assert_allclose(out[3], poses[3])  # past the end, 15 ms from the last sample
    assert out[4] is None  # 30 ms before the first sample
    np.testing.assert_allclose(out[5], poses[3])  # 10 ms before a sample whose neighbour is far
