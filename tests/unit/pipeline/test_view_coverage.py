"""ViewCoverage: the share of a view that recent keyframes saw, against closed forms on a wall."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.pipeline.view_coverage import ViewCoverage
from mgslam.types import Camera

CAMERA = Camera(fx=100.0, fy=100.0, cx=79.5, cy=59.5, width=160, height=120)
WALL_M = 2.0  # a fronto-parallel wall 2 m in front of the first camera: the view is 3.2 m wide


def _pose(x_m: float = 0.0) -> np.ndarray:
    pose = np.eye(4)
    pose[0, 3] = x_m
    return pose


def _wall_depth() -> np.ndarray:
    return np.full((CAMERA.height, CAMERA.width), WALL_M, np.float32)


def test_nothing_remembered_or_no_depth_counts_as_seen():
    coverage = ViewCoverage(CAMERA)
    assert coverage.seen_fraction(_wall_depth(), _pose()) == 1.0
    coverage.add_keyframe(_wall_depth(), _pose())
    assert coverage.seen_fraction(np.zeros_like(_wall_depth()), _pose()) == 1.0


@pytest.mark.parametrize(("shift_m", "expected"), [(0.0, 1.0), (0.8, 0.75), (1.6, 0.5), (3.3, 0.0)])
def test_a_sideways_step_along_a_wall_leaves_the_overlap_of_the_two_views(shift_m, expected):
    coverage = ViewCoverage(CAMERA)
    coverage.add_keyframe(_wall_depth(), _pose())
    view_width_m = CAMERA.width / CAMERA.fx * WALL_M
    assert expected == pytest.approx(1 - min(shift_m / view_width_m, 1), abs=0.01)
    assert coverage.seen_fraction(_wall_depth(), _pose(shift_m)) == pytest.approx(expected, abs=1 / 40 + 0.01)


def test_points_the_keyframe_saw_at_another_depth_or_not_at_all_are_not_seen():
    coverage = ViewCoverage(CAMERA, depth_tolerance_rel=0.05)
    keyframe_depth = _wall_depth()
    keyframe_depth[:, :80] = 0.0  # the keyframe's left half had no valid depth
    coverage.add_keyframe(keyframe_depth, _pose())
    assert coverage.seen_fraction(_wall_depth(), _pose()) == pytest.approx(0.5, abs=0.03)
    # An object 20% nearer than the wall the keyframe saw: occluded there, so unseen.
    assert coverage.seen_fraction(0.8 * _wall_depth(), _pose()) == 0.0


def test_only_the_last_keyframes_are_remembered():
    coverage = ViewCoverage(CAMERA, n_keyframes=2)
    coverage.add_keyframe(_wall_depth(), _pose())
    assert coverage.seen_fraction(_wall_depth(), _pose()) == 1.0
    coverage.add_keyframe(_wall_depth(), _pose(10.0))
    coverage.add_keyframe(_wall_depth(), _pose(20.0))
    assert coverage.seen_fraction(_wall_depth(), _pose()) == 0.0


def test_a_coarse_grid_stands_for_its_depth_image_and_a_widened_copy_keeps_the_keyframes():
    coverage = ViewCoverage(CAMERA, n_keyframes=1)
    coverage.add_keyframe(_wall_depth(), _pose())
    grid = coverage.grid(_wall_depth())
    assert grid.shape == (30, 40) and np.all(grid == WALL_M)
    assert coverage.seen_fraction(grid, _pose(1.6)) == coverage.seen_fraction(_wall_depth(), _pose(1.6))
    with pytest.raises(ValueError, match="the camera is 160x120"):
        coverage.grid(np.ones((10, 10)))
    wide = coverage.widened(3)
    wide.add_keyframe(grid, _pose(1.6))
    assert len(wide) == 2 and len(coverage) == 1  # the original keeps its one keyframe
    assert wide.seen_fraction(grid, _pose(0.8)) == 1.0 > coverage.seen_fraction(grid, _pose(0.8))
