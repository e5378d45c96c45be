"""End-to-end runs of SlamSystem on a small synthetic room: outputs, accuracy, Ctrl-C and --resume."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mgslam.cli import main
from mgslam.config.mapping import MappingConfig
from mgslam.config.mesh import MeshConfig
from mgslam.config.slam import SlamConfig
from mgslam.datasets import open_sequence
from mgslam.errors import MgslamError
from mgslam.eval.run_evaluation import evaluate_run
from mgslam.eval.trajectory import evaluate_trajectory_files
from mgslam.io.line_landmarks import read_line_landmarks
from mgslam.io.ply_gaussians import read_gaussian_ply
from mgslam.io.run_dir import RunDirectory
from mgslam.io.trajectory import read_tum_trajectory
from mgslam.pipeline.system import MEMORY_EVERY_FRAMES, SlamSystem

TINY_MAPPING = MappingConfig(resolution_scale=0.5, iters_per_keyframe=4, refine_iters=6, densify_every=0)


def _config(**changes) -> SlamConfig:
    base = SlamConfig(mapping=TINY_MAPPING, checkpoint_every_keyframes=1, mesh=MeshConfig(enabled=False))
    return dataclasses.replace(base, **changes)


def test_tracking_only_run_writes_outputs_and_tracks_accurately(small_room, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(small_room), "--no-map", "--out", str(out), "--no-progress"]) == 0
    for name in (
        "config.yaml",
        "trajectory.txt",
        "tracking_states.txt",
        "keyframes.txt",
        "metrics.json",
        "report.html",
        "log.txt",
        "lines.txt",
    ):
        assert (out / name).is_file(), name
    stamps, _ = read_tum_trajectory(out / "trajectory.txt")
    assert len(stamps) == 40
    lines = read_line_landmarks(out / "lines.txt")
    assert len(lines) > 20 and lines.n_obs.min() >= 1
    evaluation = evaluate_trajectory_files(small_room / "groundtruth.txt", out / "trajectory.txt")
    assert evaluation.ate.stats.rmse < 0.02  # metres; the full-resolution presets reach < 1 cm
    printed = capsys.readouterr().out
    assert "ATE" in printed and "40 frames" in printed and "(+0 mapping frames)" in printed  # no map: none


class _InterruptAt:
    """Wraps a sequence so that reading frame ``index`` raises KeyboardInterrupt (a Ctrl-C)."""

    def __init__(self, sequence, index: int) -> None:
        self._sequence, self._index = sequence, index

    def __getattr__(self, name):
        return getattr(self._sequence, name)

    def __len__(self) -> int:
        return len(self._sequence)

    def __getitem__(self, index: int):
        if index == self._index:
            raise KeyboardInterrupt
        return self._sequence[index]


def test_interrupted_run_leaves_outputs_and_resume_matches_full_run(small_room, tmp_path):
    sequence = open_sequence(small_room)
    full = RunDirectory(tmp_path / "full")
    SlamSystem(sequence, _config(), full).run(show_progress=False)

    part = RunDirectory(tmp_path / "part")
    with pytest.raises(KeyboardInterrupt):
        SlamSystem(_InterruptAt(sequence, 30), _config(), part).run(show_progress=False)
    # Readable, consistent partial outputs.
    stamps, _ = read_tum_trajectory(part.trajectory)
    assert len(stamps) == 30
    assert read_gaussian_ply(part.map_ply).means.shape[0] > 0
    assert part.read_metrics()["run"]["complete"] is False

    summary = SlamSystem(sequence, _config(), part).run(resume=True, show_progress=False)
    assert summary.resumed_messages > 0
    np.testing.assert_array_equal(
        read_tum_trajectory(part.trajectory)[1], read_tum_trajectory(full.trajectory)[1]
    )
    full_map, resumed_map = read_gaussian_ply(full.map_ply), read_gaussian_ply(part.map_ply)
    for field in dataclasses.fields(full_map):
        np.testing.assert_array_equal(
            getattr(resumed_map, field.name), getattr(full_map, field.name), err_msg=field.name
        )


def test_realtime_mode_maps_every_keyframe_and_refuses_resume(small_room, tmp_path):
    sequence = open_sequence(small_room)
    run_dir = RunDirectory(tmp_path / "rt")
    summary = SlamSystem(sequence, _config(mode="realtime"), run_dir).run(show_progress=False)
    # Local mapping runs on its own thread here, so a frame may be tracked before the newest
    # keyframe's landmarks exist (a few lost frames on this 320x240 scene; none offline).
    assert summary.n_gaussians > 0 and summary.n_lost < summary.n_frames // 4
    metrics = run_dir.read_metrics()
    assert metrics["mapping"]["keyframes_mapped"] == summary.n_keyframes + summary.n_mapping_frames
    # Whether tracking kept up with the 30 Hz sensor is said, in the summary line and metrics.json.
    realtime = metrics["realtime"]
    assert realtime["real_time_factor"] > 0 and realtime["dropped_frames"] == 0
    assert 0 <= realtime["frames_late"] <= summary.n_frames and realtime["max_backlog_frames"] >= 0
    assert f"real-time factor {realtime['real_time_factor']:.2f}" in summary.line()
    assert f"{realtime['frames_late']} frames late" in summary.line()
    # Memory is sampled every MEMORY_EVERY_FRAMES frames: frame 0 only on this 40-frame run.
    memory = metrics["memory"]
    assert [s["frame_index"] for s in memory["samples"]] == list(range(0, 40, MEMORY_EVERY_FRAMES))
    assert 0 < memory["samples"][0]["rss_mb"] <= memory["peak_rss_mb"]
    assert memory["samples"][0]["keyframe_images_mb"] >= 0
    # The synthetic room has its scene mesh: depth is scored against the true surface too; the
    # held-out views' captured depth is noise-free, so both figures agree there.
    groups = evaluate_run(run_dir.root, sequence, write_metrics=False).rendering.groups
    assert groups["keyframes"].true_depth_l1_cm < groups["keyframes"].depth_l1_cm
    heldout = groups["heldout_views"]
    assert heldout.true_depth_l1_cm == pytest.approx(heldout.depth_l1_cm, abs=0.05)
    with pytest.raises(MgslamError, match="offline"):
        SlamSystem(sequence, _config(mode="realtime"), run_dir).run(resume=True, show_progress=False)


def test_ctrl_c_in_the_refinement_then_resume_refines_from_the_checkpoint_not_the_part_refined_map(
    small_room, tmp_path, monkeypatch
):
    from mgslam.mapping import Mapper

    sequence = open_sequence(small_room)
    full = RunDirectory(tmp_path / "full")
    SlamSystem(sequence, _config(), full).run(show_progress=False)

    original = Mapper.refine

    def refine_then_ctrl_c(self, n_iters=None):
        original(self, 3)  # part of the refinement, then Ctrl-C
        raise KeyboardInterrupt

    part = RunDirectory(tmp_path / "part")
    monkeypatch.setattr(Mapper, "refine", refine_then_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        SlamSystem(sequence, _config(), part).run(show_progress=False)
    monkeypatch.setattr(Mapper, "refine", original)
    assert part.read_metrics()["run"]["complete"] is False and part.map_ply.is_file()
    system = SlamSystem(sequence, _config(), part)
    system.run(resume=True, show_progress=False)
    assert system.stages_run == ["mapping", "refinement", "outputs", "structure", "mesh"]
    assert part.map_ply.read_bytes() == full.map_ply.read_bytes()
    assert part.read_metrics()["run"]["complete"] is True
    # And a resume of the complete run leaves the good map alone.
    again = SlamSystem(sequence, _config(), part)
    again.run(resume=True, show_progress=False)
    assert again.stages_run == [] and part.map_ply.read_bytes() == full.map_ply.read_bytes()
