"""The partial preset at eye height, and the held-out top-down views of floor it never saw."""

from __future__ import annotations

import numpy as np
from tests.unit.datasets.synthetic.synth_helpers import manhattan

from mgslam.datasets import open_sequence
from mgslam.types import SEMANTIC_CLASSES


def _partial(synth):
    return synth("partial", preset="partial", seed=0, frames=30, noise=False, heldout_views=1)


def test_partial_camera_is_at_eye_height_pitched_down(synth):
    path, _ = _partial(synth)
    manhattan_from_world = np.asarray(manhattan(path)["world_from_manhattan"]).T
    _, poses = open_sequence(path).ground_truth()
    heights = (poses[:, :3, 3] @ manhattan_from_world.T)[:, 2]
    forward = poses[:, :3, 2] @ manhattan_from_world.T
    pitch_deg = np.rad2deg(np.arcsin(forward[:, 2]))
    assert heights.min() > 1.35 and heights.max() < 1.8
    assert pitch_deg.max() < -2.0 and pitch_deg.min() > -24.0  # 5-20 deg down plus hand shake


def test_topdown_views_look_straight_down_at_floor(synth):
    path, _ = _partial(synth)
    views = open_sequence(path / "heldout_topdown")
    assert len(views) == 4
    manhattan_from_world = np.asarray(manhattan(path)["world_from_manhattan"]).T
    _, poses = views.ground_truth()
    forward = poses[:, :3, 2] @ manhattan_from_world.T
    np.testing.assert_allclose(forward, np.tile([0.0, 0.0, -1.0], (len(views), 1)), atol=1e-6)
    for index in range(len(views)):
        frame = views[index]
        assert np.mean(frame.semantics == SEMANTIC_CLASSES["floor"]) > 0.5
        assert frame.depth.max() > 1.0
    assert (
        "share of each view's surface the trajectory's depth observed"
        in (path / "heldout_topdown" / "README.md").read_text()
    )
