import json
import math
import shutil
from dataclasses import dataclass, replace

import numpy as np
import pytest
from tests.unit.datasets.writers import corrupt_png_data
from tests.unit.eval.tiny_run import (
    EST_FROM_GT,
    KEYFRAMES,
    N_FRAMES,
    N_HELDOUT,
    gt_poses,
    write_dataset,
    write_run,
)

from mgslam.datasets import open_sequence
from mgslam.errors import DatasetError, EvaluationError
from mgslam.eval.image import LPIPS_NOT_AVAILABLE
from mgslam.eval.protocol import EVALUATION_PROTOCOL
from mgslam.eval.report import write_report
from mgslam.eval.run_evaluation import (
    RenderedView,
    ViewSpec,
    est_from_gt_alignment,
    evaluate_run,
    evaluate_run_trajectory,
    format_run_evaluation,
    heldout_views,
    read_run,
    rendering_table,
    score_view,
)
from mgslam.eval.run_results import GroupSummary, RunEvaluation, ViewRecord
from mgslam.io.checkpoint_file import write_checkpoint
from mgslam.io.trajectory import read_tum_trajectory, write_tum_trajectory

#: PSNR of a render rounded to uint8: MSE = 1/12 of a grey level squared, 10 log10(12 * 255^2) dB.
UINT8_ROUNDING_PSNR_DB = 10 * math.log10(12 * 255**2)


def _strict_json(text: str):
    def reject(constant):
        raise ValueError(f"non-standard JSON constant {constant}")

    return json.loads(text, parse_constant=reject)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("eval_run") / "data")


@pytest.fixture(scope="module")
def sequence(dataset):
    return open_sequence(dataset)


@pytest.fixture(scope="module")
def exact_run(tmp_path_factory, sequence):
    """A run whose estimate is the ground truth in another world frame, evaluated once."""
    root = write_run(tmp_path_factory.mktemp("eval_run") / "run")
    return root, evaluate_run(root, sequence)


def test_ground_truth_as_estimate_has_zero_ate_and_the_alignment_undoes_the_frame_change(exact_run):
    _, evaluation = exact_run
    trajectory = evaluation.to_dict()["trajectory"]
    assert trajectory["n_associated"] == N_FRAMES and trajectory["alignment"]["type"] == "SE3"
    assert trajectory["ate_m"]["rmse"] < 1e-6  # TUM files keep 7 decimals
    assert trajectory["keyframe_ate_m"]["count"] == len(KEYFRAMES)
    assert trajectory["keyframe_ate_m"]["rmse"] < 1e-6
    gt_from_est = np.linalg.inv(EST_FROM_GT)
    np.testing.assert_allclose(trajectory["alignment"]["rotation"], gt_from_est[:3, :3], atol=1e-6)
    np.testing.assert_allclose(trajectory["alignment"]["translation_m"], gt_from_est[:3, 3], atol=1e-6)
    assert evaluation.trajectory_note == ""


def test_views_are_split_into_training_views_non_keyframes_keyframes_and_heldout(exact_run):
    _, evaluation = exact_run
    rendering = evaluation.rendering
    views = {(v.kind, v.frame_index): v.sampled for v in rendering.views}
    expected = {("keyframe", i): i % 5 == 0 for i in KEYFRAMES}
    expected[("non_keyframe", 10)] = True
    for kind in ("heldout", "heldout_at_gt_pose"):
        expected.update({(kind, i): False for i in range(N_HELDOUT)})
    assert views == expected
    counts = {key: group.n for key, group in rendering.groups.items()}
    assert counts == {"training_views": 2, "non_keyframes": 1, "keyframes": 4, "heldout_views": N_HELDOUT,
                      "heldout_at_gt_pose": N_HELDOUT}
    assert rendering.every == 5 and "departs" not in rendering.protocol


def test_renders_of_the_exact_map_match_the_captured_frames_to_uint8_rounding(exact_run):
    _, evaluation = exact_run
    for view in evaluation.to_dict()["rendering"]["views"]:
        assert view["psnr_db"] == pytest.approx(UINT8_ROUNDING_PSNR_DB, abs=1.0), view
        assert view["ssim"] > 0.999
        assert view["depth_l1_cm"] < 0.01  # depth PNG steps are 0.02 cm
        assert view["lpips"] is None or view["lpips"] < 0.01
    group = evaluation.rendering.groups["training_views"]
    assert group.psnr_db == pytest.approx(UINT8_ROUNDING_PSNR_DB, abs=1.0)
    if evaluation.rendering.lpips == LPIPS_NOT_AVAILABLE:
        assert group.lpips == LPIPS_NOT_AVAILABLE


def test_heldout_poses_are_ground_truth_moved_into_the_estimate_frame(exact_run, sequence):
    root, _ = exact_run
    trajectory, _ = evaluate_run_trajectory(read_run(root), sequence)
    specs = heldout_views(sequence.heldout(), est_from_gt_alignment(trajectory))
    expected = EST_FROM_GT @ gt_poses(N_HELDOUT, phase=0.07)
    np.testing.assert_allclose(np.stack([s.world_from_cam for s in specs]), expected, atol=1e-5)
    assert [s.kind for s in specs] == ["heldout_at_gt_pose"] * N_HELDOUT


def test_metrics_json_gets_the_evaluation_and_keeps_other_keys(exact_run):
    root, evaluation = exact_run
    metrics = _strict_json((root / "metrics.json").read_text())
    assert metrics["run"]["tracking_fps"] == 3.2 and "timings_ms" in metrics  # written by the run, kept
    stored = metrics["evaluation"]
    assert set(stored) == {
        "protocol",
        "dataset",
        "run",
        "trajectory",
        "trajectory_note",
        "rendering",
        "rendering_note",
        "elapsed_s",
        "sections",
    }
    assert stored["protocol"] == EVALUATION_PROTOCOL
    assert stored["run"] == {**evaluation.run.to_dict(), "path": str(root)}
    assert stored["run"]["completeness"] == "complete" and stored["run"]["partial"] is False
    assert stored["run"]["n_gaussians"] == 475 and stored["run"]["n_keyframes"] == len(KEYFRAMES)
    assert stored["dataset"]["n_frames"] == N_FRAMES and stored["dataset"]["n_heldout"] == N_HELDOUT
    assert stored["rendering"]["groups"] == evaluation.to_dict()["rendering"]["groups"]
    # Read back, the typed result gives the same JSON (the trajectory kept as JSON).
    assert RunEvaluation.from_dict(stored).to_dict() == stored


def test_pose_errors_of_non_keyframes_lower_only_their_psnr(tmp_path, sequence):
    root = write_run(tmp_path / "run", non_keyframe_offset_m=0.05)
    evaluation = evaluate_run(root, sequence, write_metrics=False).to_dict()
    groups = evaluation["rendering"]["groups"]
    assert groups["training_views"]["psnr_db"] > 55 and groups["keyframes"]["psnr_db"] > 55
    assert groups["non_keyframes"]["psnr_db"] < 30
    # The alignment now absorbs part of the offset: the held-out views at the aligned GT pose are
    # off by it, and localising them against the map takes most of it back.
    at_gt, localized = groups["heldout_at_gt_pose"], groups["heldout_views"]
    assert at_gt["psnr_db"] < 30 and localized["psnr_db"] > at_gt["psnr_db"] + 10
    assert localized["pose_correction_cm"] > 0.5
    assert evaluation["trajectory"]["ate_m"]["rmse"] > 0.01
    assert evaluation["trajectory"]["keyframe_ate_m"]["rmse"] < 1e-6
    assert not (root / "metrics.json").read_text().count("evaluation")


def test_localising_heldout_views_of_the_exact_map_keeps_their_pose(exact_run):
    _, evaluation = exact_run
    groups = evaluation.rendering.groups
    assert groups["heldout_views"].pose_correction_cm < 0.01
    at_gt_psnr_db = groups["heldout_at_gt_pose"].psnr_db
    assert groups["heldout_views"].psnr_db == pytest.approx(at_gt_psnr_db, abs=0.1)
    assert "Adam steps on the 6-DoF pose" in evaluation.rendering.heldout_localization


def test_heldout_views_are_scored_at_the_aligned_pose_only_without_localisation(tmp_path, sequence):
    evaluation = evaluate_run(write_run(tmp_path / "run"), sequence, localize_iters=0, write_metrics=False)
    groups = evaluation.rendering.groups
    assert groups["heldout_views"].n == 0 and groups["heldout_at_gt_pose"].n == N_HELDOUT
    assert "not localised" in evaluation.rendering.heldout_note


def test_an_unreadable_frame_is_left_out_and_reported(tmp_path, dataset):
    data = shutil.copytree(dataset, tmp_path / "data")
    corrupt_png_data(data / "rgb" / "000010.png")
    evaluation = evaluate_run(write_run(tmp_path / "run"), open_sequence(data), write_metrics=False)
    rendering = evaluation.to_dict()["rendering"]
    assert rendering["groups"]["non_keyframes"] == {"n": 0}
    assert [(v["kind"], v["frame_index"]) for v in rendering["unreadable_views"]] == [("non_keyframe", 10)]
    assert "000010.png" in rendering["unreadable_views"][0]["error"]
    assert rendering["groups"]["training_views"]["n"] == 2


def test_an_exact_render_has_infinite_psnr_written_as_strict_json(sequence):
    frame = sequence[0]
    view = RenderedView(ViewSpec(0, 0.0, "keyframe", True, np.eye(4)), frame, frame.rgb / 255.0, frame.depth)
    metrics = score_view(view)
    assert metrics.psnr_db == math.inf and metrics.ssim == pytest.approx(1.0) and metrics.depth_l1_cm == 0.0
    record = ViewRecord(0, 0.0, "keyframe", True, metrics)
    assert record.to_dict()["psnr_db"] == "inf"
    other = ViewRecord(0, 0.0, "keyframe", True, replace(metrics, psnr_db=40.0))
    summary = GroupSummary.of([record, other]).to_dict()
    assert summary["psnr_db"] == "inf" and summary["n"] == 2
    assert _strict_json(json.dumps(summary, allow_nan=False)) == summary
    assert ViewRecord.from_dict(record.to_dict()) == record


def test_black_border_pixels_are_left_out_of_colour_metrics(sequence):
    frame = sequence[0]
    rendered = frame.rgb / 255.0
    frame.rgb[:, :4] = 0  # as undistortion leaves a border
    view = RenderedView(ViewSpec(0, 0.0, "keyframe", True, np.eye(4)), frame, rendered, frame.depth)
    assert score_view(view).psnr_db == math.inf


def test_another_every_is_reported_as_a_departure(tmp_path, sequence):
    evaluation = evaluate_run(write_run(tmp_path / "run"), sequence, every=2, write_metrics=False)
    sampled = sorted(v.frame_index for v in evaluation.rendering.views if v.sampled)
    assert sampled == list(range(0, N_FRAMES, 2))
    assert "departs from the pinned protocol: every 2th frame" in evaluation.rendering.protocol
    assert "departs" in rendering_table(evaluation)
    with pytest.raises(EvaluationError, match="N >= 1"):
        evaluate_run(tmp_path / "run", sequence, every=0)


def test_a_reduced_resolution_is_a_reported_departure(tmp_path, sequence):
    evaluation = evaluate_run(
        write_run(tmp_path / "run"), sequence, resolution_scale=0.5, write_metrics=False
    )
    rendering = evaluation.rendering
    assert rendering.resolution_scale == 0.5
    assert "departs from the pinned protocol: images scaled by 0.5" in rendering.protocol
    assert "images scaled by 0.5" in rendering_table(evaluation)
    # The half-size render of the exact map against the area-averaged capture: close, not exact.
    assert 30 < rendering.groups["training_views"].psnr_db < UINT8_ROUNDING_PSNR_DB
    assert rendering.groups["heldout_views"].depth_l1_cm < 5.0
    with pytest.raises(EvaluationError, match=r"resolution scale must be in \(0, 1\]"):
        evaluate_run(tmp_path / "run", sequence, resolution_scale=2.0)


def test_without_ground_truth_the_trajectory_and_heldout_parts_say_why(tmp_path, dataset):
    data = shutil.copytree(dataset, tmp_path / "data", ignore=shutil.ignore_patterns("heldout"))
    (data / "groundtruth.txt").unlink()
    evaluation = evaluate_run(write_run(tmp_path / "run"), open_sequence(data), write_metrics=False)
    assert evaluation.trajectory is None and "no ground truth" in evaluation.trajectory_note
    assert evaluation.rendering.heldout_note == "no held-out views in the dataset"
    assert evaluation.rendering.groups["training_views"].n == 2


def test_a_run_without_map_or_keyframes_still_gets_its_trajectory_evaluated(tmp_path, sequence):
    root = write_run(tmp_path / "run")
    (root / "map.ply").unlink()
    (root / "keyframes.txt").unlink()
    evaluation = evaluate_run(root, sequence)
    assert evaluation.rendering is None and "map.ply: not found" in evaluation.rendering_note
    assert rendering_table(evaluation) == evaluation.rendering_note
    assert evaluation.run.n_keyframes == 0 and evaluation.run.map_ply_mb is None
    assert evaluation.trajectory.ate.stats.rmse < 1e-6 and evaluation.trajectory.keyframe_ate is None
    assert "keyframe ATE needs at least 3 keyframes" in evaluation.trajectory_note


def test_bad_run_folders_fail_with_one_sentence_naming_the_file(tmp_path, sequence):
    with pytest.raises(DatasetError, match="run folder not found"):
        evaluate_run(tmp_path / "missing", sequence)
    root = write_run(tmp_path / "run")
    (root / "map.ply").write_bytes(
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n"
    )
    with pytest.raises(DatasetError, match=r"map\.ply: not a 3DGS PLY, missing properties y, z"):
        evaluate_run(root, sequence)
    (root / "keyframes.txt").write_text("0.0 1 2 3\n")
    with pytest.raises(DatasetError, match=r"keyframes\.txt:1: expected 8 numbers"):
        evaluate_run(root, sequence)
    (root / "trajectory.txt").unlink()
    with pytest.raises(DatasetError, match=r"trajectory\.txt: trajectory file not found"):
        evaluate_run(root, sequence)


def test_a_run_of_another_dataset_is_refused(tmp_path, sequence):
    root = write_run(tmp_path / "run")
    for name in ("trajectory.txt", "keyframes.txt"):
        timestamps_s, poses = read_tum_trajectory(root / name)
        write_tum_trajectory(root / name, timestamps_s + 50.0, poses)  # another clock
    with pytest.raises(EvaluationError, match="was the run made on this dataset"):
        evaluate_run(root, sequence)


def test_an_interrupted_run_is_evaluated_and_marked_partial(tmp_path, sequence):
    root = write_run(tmp_path / "run")
    metrics = json.loads((root / "metrics.json").read_text())
    metrics["run"]["complete"] = False
    (root / "metrics.json").write_text(json.dumps(metrics))
    evaluation = evaluate_run(root, sequence, localize_iters=0)
    assert evaluation.run.partial and evaluation.to_dict()["run"]["partial"] is True
    text = format_run_evaluation(evaluation)
    assert text.startswith("WARNING: PARTIAL RUN") and "--resume" in text
    page = write_report(root, evaluation, sequence).read_text()
    assert 'class="partial">PARTIAL RUN' in page and "PARTIAL (interrupted)" in page


def test_a_corrupt_metrics_json_is_rebuilt_with_the_runs_sections_and_the_evaluation(tmp_path, sequence):
    root = write_run(tmp_path / "run")
    run_sections = json.loads((root / "metrics.json").read_text())
    write_checkpoint(root / "checkpoint" / "checkpoint.npz", {"complete": True, "run_metrics": run_sections})
    (root / "metrics.json").write_text('{"run": {"n_frames": 12')  # truncated
    evaluation = evaluate_run(root, sequence, localize_iters=0)
    rebuilt = json.loads((root / "metrics.json").read_text())
    assert set(rebuilt) == set(run_sections) | {"evaluation"}
    assert rebuilt["run"] == run_sections["run"] and rebuilt["timings_ms"] == run_sections["timings_ms"]
    assert rebuilt["evaluation"]["run"]["completeness"] == evaluation.run.completeness == "complete"


@dataclass
class _CountSection:
    """A further evaluation section, as the structure or mesh evaluations add theirs."""

    n_views: int
    key: str = "view_count"
    title: str = "View count"

    def to_dict(self) -> dict:
        return {"n_views": self.n_views}


def test_a_further_section_is_one_evaluator_and_one_report_function(tmp_path, sequence, monkeypatch):
    from mgslam.eval import report, run_evaluation

    root = write_run(tmp_path / "run")
    evaluators = [lambda run, seq, trajectory: _CountSection(len(seq))]
    monkeypatch.setattr(run_evaluation, "SECTION_EVALUATORS", evaluators)
    section_report = lambda s, run, seq: f"<h2>{s.title}: {s.n_views}</h2>"  # noqa: E731
    monkeypatch.setitem(report.SECTION_REPORTS, "view_count", section_report)
    evaluation = evaluate_run(root, sequence, localize_iters=0)
    stored = json.loads((root / "metrics.json").read_text())["evaluation"]
    assert stored["sections"] == ["view_count"] and stored["view_count"] == {"n_views": N_FRAMES}
    assert "View count: see metrics.json 'view_count'" in format_run_evaluation(evaluation)
    assert f"<h2>View count: {N_FRAMES}</h2>" in write_report(root, evaluation, sequence).read_text()
