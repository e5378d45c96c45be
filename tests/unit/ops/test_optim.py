"""Native pose optimisation / local BA against numpy twins, finite differences and ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.geometry import exp_se3, invert, log_se3
from mgslam.ops import optim

SETTINGS = optim.SolverSettings(fx=525.0, fy=520.0, cx=319.5, cy=239.5, bf=40.0, beta=0.2)


def _pose(rng, scale_t=0.3, scale_r=0.3) -> np.ndarray:
    return exp_se3(np.concatenate([rng.normal(0, scale_t, 3), rng.normal(0, scale_r, 3)]))


def _points_in_view(rng, cam_from_world, n) -> np.ndarray:
    """N world points inside the image at depths 1-5 m."""
    z = rng.uniform(1.0, 5.0, n)
    u = rng.uniform(20, 620, n)
    v = rng.uniform(20, 460, n)
    x_cam = np.stack([(u - SETTINGS.cx) / SETTINGS.fx * z, (v - SETTINGS.cy) / SETTINGS.fy * z, z], 1)
    world_from_cam = invert(cam_from_world)
    return x_cam @ world_from_cam[:3, :3].T + world_from_cam[:3, 3]


def _project(cam_from_world, x_w):
    x = x_w @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    u = SETTINGS.fx * x[:, 0] / x[:, 2] + SETTINGS.cx
    v = SETTINGS.fy * x[:, 1] / x[:, 2] + SETTINGS.cy
    return np.stack([u, v], 1), x


def _point_obs(cam_from_world, x_w, stereo=True) -> np.ndarray:
    uv, x = _project(cam_from_world, x_w)
    ur = uv[:, 0] - SETTINGS.bf / x[:, 2] if stereo else -np.ones(len(x))
    return np.concatenate([uv, ur[:, None]], 1)


def _line_obs(cam_from_world, lines_w, rng, shrink=0.2):
    """Observed 2D lines and 3D segments: sub-segments of the true ones (endpoints differ)."""
    p_w, q_w = lines_w[:, :3], lines_w[:, 3:]
    s0 = rng.uniform(0, shrink, (len(lines_w), 1))
    s1 = 1 - rng.uniform(0, shrink, (len(lines_w), 1))
    a_w = p_w + s0 * (q_w - p_w)
    b_w = p_w + s1 * (q_w - p_w)
    (pa, xa), (pb, xb) = _project(cam_from_world, a_w), _project(cam_from_world, b_w)
    return optim.image_lines(pa, pb), np.concatenate([xa, xb], 1)


def _lines_in_view(rng, cam_from_world, n) -> np.ndarray:
    a = _points_in_view(rng, cam_from_world, n)
    b = _points_in_view(rng, cam_from_world, n)
    return np.concatenate([a, b], 1)


def _pose_error(a, b):
    d = a @ invert(b)
    twist = log_se3(d)
    return np.linalg.norm(invert(a)[:3, 3] - invert(b)[:3, 3]), np.degrees(np.linalg.norm(twist[3:]))


# ---- residuals and Jacobians ---------------------------------------------------------------------


def _numeric_jacobians(fn, pose, x0, x1, eps=1e-6):
    """Central differences of fn(pose, x0, x1) in the left twist and in x0 / x1."""
    j_pose = []
    for k in range(6):
        d = np.zeros(6)
        d[k] = eps
        j_pose.append((fn(exp_se3(d) @ pose, x0, x1) - fn(exp_se3(-d) @ pose, x0, x1)) / (2 * eps))
    j0, j1 = [], []
    for k in range(3):
        d = np.zeros(3)
        d[k] = eps
        j0.append((fn(pose, x0 + d, x1) - fn(pose, x0 - d, x1)) / (2 * eps))
        j1.append((fn(pose, x0, x1 + d) - fn(pose, x0, x1 - d)) / (2 * eps))
    return np.array(j_pose).T, np.array(j0).T, np.array(j1).T


@pytest.mark.parametrize("kind", [optim.KIND_POINT, optim.KIND_POINT_DEPTH])
def test_point_blocks_match_twin_and_finite_differences(rng, kind):
    twin_fn = (
        optim.point_residual_reference if kind == optim.KIND_POINT else optim.point_depth_residual_reference
    )
    for _ in range(5):
        pose = _pose(rng)
        x = _points_in_view(rng, pose, 1)[0]
        obs = _point_obs(pose, x[None])[0] + rng.normal(0, 2.0, 3)
        e, jp, jl, info = optim.linearize_block(SETTINGS, kind, pose, x, x, obs, info=0.5)
        assert info["dim"] == (2 if kind == optim.KIND_POINT else 1) and info["valid"]
        twin = twin_fn(SETTINGS, pose, x, obs)
        np.testing.assert_allclose(e, twin, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(info["chi2"], 0.5 * twin @ twin, rtol=1e-10)
        fd_pose, fd_x, _ = _numeric_jacobians(
            lambda p, a, b, o=obs, f=twin_fn: f(SETTINGS, p, a, o), pose, x, x
        )
        np.testing.assert_allclose(jp, fd_pose, rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(jl, fd_x, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("kind", [optim.KIND_LINE_2D, optim.KIND_LINE_3D])
def test_line_blocks_match_twin_and_finite_differences(rng, kind):
    for _ in range(5):
        pose = _pose(rng)
        line_w = _lines_in_view(rng, pose, 1)[0]
        p, q = line_w[:3], line_w[3:]
        l2d, l3d = _line_obs(pose, line_w[None], rng)
        # Observe from a slightly different pose so that residuals are nonzero.
        obs_pose = exp_se3(rng.normal(0, 0.01, 6)) @ pose
        l2d, l3d = _line_obs(obs_pose, line_w[None], rng)
        obs = l2d[0] if kind == optim.KIND_LINE_2D else l3d[0]
        twin_fn = (
            optim.line2d_residual_reference if kind == optim.KIND_LINE_2D else optim.line3d_residual_reference
        )
        e, jp, jl, info = optim.linearize_block(SETTINGS, kind, pose, p, q, obs)
        assert info["dim"] == 2 and info["valid"]
        np.testing.assert_allclose(e, twin_fn(SETTINGS, pose, p, q, obs), rtol=1e-10, atol=1e-10)
        fd_pose, fd_p, fd_q = _numeric_jacobians(
            lambda T, a, b, f=twin_fn, o=obs: f(SETTINGS, T, a, b, o), pose, p, q
        )
        np.testing.assert_allclose(jp, fd_pose, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(jl[0], fd_p[0], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(jl[1], fd_q[1], rtol=1e-5, atol=1e-6)
        # Row 0 depends only on P, row 1 only on Q.
        np.testing.assert_allclose(fd_p[1], 0, atol=1e-8)
        np.testing.assert_allclose(fd_q[0], 0, atol=1e-8)


def test_huber_weight_and_invalid_block():
    pose = np.eye(4)
    x = np.array([0.1, 0.2, 2.0])
    obs = _point_obs(pose, x[None], stereo=False)[0] + [10.0, 0.0, 0.0]
    _, _, _, info = optim.linearize_block(SETTINGS, optim.KIND_POINT, pose, x, x, obs, robust=True)
    assert info["chi2"] == pytest.approx(100.0)
    assert info["weight_info"] == pytest.approx(np.sqrt(optim.CHI2_2DOF) / 10.0)
    assert info["cost"] == pytest.approx(2 * np.sqrt(optim.CHI2_2DOF) * 10 - optim.CHI2_2DOF)
    _, _, _, behind = optim.linearize_block(SETTINGS, optim.KIND_POINT, pose, -x, -x, obs)
    assert not behind["valid"]


def test_image_lines_are_normalised_and_pass_through_endpoints(rng):
    p, q = rng.uniform(0, 600, (10, 2)), rng.uniform(0, 600, (10, 2))
    lines = optim.image_lines(p, q)
    np.testing.assert_allclose(np.linalg.norm(lines[:, :2], axis=1), 1.0)
    np.testing.assert_allclose(np.sum(lines[:, :2] * p, 1) + lines[:, 2], 0, atol=1e-9)
    np.testing.assert_allclose(np.sum(lines[:, :2] * q, 1) + lines[:, 2], 0, atol=1e-9)


# ---- pose optimisation ---------------------------------------------------------------------------


def _pose_problem(rng, n_points, n_lines, noise_px=0.0, shrink=0.2):
    truth = _pose(rng)
    pts = _points_in_view(rng, truth, n_points)
    p_obs = _point_obs(truth, pts)
    p_obs[:, :2] += rng.normal(0, noise_px, (n_points, 2))
    lines_w = _lines_in_view(rng, truth, n_lines)
    l2d, l3d = _line_obs(truth, lines_w, rng, shrink)
    points = optim.PointObservations(p_obs, np.ones(n_points))
    lines = optim.LineObservations(l2d, np.ones(n_lines), l3d, np.full(n_lines, 1e4))
    return truth, pts, points, lines_w, lines


@pytest.mark.parametrize(
    ("n_points", "n_lines", "use_2d", "use_3d", "beta"),
    [
        (200, 0, False, False, 0.2),
        (0, 60, True, False, 0.2),
        (0, 60, False, True, 0.0),
        (0, 60, True, True, 0.0),
        (150, 40, True, True, 0.0),
    ],
)
def test_pose_optimisation_recovers_perturbed_pose(rng, n_points, n_lines, use_2d, use_3d, beta):
    # Observed segments are random sub-segments of the map lines: e_3D and the 2D distances are
    # exact at the true pose, e_P is not (so beta = 0 here; see the test below for beta > 0).
    truth, pts, points, lines_w, lines = _pose_problem(rng, n_points, n_lines)
    if not use_2d:
        lines.info_2d[:] = 0
    if not use_3d:
        lines.info_3d[:] = 0
    start = exp_se3(np.array([0.05, -0.04, 0.03, 0.03, -0.02, 0.04])) @ truth
    settings = optim.SolverSettings(**{**SETTINGS.__dict__, "beta": beta})
    pose, result = optim.optimize_pose(settings, start, pts, points, lines_w, lines)
    dt_m, dr_deg = _pose_error(pose, truth)
    assert dt_m < 1e-3 and dr_deg < 0.01, (dt_m, dr_deg, result.stats)
    assert result.point_inlier.all() and result.line_inlier.all()


def test_pose_optimisation_3d_lines_with_endpoint_term(rng):
    # Observed endpoints correspond to the map endpoints: e_3D + beta e_P vanishes at the truth.
    truth, pts, points, lines_w, lines = _pose_problem(rng, 0, 40, shrink=0.0)
    lines.info_2d[:] = 0
    start = exp_se3(np.array([0.04, 0.03, -0.05, -0.02, 0.03, 0.01])) @ truth
    pose, result = optim.optimize_pose(SETTINGS, start, pts, points, lines_w, lines)
    dt_m, dr_deg = _pose_error(pose, truth)
    assert dt_m < 1e-3 and dr_deg < 0.01, (dt_m, dr_deg, result.stats)
    assert result.line_inlier.all()


def test_pose_optimisation_flags_outliers(rng):
    truth, pts, points, lines_w, lines = _pose_problem(rng, 300, 60, noise_px=0.5)
    bad_p = rng.choice(300, 60, replace=False)
    points.obs[bad_p, :2] += rng.uniform(20, 60, (60, 2)) * rng.choice([-1, 1], (60, 2))
    points.obs[bad_p, 2] = points.obs[bad_p, 0] - 5.0
    bad_l = rng.choice(60, 10, replace=False)
    lines.obs_2d[bad_l] = optim.image_lines(rng.uniform(0, 600, (10, 2)), rng.uniform(0, 400, (10, 2)))
    lines.obs_3d[bad_l] += rng.normal(0, 0.3, (10, 6))
    start = exp_se3(np.array([0.03, 0.02, -0.03, 0.02, 0.01, -0.02])) @ truth
    pose, result = optim.optimize_pose(SETTINGS, start, pts, points, lines_w, lines)
    dt_m, dr_deg = _pose_error(pose, truth)
    assert dt_m < 5e-3 and dr_deg < 0.1
    assert not result.point_inlier[bad_p].any()
    assert result.point_inlier.sum() >= 300 - 60 - 10
    assert not result.line_inlier[bad_l].any()
    assert result.stats["n_outliers"] >= 70


def test_bad_depth_drops_only_the_stereo_block(rng):
    truth, pts, points, lines_w, lines = _pose_problem(rng, 200, 0)
    bad = rng.choice(200, 60, replace=False)
    points.obs[bad, 2] -= rng.uniform(5, 20, 60)  # wrong depth, right pixel
    start = exp_se3(np.array([0.02, -0.01, 0.02, 0.01, 0.02, -0.01])) @ truth
    pose, result = optim.optimize_pose(SETTINGS, start, pts, points, lines_w, lines)
    dt_m, dr_deg = _pose_error(pose, truth)
    assert dt_m < 1e-3 and dr_deg < 0.01
    assert result.point_inlier.all()


def test_pose_optimisation_respects_use_flags(rng):
    truth, pts, points, lines_w, lines = _pose_problem(rng, 100, 10)
    use = np.ones(100, bool)
    use[:50] = False
    points.obs[:50, :2] += 100.0  # garbage that must be ignored
    start = exp_se3(np.full(6, 0.01)) @ truth
    pose, result = optim.optimize_pose(SETTINGS, start, pts, points, lines_w, lines, point_use=use)
    assert _pose_error(pose, truth)[0] < 1e-3
    assert not result.point_inlier[:50].any() and result.point_inlier[50:].all()


def test_pose_optimisation_checks_shapes():
    with pytest.raises(ValueError, match="cam_from_world"):
        optim.optimize_pose(SETTINGS, np.eye(3), np.zeros((0, 3)), optim.empty_points())
    with pytest.raises(ValueError, match="same length"):
        optim.optimize_pose(
            SETTINGS, np.eye(4), np.zeros((2, 3)), optim.PointObservations(np.zeros((3, 3)), np.ones(3))
        )


# ---- local bundle adjustment ----------------------------------------------------------------------


def _ba_problem(rng, n_cams=6, n_points=300, n_lines=40):
    """A camera moving sideways around a box of points and lines seen by all cameras."""
    truth = []
    for k in range(n_cams):
        world_from_cam = exp_se3(np.array([0.15 * k, 0.02 * k, 0.0, 0.0, -0.03 * k, 0.01 * k]))
        truth.append(invert(world_from_cam))
    truth = np.array(truth)
    mid = truth[n_cams // 2]
    pts = _points_in_view(rng, mid, n_points)
    lines_w = _lines_in_view(rng, mid, n_lines)
    p_obs, p_idx, l2d, l3d, l_idx = [], [], [], [], []
    for k, pose in enumerate(truth):
        uv, x = _project(pose, pts)
        ok = (x[:, 2] > 0.1) & (uv[:, 0] > 0) & (uv[:, 0] < 640) & (uv[:, 1] > 0) & (uv[:, 1] < 480)
        obs = _point_obs(pose, pts)
        obs[:, :2] += rng.normal(0, 0.3, (n_points, 2))
        p_obs.append(obs[ok])
        p_idx.append(np.stack([np.full(ok.sum(), k), np.nonzero(ok)[0]], 1))
        a, b = _line_obs(pose, lines_w, rng)
        l2d.append(a)
        l3d.append(b)
        l_idx.append(np.stack([np.full(n_lines, k), np.arange(n_lines)], 1))
    points = optim.PointObservations(np.concatenate(p_obs), None, np.concatenate(p_idx).astype(np.int32))
    points.info = np.ones(len(points.obs))
    lines = optim.LineObservations(
        np.concatenate(l2d),
        np.ones(n_cams * n_lines),
        np.concatenate(l3d),
        np.full(n_cams * n_lines, 1e4),
        np.concatenate(l_idx).astype(np.int32),
    )
    return truth, pts, lines_w, points, lines


def _ba_errors(poses, truth, pts, pts_true, lns, lns_true):
    dt = [_pose_error(a, b)[0] for a, b in zip(poses, truth, strict=True)]
    return max(dt), np.median(np.linalg.norm(pts - pts_true, axis=1)), np.median(np.abs(lns - lns_true))


def test_local_ba_reduces_pose_and_landmark_errors(rng):
    truth, pts_true, lines_true, points, lines = _ba_problem(rng)
    n = len(truth)
    poses = np.array([exp_se3(rng.normal(0, 0.01, 6)) @ p for p in truth])
    poses[0] = truth[0]
    poses[1] = truth[1]
    pts = pts_true + rng.normal(0, 0.03, pts_true.shape)
    lns = lines_true + rng.normal(0, 0.03, lines_true.shape)
    # Corrupt a few observations: BA must flag them.
    bad = rng.choice(len(points.obs), 20, replace=False)
    points.obs[bad, :2] += 40.0
    fixed = np.zeros(n, np.uint8)
    fixed[:2] = 1
    before = _ba_errors(poses, truth, pts, pts_true, lns, lines_true)
    new_poses, new_pts, new_lns, result = optim.local_bundle_adjustment(
        SETTINGS, poses, fixed, pts, points, lns, lines
    )
    after = _ba_errors(new_poses, truth, new_pts, pts_true, new_lns, lines_true)
    np.testing.assert_array_equal(new_poses[:2], truth[:2])
    assert after[0] < 0.2 * before[0] and after[0] < 3e-3, (before, after)
    assert after[1] < 0.2 * before[1], (before, after)
    assert not result.point_inlier[bad].any()
    assert result.point_inlier.sum() >= len(points.obs) - 40
    assert result.stats["final_cost"] < result.stats["initial_cost"]
    # Endpoints of lines move onto the true infinite lines (their position along it is free).
    d = new_lns[:, 3:] - new_lns[:, :3]
    d_true = lines_true[:, 3:] - lines_true[:, :3]
    cos = np.abs(np.sum(d * d_true, 1)) / np.linalg.norm(d, axis=1) / np.linalg.norm(d_true, axis=1)
    assert np.median(cos) > 0.999


def test_local_ba_threads_agree(rng):
    truth, pts_true, lines_true, points, lines = _ba_problem(rng, n_cams=4, n_points=150, n_lines=10)
    poses = np.array([exp_se3(rng.normal(0, 0.01, 6)) @ p for p in truth])
    fixed = np.array([1, 0, 0, 0], np.uint8)
    pts = pts_true + rng.normal(0, 0.02, pts_true.shape)
    one = optim.local_bundle_adjustment(SETTINGS, poses, fixed, pts, points, lines_true, lines)
    two = optim.local_bundle_adjustment(
        optim.SolverSettings(**{**SETTINGS.__dict__, "num_threads": 2}),
        poses,
        fixed,
        pts,
        points,
        lines_true,
        lines,
    )
    np.testing.assert_allclose(one[0], two[0], atol=1e-9)
    np.testing.assert_allclose(one[1], two[1], atol=1e-8)


# ---- projection search ------------------------------------------------------------------------------


def _search_problem(rng, n=300, n_distractors=400):
    pose = _pose(rng)
    pts = _points_in_view(rng, pose, n)
    uv, _ = _project(pose, pts)
    desc = rng.integers(0, 256, (n, 32), dtype=np.uint8)
    # Keypoints: the true projections (+0.5 px noise, descriptors with a few flipped bits), then
    # distractors with random descriptors.
    noisy = desc.copy()
    flips = rng.integers(0, 256, (n, 3))
    for j in range(n):
        for b in flips[j]:
            noisy[j, b // 8] ^= np.uint8(1 << (b % 8))
    kp = np.concatenate(
        [uv + rng.normal(0, 0.5, (n, 2)), rng.uniform([0, 0], [639, 479], (n_distractors, 2))]
    )
    kdesc = np.concatenate([noisy, rng.integers(0, 256, (n_distractors, 32), dtype=np.uint8)])
    perm = rng.permutation(len(kp))
    octave = rng.integers(0, 3, n).astype(np.int32)
    k_oct = np.concatenate([octave, rng.integers(0, 8, n_distractors)]).astype(np.int32)
    return (
        pose,
        pts,
        desc,
        octave,
        kp[perm].astype(np.float32),
        kdesc[perm],
        k_oct[perm],
        np.argsort(perm)[:n],
    )


def test_projection_search_matches_twin_and_truth(rng):
    pose, pts, desc, octave, kp, kdesc, k_oct, truth = _search_problem(rng)
    intr = (SETTINGS.fx, SETTINGS.fy, SETTINGS.cx, SETTINGS.cy)
    scales = (1.2 ** np.arange(8)).astype(np.float32)
    kwargs = dict(landmark_octave=octave, keypoint_octave=k_oct, scale_factors=scales, max_hamming=60)
    native = optim.search_by_projection(pose, intr, (640, 480), pts, desc, kp, kdesc, 4.0, **kwargs)
    twin = optim.search_by_projection_reference(pose, intr, (640, 480), pts, desc, kp, kdesc, 4.0, **kwargs)
    for a, b in zip(native, twin, strict=True):
        np.testing.assert_array_equal(a, b)
    lm, key, dist = native
    assert len(lm) > 0.95 * len(pts)
    np.testing.assert_array_equal(key, truth[lm])
    assert (dist <= 6).all()
    assert len(np.unique(key)) == len(key)


def test_projection_search_respects_radius_and_pose(rng):
    pose, pts, desc, _, kp, kdesc, _, _ = _search_problem(rng, n=100, n_distractors=0)
    intr = (SETTINGS.fx, SETTINGS.fy, SETTINGS.cx, SETTINGS.cy)
    moved = exp_se3(np.array([0.0, 0.0, 0.0, 0.0, 0.05, 0.0])) @ pose  # ~26 px shift
    assert len(optim.search_by_projection(moved, intr, (640, 480), pts, desc, kp, kdesc, 4.0)[0]) < 5
    assert len(optim.search_by_projection(moved, intr, (640, 480), pts, desc, kp, kdesc, 40.0)[0]) > 80
    empty = optim.search_by_projection(pose, intr, (640, 480), pts[:0], desc[:0], kp, kdesc, 4.0)
    assert all(len(a) == 0 for a in empty)
