"""A tiny run folder with its dataset (tests/unit/eval/tiny_run.py) for the viewer tests."""

import numpy as np
import pytest
from tests.unit.eval.tiny_run import write_dataset, write_run

from mgslam.io.ply_gaussians import read_gaussian_ply, write_gaussian_ply
from mgslam.io.run_dir import RunDirectory


@pytest.fixture
def tiny_run(tmp_path):
    """``(run folder, dataset folder)``: 12 frames, 4 keyframes, a wall of 475 Gaussians, and a
    map_completed.ply with 10 Gaussians added below the wall."""
    data = write_dataset(tmp_path / "data", heldout=False)
    run = write_run(tmp_path / "run")
    arrays = read_gaussian_ply(RunDirectory(run).map_ply)
    n = len(arrays)
    added = arrays.__class__(
        means=np.concatenate([arrays.means, arrays.means[:10] + np.float32([0, 2.0, 0])]),
        log_scales=np.concatenate([arrays.log_scales, arrays.log_scales[:10]]),
        quats_xyzw=np.concatenate([arrays.quats_xyzw, arrays.quats_xyzw[:10]]),
        opacity_logits=np.concatenate([arrays.opacity_logits, arrays.opacity_logits[:10]]),
        sh_dc=np.concatenate([arrays.sh_dc, arrays.sh_dc[:10]]),
        added=np.concatenate([np.zeros(n, bool), np.ones(10, bool)]),
    )
    write_gaussian_ply(RunDirectory(run).map_completed_ply, added)
    return run, data
