"""Loop correction on the essential graph: edge selection, a drifted circle closed, landmarks moved."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.errors import TrackingError
from mgslam.geometry import exp_se3, invert, log_se3
from mgslam.tracking.essential_graph import close_loop, correct_points, essential_graph_edges


def test_edges_are_tree_loops_and_strong_covisibility_once_each():
    parent = {0: None, 1: 0, 2: 1, 3: 2, 4: 3}
    covis = {(0, 2): 150, (2, 0): 150, (1, 3): 99, (4, 2): 100, (4, 9): 500}
    edges = essential_graph_edges(parent, covis, loop_edges=[(4, 0)])
    assert edges == [(0, 1), (0, 2), (0, 4), (1, 2), (2, 3), (2, 4), (3, 4)]


def _drifted_circle(n=40, radius_m=3.0):
    """True keyframe poses on a circle and the tracker's estimate with a steady drift."""
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    truth = np.stack([exp_se3(np.r_[0.0, 0.0, 0.0, 0.0, 0.0, a + np.pi / 2]) for a in angles])
    truth[:, :3, 3] = np.stack([radius_m * np.cos(angles), radius_m * np.sin(angles), np.zeros(n)], 1)
    drift = exp_se3(np.r_[0.004, 0.002, 0.0, 0.0, 0.002, np.deg2rad(0.3)])
    estimate = [truth[0]]
    for i in range(n - 1):
        estimate.append(estimate[-1] @ invert(truth[i]) @ truth[i + 1] @ drift)
    return truth, np.stack(estimate)


def _ate(poses: dict[int, np.ndarray], truth: np.ndarray) -> float:
    return float(np.sqrt(np.mean([np.sum((poses[k][:3, 3] - truth[k][:3, 3]) ** 2) for k in poses])))


def test_closing_a_drifted_circle_spreads_the_error_and_moves_landmarks():
    truth, estimate = _drifted_circle()
    n = len(truth)
    old = {k: estimate[k] for k in range(n)}
    parent = {0: None} | {k: k - 1 for k in range(1, n)}
    covis = {(k, k + 2): 120 for k in range(n - 2)}
    edges = essential_graph_edges(parent, covis)
    query, candidate = n - 1, 0
    candidate_from_query = invert(truth[candidate]) @ truth[query]  # what verification measured
    result = close_loop(old, edges, query, candidate, candidate_from_query, query_group=[n - 2, n - 3])
    new = result.world_from_cam
    assert set(new) == set(old) and result.edges[-1] == (candidate, query)
    np.testing.assert_allclose(new[candidate], old[candidate], atol=1e-12)  # the gauge
    # the loop closes: the query sits where the loop measurement puts it (to the mm)
    err = log_se3(invert(candidate_from_query) @ invert(new[candidate]) @ new[query])
    assert np.linalg.norm(err[:3]) < 2e-3 and np.linalg.norm(err[3:]) < np.deg2rad(0.1)
    before, after = _ate(old, truth), _ate(new, truth)
    assert before > 0.3 and after < 0.25 * before
    # the local shape survives: consecutive relative poses change by about the drift per step
    for k in range(n - 1):
        step_old = log_se3(invert(old[k]) @ old[k + 1])
        step_new = log_se3(invert(new[k]) @ new[k + 1])
        assert np.linalg.norm(step_new[:3] - step_old[:3]) < 0.03
    # landmarks 1 m in front of keyframes 5 and 35 move with them
    refs = np.array([5, 35, 35])
    points = np.stack([old[k][:3, :3] @ [0, 0, 1.0] + old[k][:3, 3] for k in refs])
    moved = correct_points(points, refs, old, new)
    expected = np.stack([new[k][:3, :3] @ [0, 0, 1.0] + new[k][:3, 3] for k in refs])
    np.testing.assert_allclose(moved, expected, atol=1e-12)
    np.testing.assert_allclose(correct_points(points, np.array([77, 77, 77]), old, new), points)


def test_missing_keyframes_are_refused():
    poses = {0: np.eye(4), 1: np.eye(4)}
    with pytest.raises(TrackingError, match="keyframe 5 has no pose"):
        close_loop(poses, [(0, 1)], 5, 0, np.eye(4))
    with pytest.raises(TrackingError, match="without a pose"):
        close_loop(poses, [(0, 3)], 1, 0, np.eye(4))
