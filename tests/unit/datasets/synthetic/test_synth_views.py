"""In-memory path views equal the written data set's frames and poses."""

from __future__ import annotations

import numpy as np
from tests.unit.datasets.synthetic.conftest import small_config

from mgslam.datasets import open_sequence
from mgslam.datasets.synthetic.views import render_path_views


def test_in_memory_views_equal_the_written_frames(clean_room):
    path, _ = clean_room
    views = render_path_views(small_config(preset="room", seed=0, frames=24, noise=False, heldout_views=4))
    seq = open_sequence(path)
    assert len(views.rgb) == len(seq) == 24
    assert views.camera == seq.camera
    for i in (0, 11, 23):
        frame = seq[i]
        np.testing.assert_array_equal(views.rgb[i], frame.rgb)
        np.testing.assert_allclose(views.depth_m[i], frame.depth, atol=1.0 / 5000)  # PNG depth units
    _, gt = seq.ground_truth()
    # the sequence's world frame is the Manhattan frame rotated; relative motion is the same
    rel_views = np.linalg.inv(views.manhattan_from_cam[0]) @ views.manhattan_from_cam[10]
    rel_gt = np.linalg.inv(gt[0]) @ gt[10]
    np.testing.assert_allclose(rel_views, rel_gt, atol=1e-4)
