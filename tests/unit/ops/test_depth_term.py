"""The dense point-to-plane term: native against its numpy twin, finite differences, closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.config.depth_term import DepthTermConfig
from mgslam.geometry import exp_se3, invert, log_se3
from mgslam.ops import optim
from mgslam.tracking.depth_alignment import block_intrinsics, depth_problem, depth_sources, keyframe_depth
from mgslam.types import Camera

CAMERA = Camera(262.5, 262.5, 159.5, 119.5, 320, 240)
#: A box room: x in [-0.9, 1.1], y in [-1.3, 1.2] (y down: floor at +1.2), z in [-1.5, 3] (m);
#: from the origin, looking along +z, the camera sees the far wall, both side walls, floor and ceiling.
ROOM_LO, ROOM_HI = np.array([-0.9, -1.3, -1.5]), np.array([1.1, 1.2, 3.0])


def _render_box(world_from_cam: np.ndarray, camera: Camera = CAMERA, box=None) -> np.ndarray:
    """Exact z-depth of the inside of a box room (plus an optional inner box) seen from a pose."""
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    rays = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones_like(u)], -1)
    d = rays @ world_from_cam[:3, :3].T
    o = world_from_cam[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_lo, t_hi = (ROOM_LO - o) / d, (ROOM_HI - o) / d
        t = np.where(t_lo > 0, t_lo, np.inf).min(-1)
        t = np.minimum(t, np.where(t_hi > 0, t_hi, np.inf).min(-1))
        if box is not None:  # a solid box: the entry distance of the slab test
            b_lo, b_hi = (box[0] - o) / d, (box[1] - o) / d
            enter = np.minimum(b_lo, b_hi).max(-1)
            leave = np.maximum(b_lo, b_hi).min(-1)
            t = np.where((enter <= leave) & (enter > 0), np.minimum(t, enter), t)
    return np.where(np.isfinite(t), t, 0.0).astype(np.float32)  # ray z = 1: t is z-depth


def _problem(cam_from_world: np.ndarray, kf_from_worlds: list[np.ndarray], config=None, box=None):
    config = config or DepthTermConfig(source_stride_px=2, target_stride_px=2)  # 4 / 8 px at 640 x 480
    src = depth_sources(_render_box(invert(cam_from_world), box=box), CAMERA, config)
    maps = [keyframe_depth(_render_box(invert(k), box=box), CAMERA, config) for k in kf_from_worlds]
    return depth_problem(
        src, maps, np.stack(kf_from_worlds), block_intrinsics(CAMERA, config.target_stride_px)
    )


SETTINGS = optim.SolverSettings(fx=CAMERA.fx, fy=CAMERA.fy, cx=CAMERA.cx, cy=CAMERA.cy)
BOX = (np.array([-0.4, 0.5, 1.2]), np.array([0.3, 1.2, 1.8]))  # a table-sized block on the floor


def test_native_matches_numpy_twin(rng):
    kf = exp_se3(np.array([0.05, -0.02, 0.03, 0.02, -0.05, 0.01]))
    kf2 = exp_se3(np.array([-0.2, 0.0, 0.1, 0.0, 0.3, 0.0]))
    cur = exp_se3(np.array([0.02, 0.01, -0.02, -0.01, 0.03, 0.02])) @ kf
    problem = _problem(cur, [kf, kf2], DepthTermConfig(source_stride_px=6, target_stride_px=2), box=BOX)
    start = exp_se3(rng.normal(0, 0.01, 6)) @ cur
    cfg = optim.DepthSettings(weight=0.5)
    got = optim.depth_residuals(cfg, start, problem, 0.03)
    ref = optim.depth_residuals_reference(cfg, start, problem, 0.03)
    np.testing.assert_array_equal(got["target"], ref["target"])
    np.testing.assert_array_equal(got["inlier"], ref["inlier"])
    assert (got["target"] == 1).any() and (got["target"] == 0).mean() > 0.5
    np.testing.assert_allclose(got["residual"], ref["residual"], atol=1e-6)
    np.testing.assert_allclose(got["info"], ref["info"], rtol=1e-5)
    np.testing.assert_allclose(got["jacobian"], ref["jacobian"], atol=1e-6)


def test_jacobian_matches_finite_differences():
    kf = np.eye(4)
    cur = exp_se3(np.array([0.01, -0.02, 0.015, 0.01, 0.02, -0.01]))
    problem = _problem(cur, [kf], box=BOX)
    cfg = optim.DepthSettings()
    base = optim.depth_residuals(cfg, cur, problem, 0.05)
    eps = 1e-6
    for axis in range(6):
        xi = np.zeros(6)
        xi[axis] = eps
        plus = optim.depth_residuals(cfg, exp_se3(xi) @ cur, problem, 0.05)
        minus = optim.depth_residuals(cfg, exp_se3(-xi) @ cur, problem, 0.05)
        same = (plus["target"] == base["target"]) & (minus["target"] == base["target"]) & base["inlier"]
        # rows whose projected pixel did not change between the three poses
        numeric = (plus["residual"] - minus["residual"]) / (2 * eps)
        close = np.abs(numeric - base["jacobian"][:, axis]) < 1e-4
        assert same.sum() > 500
        assert close[same].mean() > 0.98, axis  # a few rows switch pixels inside +-eps


@pytest.mark.parametrize(
    "twist",
    [
        np.array([0.04, -0.02, 0.03, 0.0, 0.0, 0.0]),  # a shift of 5.4 cm
        np.array([0.02, 0.01, -0.03, 0.02, -0.03, 0.015]),  # shift and 2.3 degrees of rotation
    ],
)
def test_a_frame_shifted_against_planes_recovers_the_shift(twist):
    kf = np.eye(4)
    truth = exp_se3(twist)  # cam_from_world of the current frame
    problem = _problem(truth, [kf])
    pose, result = optim.optimize_pose(
        SETTINGS,
        kf,
        np.zeros((0, 3)),
        optim.PointObservations(np.zeros((0, 3)), np.zeros(0)),
        depth=problem,
        depth_settings=optim.DepthSettings(weight=1.0, gate_m=0.03),
    )
    err = invert(truth) @ pose
    assert np.linalg.norm(err[:3, 3]) < 1e-3
    assert np.rad2deg(np.arccos(np.clip((np.trace(err[:3, :3]) - 1) / 2, -1, 1))) < 0.05
    stats = result.stats
    assert stats["depth_inliers"] > 0.85 * stats["depth_points"]  # the rest is out of the keyframe's view
    assert stats["min_eigenvalue"] > 1e4


def test_a_single_plane_leaves_the_pose_ill_conditioned():
    """Facing one wall only, sliding along it is unobservable: the smallest eigenvalue is ~0."""
    kf = np.eye(4)
    config = DepthTermConfig(source_stride_px=4, target_stride_px=2)
    wall = np.full((CAMERA.height, CAMERA.width), 2.0, np.float32)
    src = depth_sources(wall, CAMERA, config)
    target = keyframe_depth(wall, CAMERA, config)
    problem = depth_problem(src, [target], kf[None], block_intrinsics(CAMERA, 2))
    _, result = optim.optimize_pose(
        SETTINGS, kf, np.zeros((0, 3)), optim.PointObservations(np.zeros((0, 3)), np.zeros(0)), depth=problem
    )
    assert result.stats["depth_inliers"] == result.stats["depth_points"] > 1000
    assert result.stats["min_eigenvalue"] < 1e-6 * result.stats["depth_points"]


def test_depth_joins_the_point_problem_and_is_deterministic():
    """Points and depth in one problem; repeated solves (2 threads) give identical poses."""
    kf = np.eye(4)
    truth = exp_se3(np.array([0.03, 0.0, -0.02, 0.01, 0.02, 0.0]))
    problem = _problem(truth, [kf], box=BOX)
    rng = np.random.default_rng(0)
    z = rng.uniform(1.0, 2.5, 12)
    uv = rng.uniform([20, 20], [300, 220], (12, 2))
    x_cam = np.stack([(uv[:, 0] - CAMERA.cx) / CAMERA.fx * z, (uv[:, 1] - CAMERA.cy) / CAMERA.fy * z, z], 1)
    x_w = x_cam @ invert(truth)[:3, :3].T + invert(truth)[:3, 3]
    obs = optim.PointObservations(np.concatenate([uv, -np.ones((12, 1))], 1), np.ones(12))
    cfg = optim.DepthSettings(weight=0.05, num_threads=2)
    poses = [
        optim.optimize_pose(SETTINGS, kf, x_w, obs, depth=problem, depth_settings=cfg)[0] for _ in range(3)
    ]
    assert np.array_equal(poses[0], poses[1]) and np.array_equal(poses[0], poses[2])
    assert np.linalg.norm((invert(truth) @ poses[0])[:3, 3]) < 1e-3


def _wall_depth(cam_from_world: np.ndarray, wall_z_m: float = 2.0) -> np.ndarray:
    """Exact z-depth of the plane ``z = wall_z_m`` (world) seen from a pose (0 where it is not)."""
    world_from_cam = invert(cam_from_world)
    v, u = np.mgrid[0 : CAMERA.height, 0 : CAMERA.width].astype(np.float64)
    rays = np.stack([(u - CAMERA.cx) / CAMERA.fx, (v - CAMERA.cy) / CAMERA.fy, np.ones_like(u)], -1)
    d_z = rays @ world_from_cam[2, :3]
    t = (wall_z_m - world_from_cam[2, 3]) / d_z
    return np.where(t > 0, t, 0.0).astype(np.float32)  # ray z = 1: t is z-depth


def test_a_pose_prior_alone_is_its_own_optimum():
    prior_pose = exp_se3(np.array([0.1, -0.2, 0.3, 0.2, -0.1, 0.05]))
    prior = optim.PosePrior.isotropic(prior_pose, 0.01, np.deg2rad(1.0))
    no_points = optim.PointObservations(np.zeros((0, 3)), np.zeros(0))
    pose, result = optim.optimize_pose(SETTINGS, np.eye(4), np.zeros((0, 3)), no_points, prior=prior)
    np.testing.assert_allclose(pose, prior_pose, atol=1e-9)
    assert result.stats["min_eigenvalue"] == 0.0  # the prior is no data
    with pytest.raises(ValueError, match="pose prior"):
        optim.optimize_pose(
            SETTINGS, np.eye(4), np.zeros((0, 3)), no_points, prior=optim.PosePrior(np.eye(4), np.eye(3))
        )


def test_a_pose_prior_holds_what_a_plain_wall_leaves_undetermined():
    """The fast-turn failure (bare_fast seed 1, frames 163-170): seen by the dense term alone, a plain
    wall fixes the distance to it and the tilt, while the camera slid 22 cm along it. With the motion
    model's prediction as a prior, the wall sets the distance and tilt, the prior the rest."""
    config = DepthTermConfig(source_stride_px=4, target_stride_px=2)
    kf = np.eye(4)
    truth = np.eye(4)
    truth[:3, 3] = [0.01, -0.02, 0.1]  # facing the wall square on, 1.9 m away
    src = depth_sources(_wall_depth(truth), CAMERA, config)
    problem = depth_problem(
        src, [keyframe_depth(_wall_depth(kf), CAMERA, config)], kf[None], block_intrinsics(CAMERA, 2)
    )
    # The prediction errs along the wall (x, y, about z) and across it (z, about x and y).
    predicted = exp_se3(np.array([0.02, -0.015, 0.012, 0.01, -0.008, 0.02])) @ truth
    start = exp_se3(np.array([0.05, 0.04, 0.0, 0.0, 0.0, -0.03])) @ truth  # e.g. the last frame's pose
    no_points = optim.PointObservations(np.zeros((0, 3)), np.zeros(0))
    pose, result = optim.optimize_pose(
        SETTINGS,
        start,
        np.zeros((0, 3)),
        no_points,
        depth=problem,
        depth_settings=optim.DepthSettings(weight=0.02, gate_m=0.03),
        prior=optim.PosePrior.isotropic(predicted, 0.006, np.deg2rad(1.5)),
    )
    from_truth = log_se3(pose @ invert(truth))  # (rho, phi), camera frame = world axes
    from_prior = log_se3(pose @ invert(predicted))
    np.testing.assert_allclose(from_truth[[2, 3, 4]], 0.0, atol=5e-4)  # distance and tilt: the wall
    np.testing.assert_allclose(from_prior[[0, 1, 5]], 0.0, atol=5e-4)  # along the wall: the prior
    assert result.stats["min_eigenvalue"] < 1e-6 * result.stats["depth_points"]  # still the data alone
