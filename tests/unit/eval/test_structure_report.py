"""The report section of structure completion and its orthographic pictures."""

from __future__ import annotations

import numpy as np
from tests.unit.cli.test_complete import _run_folder

from mgslam.config.structure import StructureConfig
from mgslam.eval.structure_report import structure_section
from mgslam.io.ply_gaussians import GaussianArrays, rgb_to_sh_dc
from mgslam.pipeline.structure_stage import complete_run
from mgslam.structure.topdown import orthographic_view


def test_orthographic_view_keeps_the_top_gaussian_of_each_pixel():
    means = np.array([[0.05, 0.05, 0.0], [0.05, 0.05, 0.5], [0.15, 0.05, 0.0]], np.float32)
    rgb = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    gaussians = GaussianArrays(
        means=means,
        log_scales=np.zeros((3, 3), np.float32),
        quats_xyzw=np.tile([0, 0, 0, 1.0], (3, 1)).astype(np.float32),
        opacity_logits=np.full(3, 3.0, np.float32),
        sh_dc=rgb_to_sh_dc(rgb),
    )
    down = orthographic_view(gaussians, np.eye(3), [0, 0, -1], [0.2, 0.1, 1], pixel_m=0.1)
    assert down.shape == (1, 2, 3)
    np.testing.assert_array_equal(down[0, 0], [0, 255, 0])  # the higher one, seen from above
    np.testing.assert_array_equal(down[0, 1], [0, 0, 255])
    up = orthographic_view(gaussians, np.eye(3), [0, 0, -1], [0.2, 0.1, 1], pixel_m=0.1, looking_down=False)
    np.testing.assert_array_equal(up[0, 0], [255, 0, 0])


def test_section_shows_before_and_after_pictures(tmp_path):
    run = _run_folder(tmp_path / "run")
    assert structure_section(run.root) == ""  # not completed yet
    complete_run(run, StructureConfig(colour_method="knn"))
    section = structure_section(run.root)
    assert "<h2>Structure completion</h2>" in section and section.count("<img") == 4
    assert "axes from lines" in section and "floor (axis 2, semantic)" in section
