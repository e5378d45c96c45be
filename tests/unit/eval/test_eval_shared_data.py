"""ATE on the real TUM fr1/rpy ground truth (../shared/data), perturbed in a known way."""

import numpy as np
import pytest

from mgslam.eval.trajectory import evaluate_trajectory_files
from mgslam.geometry import exp_se3
from mgslam.io.trajectory import read_tum_trajectory, write_tum_trajectory

pytestmark = pytest.mark.shared_data


def test_tum_rpy_ground_truth_against_itself_perturbed(shared_sequence, tmp_path, rng, uncorrelated_offsets):
    gt_path = shared_sequence("tum_fr1_rpy") / "groundtruth.txt"
    gt_ts, gt = read_tum_trajectory(gt_path)
    assert len(gt) > 1000  # 100 Hz mocap over the 300 camera frames
    # A 30 Hz "estimate": every 3rd ground-truth pose, clock jittered by up to 4 ms.
    picked = np.arange(0, len(gt), 3)
    # Offsets that no alignment can absorb: the ATE is their RMS, 2 cm, whatever rigid motion is
    # applied on top.
    offsets = uncorrelated_offsets(gt[picked, :3, 3], rng, rms_m=0.02)
    est = gt[picked].copy()
    est[:, :3, 3] += offsets
    est = exp_se3([0.7, -2.0, 0.3, 0.2, 1.1, -0.4]) @ est
    est_path = tmp_path / "est.txt"
    write_tum_trajectory(est_path, gt_ts[picked] + rng.uniform(-0.004, 0.004, len(picked)), est)

    evaluation = evaluate_trajectory_files(gt_path, est_path)
    assert len(evaluation.associated) == len(picked)
    # The TUM file stores 7 decimals (0.1 µm, quaternions 1e-7): the ATE is exact to ~1 µm.
    assert evaluation.ate.stats.rmse == pytest.approx(0.02, abs=2e-6)
    np.testing.assert_allclose(evaluation.ate.errors_m, np.linalg.norm(offsets, axis=1), atol=5e-6)
