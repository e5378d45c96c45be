"""SE(3) pose graph: Jacobians against finite differences, native vs numpy twin, a loop with drift."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.config.loop import PoseGraphConfig
from mgslam.geometry import exp_se3, invert, log_se3
from mgslam.ops import pose_graph as pg


def _random_pose(rng, t=1.0, r=1.0) -> np.ndarray:
    return exp_se3(np.r_[rng.normal(0, t, 3), rng.normal(0, r, 3)])


def _numeric_jacobians(Ti, Tj, Z, h=1e-6):
    def residual(a, b):
        return log_se3(invert(Z) @ invert(a) @ b)

    Ji, Jj = np.zeros((6, 6)), np.zeros((6, 6))
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        Ji[:, k] = (residual(Ti @ exp_se3(d), Tj) - residual(Ti @ exp_se3(-d), Tj)) / (2 * h)
        Jj[:, k] = (residual(Ti, Tj @ exp_se3(d)) - residual(Ti, Tj @ exp_se3(-d))) / (2 * h)
    return Ji, Jj


@pytest.mark.parametrize("error_scale", [0.0, 1e-5, 0.3, 1.2])
def test_edge_jacobians_match_finite_differences(rng, error_scale):
    for _ in range(5):
        Ti, Tj = _random_pose(rng), _random_pose(rng)
        # the measurement disagrees with the poses by a twist of about error_scale
        Z = invert(Ti) @ Tj @ exp_se3(rng.normal(0, error_scale + 1e-12, 6))
        e, Ji, Jj = pg.pose_graph_edge(Ti, Tj, Z)
        e_ref, Ji_ref, Jj_ref = pg.pose_graph_edge_reference(Ti, Tj, Z)
        Ji_num, Jj_num = _numeric_jacobians(Ti, Tj, Z)
        np.testing.assert_allclose(e, log_se3(invert(Z) @ invert(Ti) @ Tj), atol=1e-9)
        np.testing.assert_allclose(e, e_ref, atol=1e-9)
        np.testing.assert_allclose(Ji, Ji_num, atol=1e-6)
        np.testing.assert_allclose(Jj, Jj_num, atol=1e-6)
        np.testing.assert_allclose(Ji_ref, Ji, atol=1e-9)
        np.testing.assert_allclose(Jj_ref, Jj, atol=1e-9)


def test_right_jacobian_inverse_is_identity_at_zero_and_inverts_the_series(rng):
    np.testing.assert_allclose(pg.se3_right_jacobian_inverse(np.zeros(6)), np.eye(6), atol=1e-12)
    # J_r^-1(xi) applied to a small twist: log(exp(xi) exp(d)) ≈ xi + J_r^-1(xi) d
    xi = rng.normal(0, 0.5, 6)
    d = rng.normal(0, 1e-6, 6)
    np.testing.assert_allclose(
        log_se3(exp_se3(xi) @ exp_se3(d)) - xi, pg.se3_right_jacobian_inverse(xi) @ d, atol=1e-11
    )


def circle_with_drift(rng, n=40, radius_m=3.0, sigma_m=0.01, sigma_deg=0.5, exact=False):
    """Ground-truth poses on a circle, noisy odometry edges chained into drifting initial poses, and one
    loop edge (n-1 -> 0) measuring the truth. With ``exact`` the odometry edges measure the truth too
    (only the initial guess drifted), so the optimum is the truth.

    Returns ``(truth, initial, edges, measurements, information)``.
    """
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    truth = np.stack([exp_se3(np.r_[0.0, 0.0, 0.0, 0.0, 0.0, a + np.pi / 2]) for a in angles])
    truth[:, :3, 3] = np.stack([radius_m * np.cos(angles), radius_m * np.sin(angles), np.zeros(n)], 1)
    edges, z, noisy = [], [], []
    for i in range(n - 1):
        edges.append((i, i + 1))
        rel = invert(truth[i]) @ truth[i + 1]
        noisy.append(rel @ exp_se3(np.r_[rng.normal(0, sigma_m, 3), rng.normal(0, np.deg2rad(sigma_deg), 3)]))
        z.append(rel if exact else noisy[-1])
    initial = [truth[0]]
    for m in noisy:
        initial.append(initial[-1] @ m)
    edges.append((n - 1, 0))
    z.append(invert(truth[n - 1]) @ truth[0])
    odometry = np.diag(np.r_[np.full(3, sigma_m**-2), np.full(3, np.deg2rad(sigma_deg) ** -2)])
    info = np.stack([odometry] * (n - 1) + [100.0 * odometry])  # the verified loop edge is precise
    return truth, np.stack(initial), np.array(edges), np.stack(z), info


def _ate(a, b):
    return float(np.sqrt(np.mean(np.sum((a[:, :3, 3] - b[:, :3, 3]) ** 2, axis=1))))


def test_loop_edge_pulls_a_drifted_circle_back_to_the_truth(rng):
    truth, initial, edges, z, info = circle_with_drift(rng, exact=True)
    fixed = np.zeros(len(truth), bool)
    fixed[0] = True
    poses, stats = pg.optimize_pose_graph(initial, fixed, edges, z, info)
    assert _ate(initial, truth) > 0.1  # metres: the drift opened the loop
    assert _ate(poses, truth) < 1e-6  # the optimum is the truth
    assert stats.converged and stats.final_cost < 1e-12 * stats.initial_cost
    np.testing.assert_allclose(poses[0], initial[0], atol=1e-12)  # the fixed node stays
    R = poses[:, :3, :3]
    np.testing.assert_allclose(
        np.einsum("nij,nkj->nik", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-9
    )


def test_loop_edge_removes_most_of_the_drift_of_noisy_odometry(rng):
    before, after = [], []
    for _ in range(5):
        truth, initial, edges, z, info = circle_with_drift(rng)
        fixed = np.zeros(len(truth), bool)
        fixed[0] = True
        poses, stats = pg.optimize_pose_graph(initial, fixed, edges, z, info)
        assert stats.final_cost < stats.initial_cost
        before.append(_ate(initial, truth))
        after.append(_ate(poses, truth))
    # one loop edge turns the random walk into a bridge: about half of the error goes
    assert np.mean(after) < 0.6 * np.mean(before)


def test_native_matches_the_numpy_twin(rng):
    truth, initial, edges, z, _ = circle_with_drift(rng, n=12, sigma_m=0.03, sigma_deg=2.0)
    # a few extra covisibility edges with full 6x6 information
    extra = np.array([(0, 5), (3, 9), (2, 7)])
    edges = np.concatenate([edges, extra])
    z = np.concatenate([z, np.stack([invert(truth[i]) @ truth[j] for i, j in extra])])
    a = rng.normal(size=(len(edges), 6, 6))
    omega = np.einsum("eij,ekj->eik", a, a) / 6 + np.eye(6)
    fixed = np.zeros(len(truth), bool)
    fixed[[0, 4]] = True
    cfg = PoseGraphConfig(iterations=30)
    native, s_native = pg.optimize_pose_graph(initial, fixed, edges, z, omega, cfg)
    twin, s_twin = pg.optimize_pose_graph_reference(initial, fixed, edges, z, omega, cfg)
    np.testing.assert_allclose(native, twin, atol=1e-7)
    assert s_native.initial_cost == pytest.approx(s_twin.initial_cost, rel=1e-9)
    assert s_native.final_cost == pytest.approx(s_twin.final_cost, rel=1e-6, abs=1e-12)
    assert s_native.final_cost < 0.5 * s_native.initial_cost
    assert s_native.initial_cost == pytest.approx(
        pg.pose_graph_cost_reference(initial, edges, z, omega), rel=1e-12
    )


def test_consistent_graph_does_not_move_and_bad_input_is_refused(rng):
    truth = np.stack([_random_pose(rng) for _ in range(5)])
    edges = np.array([(0, 1), (1, 2), (2, 3), (3, 4), (4, 0)])
    z = np.stack([invert(truth[i]) @ truth[j] for i, j in edges])
    fixed = np.array([1, 0, 0, 0, 0], bool)
    poses, stats = pg.optimize_pose_graph(truth, fixed, edges, z, np.ones(5))
    np.testing.assert_allclose(poses, truth, atol=1e-10)
    assert stats.initial_cost < 1e-20
    with pytest.raises(ValueError, match="fixed"):
        pg.optimize_pose_graph(truth, np.zeros(5, bool), edges, z, np.ones(5))
    with pytest.raises(ValueError, match="missing node"):
        pg.optimize_pose_graph(truth, fixed, np.array([(0, 7)]), z[:1], np.ones(1))
    with pytest.raises(ValueError, match="measurements"):
        pg.optimize_pose_graph(truth, fixed, edges, z[:3], np.ones(5))
