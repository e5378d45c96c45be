"""``mgslam complete RUN_DIR`` on run folders built from the synthetic box room; bad input changes nothing."""

from __future__ import annotations

import hashlib
import json
import logging

import numpy as np
from scipy.spatial.transform import Rotation
from tests.unit.structure.synthetic_room import room_cameras, room_lines, room_map

from mgslam.cli import main
from mgslam.config.structure import StructureConfig
from mgslam.io.line_landmarks import LineLandmarks, write_line_landmarks
from mgslam.io.ply_gaussians import read_gaussian_ply, write_gaussian_ply
from mgslam.io.run_dir import RunDirectory
from mgslam.io.structure_file import read_structure
from mgslam.pipeline.structure_stage import complete_run_or_warn

TILT = Rotation.from_euler("xyz", [0.0, 4.0, -20.0], degrees=True).as_matrix()


def _run_folder(root, lines: LineLandmarks | None = None, gaussians=None) -> RunDirectory:
    run = RunDirectory(root)
    write_gaussian_ply(run.map_ply, room_map(TILT) if gaussians is None else gaussians)
    write_line_landmarks(run.lines, room_lines(TILT) if lines is None else lines)
    run.write_trajectory(np.arange(20) / 30.0, room_cameras(TILT), ["ok"] * 20)
    return run


def _digest(root) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*")) if p.is_file()
    }


def test_complete_writes_completed_map_structure_and_metrics(tmp_path, capsys):
    run = _run_folder(tmp_path / "run")
    assert main(["complete", str(run.root), "--colours", "knn"]) == 0
    printed = capsys.readouterr().out
    completed = read_gaussian_ply(run.map_completed_ply)
    original = read_gaussian_ply(run.map_ply)
    assert completed.added is not None and 560 <= completed.added.sum() <= 700  # the 1 m² hole: 625 cells
    np.testing.assert_array_equal(completed.means[: len(original)], original.means)
    assert not completed.added[: len(original)].any()
    structure = read_structure(run.structure_json)
    assert np.rad2deg(Rotation.from_matrix(structure.R_world_from_manhattan.T @ TILT).magnitude()) < 0.5
    assert structure.plane("floor") is not None and structure.plane("ceiling") is not None
    metrics = json.loads(run.metrics.read_text())["structure"]
    assert metrics["n_added"] == int(completed.added.sum()) and "Gaussians added" in printed


def test_run_without_lines_stops_with_one_sentence_and_changes_nothing(tmp_path, capsys):
    run = _run_folder(tmp_path / "run", lines=LineLandmarks(np.zeros((0, 2, 3)), np.zeros(0, np.int64)))
    before = _digest(run.root)
    assert main(["complete", str(run.root)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no 3D line landmarks" in err
    assert _digest(run.root) == before


def test_run_without_floor_stops_and_changes_nothing(tmp_path, capsys):
    gaussians = room_map(TILT, labels=False)
    keep = (gaussians.means.astype(np.float64) @ TILT)[:, 2] > 0.05
    for name in ("means", "log_scales", "quats_xyzw", "opacity_logits", "sh_dc", "semantics", "anchor_kf"):
        setattr(gaussians, name, getattr(gaussians, name)[keep])
    run = _run_folder(tmp_path / "run", gaussians=gaussians)
    before = _digest(run.root)
    assert main(["complete", str(run.root)]) == 2
    assert "no floor found" in capsys.readouterr().err
    assert _digest(run.root) == before


def test_not_a_run_folder(tmp_path, capsys):
    assert main(["complete", str(tmp_path / "nothing")]) == 2
    assert "no map.ply" in capsys.readouterr().err


def test_inside_a_run_a_failure_is_a_warning(tmp_path, caplog):
    run = _run_folder(tmp_path / "run", lines=LineLandmarks(np.zeros((0, 2, 3)), np.zeros(0, np.int64)))
    with caplog.at_level(logging.WARNING, logger="mgslam"):
        assert complete_run_or_warn(run, StructureConfig()) is None
    assert "structure completion skipped" in caplog.text
    assert not run.map_completed_ply.exists() and run.map_ply.is_file()
