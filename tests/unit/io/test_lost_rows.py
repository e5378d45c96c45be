"""Lost frames are marked in trajectory.txt by comment lines that TUM readers skip."""

from __future__ import annotations

import numpy as np

from mgslam.geometry import exp_se3
from mgslam.io.run_dir import RunDirectory
from mgslam.io.trajectory import read_tum_trajectory


def test_lost_rows_follow_a_comment_and_read_back_unchanged(tmp_path):
    poses = np.stack([exp_se3(np.array([0.1 * i, 0.0, 0.02 * i, 0.0, 0.01 * i, 0.0])) for i in range(4)])
    stamps = np.arange(4) / 30.0
    run = RunDirectory(tmp_path)
    run.write_trajectory(stamps, poses, ["init", "ok", "lost", "ok"])
    lines = run.trajectory.read_text().splitlines()
    rows = [i for i, line in enumerate(lines) if not line.startswith("#")]
    assert len(rows) == 4
    assert lines[rows[2] - 1].startswith("# lost")
    assert sum(line.startswith("# lost") for line in lines) == 1
    ts, back = read_tum_trajectory(run.trajectory)
    np.testing.assert_allclose(ts, stamps, atol=1e-6)
    np.testing.assert_allclose(back, poses, atol=1e-6)
