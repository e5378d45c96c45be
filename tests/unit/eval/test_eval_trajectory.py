import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mgslam.errors import EvaluationError
from mgslam.eval.trajectory import (
    absolute_trajectory_error,
    associate_poses,
    evaluate_trajectory,
    keyframe_ate,
    relative_pose_error,
)
from mgslam.geometry import exp_se3, invert, make_transform


def _hand_held_path(rng, count=120):
    """A smooth wandering camera path: N×4×4 world_from_cam."""
    t = np.linspace(0, 2 * np.pi, count)
    positions = np.stack([1.5 * np.cos(t), np.sin(2 * t), 0.3 * np.sin(3 * t) + 1.2], axis=1)
    rotvecs = np.stack([0.2 * np.sin(t), t / 2, 0.1 * np.cos(2 * t)], axis=1) + rng.normal(
        0, 0.01, (count, 3)
    )
    poses = np.tile(np.eye(4), (count, 1, 1))
    poses[:, :3, :3] = Rotation.from_rotvec(rotvecs).as_matrix()
    poses[:, :3, 3] = positions
    return poses


def test_ate_of_rigidly_moved_copy_is_zero(rng):
    gt = _hand_held_path(rng)
    est_world_from_gt_world = exp_se3([3.0, -1.0, 0.5, 0.4, -1.2, 2.0])
    est = est_world_from_gt_world @ gt
    result = absolute_trajectory_error(gt, est)
    assert result.stats.rmse < 1e-12 and result.stats.max < 1e-12
    np.testing.assert_allclose(result.alignment.matrix(), invert(est_world_from_gt_world), atol=1e-12)
    np.testing.assert_allclose(result.aligned_est_world_from_cam, gt, atol=1e-12)


def test_constant_offset_on_half_the_poses_gives_half_the_offset(rng):
    # The path is flown twice; the second pass is shifted by d along x. Both passes have the same
    # centroid, so the best rigid alignment is a pure shift by -d/2: every pose is off by d/2.
    one_pass = _hand_held_path(rng, 60)
    gt = np.concatenate([one_pass, one_pass])
    est = gt.copy()
    offset_m = 0.08
    est[60:, 0, 3] += offset_m
    result = absolute_trajectory_error(gt, est)
    np.testing.assert_allclose(result.errors_m, offset_m / 2, atol=1e-12)
    assert result.stats.rmse == pytest.approx(offset_m / 2, abs=1e-12)
    assert result.stats.std == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(result.alignment.rotation, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(result.alignment.translation, [-offset_m / 2, 0, 0], atol=1e-12)


def test_uncorrelated_offsets_give_their_rms_exactly(rng, uncorrelated_offsets):
    gt = _hand_held_path(rng)
    offsets = uncorrelated_offsets(gt[:, :3, 3], rng, rms_m=0.03)
    est = gt.copy()
    est[:, :3, 3] += offsets
    est = exp_se3([1, 2, 3, 0.3, 0.2, 0.1]) @ est
    result = absolute_trajectory_error(gt, est)
    norms = np.linalg.norm(offsets, axis=1)
    assert result.stats.rmse == pytest.approx(0.03, rel=1e-10)
    np.testing.assert_allclose(result.errors_m, norms, atol=1e-10)
    assert result.stats.median == pytest.approx(np.median(norms), rel=1e-10)
    assert result.stats.max == pytest.approx(norms.max(), rel=1e-10)


def test_sim3_removes_a_scale_that_se3_cannot(rng):
    gt = _hand_held_path(rng)
    est = exp_se3([0.5, 0, -1, 0, 0.7, 0]) @ gt
    est[:, :3, 3] *= 0.4
    assert absolute_trajectory_error(gt, est).stats.rmse > 0.1
    sim3 = absolute_trajectory_error(gt, est, with_scale=True)
    assert sim3.stats.rmse < 1e-12
    assert sim3.alignment.scale == pytest.approx(1 / 0.4, rel=1e-12)


def _with_step_error(gt, step_error):
    """est_{i+1} = est_i (gt_i^-1 gt_{i+1}) D: every relative motion is off by D."""
    est = [gt[0]]
    for i in range(len(gt) - 1):
        est.append(est[-1] @ invert(gt[i]) @ gt[i + 1] @ step_error)
    return np.stack(est)


def test_rpe_of_a_known_per_step_error(rng):
    gt = _hand_held_path(rng)
    step_error = exp_se3([0.004, -0.002, 0.001, 0.0, 0.003, -0.004])
    est = _with_step_error(gt, step_error)
    result = relative_pose_error(gt, est)
    np.testing.assert_allclose(result.translation_errors_m, np.linalg.norm(step_error[:3, 3]), atol=1e-12)
    angle_deg = np.degrees(np.linalg.norm([0.0, 0.003, -0.004]))
    np.testing.assert_allclose(result.rotation_errors_deg, angle_deg, atol=1e-9)
    assert result.translation.count == len(gt) - 1
    # The estimate drifts, so its ATE is not zero, but RPE is unchanged by the rigid alignment.
    evaluation = evaluate_trajectory(np.arange(len(gt)) * 0.1, gt, np.arange(len(gt)) * 0.1, est)
    assert evaluation.ate.stats.rmse > 0.01
    assert evaluation.rpe.translation.rmse == pytest.approx(result.translation.rmse, rel=1e-9)


def test_rpe_over_frames_and_metres_of_a_translating_camera():
    # Camera moves 0.125 m along x per frame without turning; each step is 1 cm too long in y.
    count = 40
    gt = np.stack([make_transform(np.eye(3), [0.125 * i, 0, 0]) for i in range(count)])
    est = np.stack([make_transform(np.eye(3), [0.125 * i, 0.01 * i, 0]) for i in range(count)])
    by_frames = relative_pose_error(gt, est, delta=3)
    np.testing.assert_allclose(by_frames.translation_errors_m, 0.03, atol=1e-12)
    np.testing.assert_array_equal(by_frames.pairs[:, 1] - by_frames.pairs[:, 0], 3)
    by_metres = relative_pose_error(gt, est, delta=0.5, delta_unit="m")
    np.testing.assert_array_equal(by_metres.pairs[:, 1] - by_metres.pairs[:, 0], 4)
    assert len(by_metres.pairs) == count - 4
    np.testing.assert_allclose(by_metres.translation_errors_m, 0.04, atol=1e-12)
    np.testing.assert_allclose(by_metres.rotation_errors_deg, 0.0, atol=1e-12)


def test_rpe_bad_arguments():
    gt = np.tile(np.eye(4), (3, 1, 1))
    for kwargs in ({"delta": 0}, {"delta": 1.5}, {"delta": 1, "delta_unit": "s"}, {"delta": 3}):
        with pytest.raises(EvaluationError):
            relative_pose_error(gt, gt, **kwargs)


def test_association_with_jittered_timestamps(rng):
    gt = _hand_held_path(rng, 300)
    gt_ts = 100.0 + np.arange(300) * 0.01  # 100 Hz ground truth
    picked = np.arange(5, 300, 3)
    est_ts = np.concatenate([gt_ts[picked] + rng.uniform(-0.004, 0.004, len(picked)), [200.0]])
    est = np.concatenate([exp_se3([0, 1, 0, 0, 0, 1]) @ gt[picked], np.eye(4)[None]])
    associated = associate_poses(gt_ts, gt, est_ts, est)
    assert len(associated) == len(picked)  # the pose at 200 s has no ground truth
    np.testing.assert_array_equal(associated.gt_world_from_cam, gt[picked])
    assert (associated.n_gt, associated.n_est) == (300, len(picked) + 1)
    assert (
        absolute_trajectory_error(associated.gt_world_from_cam, associated.est_world_from_cam).stats.rmse
        < 1e-12
    )


def test_no_association_names_both_time_ranges(rng):
    gt = _hand_held_path(rng, 10)
    with pytest.raises(EvaluationError, match=r"within 0.02 s.*estimate 50.000..50.900 s"):
        associate_poses(np.arange(10) * 0.1, gt, 50 + np.arange(10) * 0.1, gt)


def test_nan_pose_is_rejected(rng):
    gt = _hand_held_path(rng, 10)
    est = gt.copy()
    est[3, 0, 3] = np.nan
    with pytest.raises(EvaluationError, match="NaN"):
        associate_poses(np.arange(10.0), gt, np.arange(10.0), est)


def test_keyframe_ate_aligns_the_keyframes_alone(rng):
    gt = _hand_held_path(rng, 100)
    ts = np.arange(100) * 0.05
    est = gt.copy()
    keyframes = np.arange(0, 100, 10)
    others = np.setdiff1d(np.arange(100), keyframes)
    est[others, :3, 3] += rng.normal(0, 0.02, (len(others), 3))
    est = exp_se3([0.2, 0.1, 0, 0, 0, 0.5]) @ est
    associated = associate_poses(ts, gt, ts, est)
    result = keyframe_ate(associated, ts[keyframes] + 1e-6)
    assert result.stats.count == len(keyframes)
    assert result.stats.rmse < 1e-9
    assert absolute_trajectory_error(gt, est).stats.rmse > 0.01
    with pytest.raises(EvaluationError, match="at least 3 keyframes"):
        keyframe_ate(associated, ts[:2])


def test_evaluation_summary_is_json_ready(rng):
    import json

    gt = _hand_held_path(rng, 30)
    ts = np.arange(30) * 0.1
    summary = evaluate_trajectory(ts, gt, ts, gt, with_scale=True, max_dt_s=0.01).to_dict()
    text = json.dumps(summary)
    assert summary["alignment"]["type"] == "Sim3" and summary["n_associated"] == 30
    assert "departs from the pinned protocol" in summary["protocol"] and "Sim(3)" in text
