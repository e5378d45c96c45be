"""Cross-check of ATE and RPE against evo (GPL-3.0, optional extra ``gpl-crosscheck``; test only)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mgslam.eval.trajectory import evaluate_trajectory
from mgslam.geometry import exp_se3

evo_metrics = pytest.importorskip(
    "evo.core.metrics", reason="evo is not installed (pip install '.[gpl-crosscheck]' to run this check)"
)
evo_sync = pytest.importorskip("evo.core.sync")
evo_trajectory = pytest.importorskip("evo.core.trajectory")


def _noisy_pair(rng):
    count = 400
    gt_ts = 10.0 + np.arange(count) * 0.01
    t = np.linspace(0, 3, count)
    gt = np.tile(np.eye(4), (count, 1, 1))
    gt[:, :3, 3] = np.stack([np.cos(t), np.sin(1.3 * t), 0.2 * t], axis=1) + rng.normal(0, 0.002, (count, 3))
    gt[:, :3, :3] = Rotation.from_rotvec(np.stack([0.3 * t, np.sin(t), 0.1 * t], axis=1)).as_matrix()
    picked = np.arange(0, count, 3)
    est_ts = gt_ts[picked] + rng.uniform(-0.003, 0.003, len(picked))
    noise = np.stack([exp_se3(rng.normal(0, [0.01, 0.01, 0.01, 0.01, 0.01, 0.01])) for _ in picked])
    est = exp_se3([0.3, -0.4, 1.0, 0.5, 0.2, -0.9]) @ gt[picked] @ noise
    est[:, :3, 3] *= 1.3  # a scale error, which only Sim(3) removes
    return gt_ts, gt, est_ts, est


def _evo_results(gt_ts, gt, est_ts, est, correct_scale, delta):
    ref = evo_trajectory.PoseTrajectory3D(poses_se3=list(gt), timestamps=gt_ts)
    traj = evo_trajectory.PoseTrajectory3D(poses_se3=list(est), timestamps=est_ts)
    ref, traj = evo_sync.associate_trajectories(ref, traj, max_diff=0.02)
    traj.align(ref, correct_scale=correct_scale)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, traj))
    rpe = {}
    for relation in ("translation_part", "rotation_angle_deg"):
        metric = evo_metrics.RPE(
            getattr(evo_metrics.PoseRelation, relation),
            delta=delta,
            delta_unit=evo_metrics.Unit.frames,
            all_pairs=True,
        )
        metric.process_data((ref, traj))
        rpe[relation] = metric.get_all_statistics()
    return ref.num_poses, ape.get_all_statistics(), rpe


@pytest.mark.parametrize(("with_scale", "delta"), [(False, 1), (True, 1), (False, 7)])
def test_matches_evo(rng, with_scale, delta):
    gt_ts, gt, est_ts, est = _noisy_pair(rng)
    ours = evaluate_trajectory(gt_ts, gt, est_ts, est, with_scale=with_scale, rpe_delta=delta)
    count, ape, rpe = _evo_results(gt_ts, gt, est_ts, est, with_scale, delta)
    assert len(ours.associated) == count
    for name in ("rmse", "mean", "median", "std", "min", "max"):
        assert getattr(ours.ate.stats, name) == pytest.approx(ape[name], rel=1e-9, abs=1e-12), name
        assert getattr(ours.rpe.translation, name) == pytest.approx(
            rpe["translation_part"][name], rel=1e-7
        ), name
        assert getattr(ours.rpe.rotation, name) == pytest.approx(rpe["rotation_angle_deg"][name], rel=1e-6), (
            name
        )
