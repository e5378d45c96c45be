"""Evaluation of a finished run folder against its dataset, under the pinned protocol.

A run folder (:class:`mgslam.io.run_dir.RunDirectory`) holds ``trajectory.txt`` (TUM, every
frame), ``keyframes.txt`` (TUM, the keyframes' final poses) and ``map.ply`` (3DGS Gaussians).
:func:`evaluate_run` measures:

- **trajectory**: ATE over all frames and over the keyframes alone (SE(3) Umeyama alignment,
  association within 0.02 s), and RPE over one frame, by :mod:`mgslam.eval.trajectory`;
- **rendering**: the map rendered at the *estimated* pose of every ``every``-th frame (5 in the
  protocol) and of every keyframe, compared with the captured frame (PSNR, SSIM, depth L1, LPIPS
  when its weights are installed) and summarised per group: ``training_views`` (sampled frames that
  are keyframes), ``non_keyframes`` (sampled frames that are not), ``keyframes`` (every keyframe:
  the PSNR-per-keyframe curve) and, for synthetic data with a ``heldout/`` folder, the held-out
  views: ``heldout_at_gt_pose`` rendered at the ground-truth pose mapped into the estimate's world
  frame through the inverse of the ATE alignment, and ``heldout_views`` rendered after that pose
  is localised against the map (:func:`mgslam.mapping.localize.localize_frame`, the test-time
  pose optimisation of pose-free novel-view evaluation): the global alignment leaves about the ATE
  (a centimetre, a few tenths of a degree) between a view and the map around it, which shifts a
  render by pixels. Each localised record gives its pose correction.

Colour metrics are taken on the *valid* pixels: captured pixels that are not pure black (this
drops the black border that undistortion leaves; every pixel when none is black). Depth L1 is
taken on pixels with a valid depth in both the capture and the render; the rendered depth is the
expected depth (:meth:`mgslam.render.RenderOutput.expected_depth`: the alpha-blended depth divided
by alpha, where alpha >= 0.5), the depth the mapper's alpha-weighted depth loss fits to the capture.

Results are typed (:mod:`mgslam.eval.run_results`: :class:`~mgslam.eval.run_results.RunEvaluation`
and its parts, each with ``to_dict()``); :func:`evaluate_run` writes their JSON into ``metrics.json``
under the key ``"evaluation"``, beside the run's own sections. A run interrupted before its final
outputs is evaluated as it is and marked partial (``run.completeness``).

Further evaluations (structure completion, mesh) hook in through :data:`SECTION_EVALUATORS`: each
entry is a function ``(run: RunFiles, sequence, trajectory) -> section | None`` (``trajectory``: the
:class:`TrajectoryEvaluation` or None, whose ATE alignment maps the run into the ground truth)
returning a dataclass with
``key``, ``title`` and ``to_dict()`` (:class:`~mgslam.eval.run_results.EvaluationSection`).
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
import torch
import yaml

from mgslam.datasets.base import Sequence
from mgslam.errors import DatasetError, EvaluationError, MgslamError
from mgslam.eval.image import LPIPS_NOT_AVAILABLE, ImageMetrics, evaluate_view, format_rendering_table
from mgslam.eval.lpips import find_lpips_weights
from mgslam.eval.mesh_quality import MeshSection, evaluate_run_meshes
from mgslam.eval.protocol import (
    ATE_MAX_DT_S,
    EVALUATION_PROTOCOL,
    RENDER_EVERY_N_FRAMES,
    rendering_protocol_line,
)
from mgslam.eval.run_results import (
    HELDOUT_KINDS,
    VIEW_GROUPS,
    DatasetInfo,
    RenderingEvaluation,
    RunEvaluation,
    RunInfo,
    ViewRecord,
    group_records,
)
from mgslam.eval.surface_depth import SurfaceDepth
from mgslam.eval.trajectory import (
    TrajectoryEvaluation,
    evaluate_trajectory,
    format_trajectory_table,
    keyframe_ate,
)
from mgslam.geometry import invert
from mgslam.io.association import associate_timestamps
from mgslam.io.ply_gaussians import read_gaussian_ply
from mgslam.io.run_dir import RunDirectory

if TYPE_CHECKING:  # structure_completion imports this module
    from mgslam.eval.structure_completion import StructureSection
from mgslam.io.trajectory import read_tum_trajectory
from mgslam.mapping.keyframe_window import resize_depth
from mgslam.mapping.localize import (
    LOCALIZE_ITERS,
    LOCALIZE_LAMBDA_DEPTH,
    localize_frame,
)
from mgslam.render import GaussianParams, params_from_arrays, render, resolve_backend
from mgslam.types import Camera, Frame

logger = logging.getLogger(__name__)

#: Largest difference (s) between a frame's timestamp and the run's pose for it (TUM files keep
#: 6 decimals, so a frame's own timestamp comes back within 5e-7 s).
POSE_MATCH_TOLERANCE_S = 1e-4
#: Description of the pixels colour metrics are taken on (see the module docstring).
COLOUR_MASK_RULE = "captured pixels that are not pure black (all pixels when every one is)"
TRUE_DEPTH_RULE = (
    "true depth L1: the same rendered depth against the scene mesh ray-cast at the frame's ground-truth "
    "pose, on the same pixels"
)
#: Further evaluations, each ``(run, sequence, trajectory) -> section or None`` (module docstring);
#: the mesh evaluator is appended below its definition.
SECTION_EVALUATORS: list = []
DEPTH_RULE = (
    "expected rendered depth (alpha-blended depth / alpha, where alpha >= 0.5) against captured depth, "
    "pixels valid in both"
)


@dataclass
class RunFiles:
    """The outputs of a run that evaluation reads.

    Attributes:
        root: the run folder.
        timestamps_s, world_from_cam: N timestamps and N×4×4 estimated poses (``trajectory.txt``).
        keyframe_timestamps_s, keyframe_world_from_cam: the same for the keyframes (``keyframes.txt``).
        background: RGB in 0..1 the map was rendered on (``mapping.background`` of ``config.yaml``).
        gaussians: the map of ``map.ply`` (float32 CPU tensors, no semantic features), read on first use.
        map_ply_bytes: size of ``map.ply`` in bytes.
    """

    root: Path
    timestamps_s: np.ndarray
    world_from_cam: np.ndarray
    keyframe_timestamps_s: np.ndarray
    keyframe_world_from_cam: np.ndarray
    background: tuple[float, float, float]

    @property
    def map_ply(self) -> Path:
        return RunDirectory(self.root, create=False).map_ply

    @functools.cached_property
    def gaussians(self) -> GaussianParams:
        return gaussian_params_from_ply(self.map_ply)

    @property
    def map_ply_bytes(self) -> int:
        return self.map_ply.stat().st_size


def gaussian_params_from_ply(path: str | Path) -> GaussianParams:
    """The Gaussians of a 3DGS PLY as render parameters; colours are the SH degree-0 RGB clamped to
    0..1 (as the mapper renders them); semantic channels are left out."""
    return params_from_arrays(read_gaussian_ply(path))


def _background(config_path: Path) -> tuple[float, float, float]:
    if not config_path.is_file():
        return (0.0, 0.0, 0.0)
    try:
        config = yaml.safe_load(config_path.read_text(encoding="utf-8")) or {}
    except yaml.YAMLError as exc:
        raise DatasetError(f"{config_path}: not valid YAML ({exc.__class__.__name__})") from exc
    mapping = config.get("mapping") if isinstance(config, dict) else None
    value = mapping.get("background") if isinstance(mapping, dict) else None
    if value is None:
        return (0.0, 0.0, 0.0)
    if not (isinstance(value, list | tuple) and len(value) == 3):
        raise DatasetError(f"{config_path}: mapping.background must be three numbers in 0..1, got {value!r}")
    return tuple(float(v) for v in value)


def read_run(run_dir: str | Path) -> RunFiles:
    """Reads the trajectory and keyframes of a finished run (its map on first use of ``gaussians``);
    a missing ``keyframes.txt`` means no keyframes.

    Raises:
        DatasetError: the folder or trajectory.txt is missing, or a file is malformed (naming the
            file); ``gaussians`` raises it for map.ply.
    """
    root = Path(run_dir)
    if not root.is_dir():
        raise DatasetError(f"{root}: run folder not found")
    files = RunDirectory(root, create=False)
    timestamps_s, world_from_cam = read_tum_trajectory(files.trajectory)
    if files.keyframes.is_file():
        keyframe_timestamps_s, keyframe_world_from_cam = read_tum_trajectory(files.keyframes)
    else:  # a run without keyframes writes none
        logger.warning("%s not found: evaluating a run without keyframes", files.keyframes)
        keyframe_timestamps_s, keyframe_world_from_cam = np.zeros(0), np.zeros((0, 4, 4))
    return RunFiles(
        root=root,
        timestamps_s=timestamps_s,
        world_from_cam=world_from_cam,
        keyframe_timestamps_s=keyframe_timestamps_s,
        keyframe_world_from_cam=keyframe_world_from_cam,
        background=_background(files.config),
    )


def evaluate_run_trajectory(run: RunFiles, sequence: Sequence) -> tuple[TrajectoryEvaluation | None, str]:
    """ATE/RPE of the run's trajectory against the sequence's ground truth, with the keyframe ATE
    when at least 3 keyframes have ground truth.

    Returns:
        ``(evaluation, note)``: ``evaluation`` is None when there is no ground truth or the
        trajectories cannot be compared; ``note`` says why (or why the keyframe ATE is missing).
    """
    ground_truth = sequence.ground_truth()
    if ground_truth is None:
        return None, f"no ground truth in {sequence.path}"
    gt_timestamps_s, gt_world_from_cam = ground_truth
    try:
        evaluation = evaluate_trajectory(
            gt_timestamps_s, gt_world_from_cam, run.timestamps_s, run.world_from_cam, max_dt_s=ATE_MAX_DT_S
        )
    except EvaluationError as exc:
        return None, f"{run.root / 'trajectory.txt'} against the ground truth of {sequence.path}: {exc}"
    try:
        keyframes = keyframe_ate(evaluation.associated, run.keyframe_timestamps_s)
    except EvaluationError as exc:
        return evaluation, f"keyframe ATE: {exc}"
    return replace(evaluation, keyframe_ate=keyframes), ""


def est_from_gt_alignment(evaluation: TrajectoryEvaluation) -> np.ndarray:
    """4×4 ``est_world_from_gt_world``: the inverse of the (rigid) ATE alignment."""
    alignment = evaluation.ate.alignment
    if abs(alignment.scale - 1.0) > 1e-12:
        raise EvaluationError("held-out views need a rigid (SE(3)) alignment, got a scaled one")
    return invert(alignment.matrix())


@dataclass(frozen=True)
class ViewSpec:
    """One view to render: a frame of a sequence and the pose (estimate's world frame) to render at.

    Attributes:
        frame_index: index in its sequence (the held-out sequence for the held-out kinds).
        timestamp_s: the frame's timestamp.
        kind: ``"keyframe"``, ``"non_keyframe"``, ``"heldout"`` (localised) or ``"heldout_at_gt_pose"``.
        sampled: the frame is one of the protocol's every-N-th frames.
        world_from_cam: 4×4 pose the map is rendered at.
    """

    frame_index: int
    timestamp_s: float
    kind: str
    sampled: bool
    world_from_cam: np.ndarray


def _matches(query_s: np.ndarray, reference_s: np.ndarray) -> dict[int, int]:
    """``{query index: reference index}`` of timestamps within :data:`POSE_MATCH_TOLERANCE_S`."""
    if len(query_s) == 0 or len(reference_s) == 0:
        return {}
    first, second = associate_timestamps(query_s, reference_s, max_dt_s=POSE_MATCH_TOLERANCE_S)
    return dict(zip(first.tolist(), second.tolist(), strict=True))


def select_views(run: RunFiles, frame_timestamps_s: np.ndarray, every: int) -> list[ViewSpec]:
    """Every keyframe and every ``every``-th frame (indices 0, every, 2 every, ...) that has a pose.

    Keyframes are rendered at their ``keyframes.txt`` pose (the pose the map was optimised with),
    other frames at their ``trajectory.txt`` pose. Sorted by frame index.
    """
    keyframe_of = _matches(frame_timestamps_s, run.keyframe_timestamps_s)
    pose_of = _matches(frame_timestamps_s, run.timestamps_s)
    views = []
    for index, timestamp_s in enumerate(frame_timestamps_s):
        sampled = index % every == 0
        if index in keyframe_of:
            pose = run.keyframe_world_from_cam[keyframe_of[index]]
            views.append(ViewSpec(index, float(timestamp_s), "keyframe", sampled, pose))
        elif sampled and index in pose_of:
            views.append(
                ViewSpec(index, float(timestamp_s), "non_keyframe", True, run.world_from_cam[pose_of[index]])
            )
    return views


def heldout_views(heldout: Sequence, est_world_from_gt_world: np.ndarray) -> list[ViewSpec]:
    """The held-out frames at their ground-truth poses moved into the estimate's world frame
    (kind ``"heldout_at_gt_pose"``).

    Raises:
        DatasetError: the held-out sequence has no per-frame ground-truth pose.
    """
    ground_truth = heldout.ground_truth()
    if ground_truth is None:
        raise DatasetError(f"{heldout.path}: held-out views need ground-truth poses (groundtruth.txt)")
    gt_timestamps_s, gt_world_from_cam = ground_truth
    pose_of = _matches(heldout.timestamps, gt_timestamps_s)
    missing = len(heldout) - len(pose_of)
    if missing:
        raise DatasetError(
            f"{heldout.path}: {missing} of {len(heldout)} held-out frames have no ground-truth pose"
        )
    poses = est_world_from_gt_world @ gt_world_from_cam[[pose_of[i] for i in range(len(heldout))]]
    kind = "heldout_at_gt_pose"
    return [ViewSpec(i, float(t), kind, False, poses[i]) for i, t in enumerate(heldout.timestamps)]


@dataclass
class RenderedView:
    """A render (H×W×3 float RGB in 0..1, H×W depth in metres) of a view, beside its frame."""

    spec: ViewSpec
    frame: Frame
    rgb: np.ndarray
    depth_m: np.ndarray


def resized_frame(frame: Frame, camera: Camera) -> Frame:
    """``frame`` at ``camera``'s size: colour area-averaged, depth as the mapper resamples it
    (:func:`mgslam.mapping.keyframe_window.resize_depth`: pixels across depth edges invalid)."""
    if frame.rgb.shape[:2] == (camera.height, camera.width):
        return frame
    size = (camera.width, camera.height)
    return replace(
        frame,
        rgb=cv2.resize(frame.rgb, size, interpolation=cv2.INTER_AREA),
        depth=resize_depth(frame.depth, *size),
        semantics=None,
    )


def view_camera(camera: Camera, resolution_scale: float) -> Camera:
    """The camera views are rendered through: ``camera`` itself, or scaled by ``resolution_scale``."""
    return camera if resolution_scale == 1.0 else camera.scaled(resolution_scale)


def render_view(
    run: RunFiles,
    camera: Camera,
    spec: ViewSpec,
    frame: Frame,
    *,
    backend: str = "auto",
    resolution_scale: float = 1.0,
) -> RenderedView:
    """Renders the run's map at ``spec.world_from_cam`` through ``camera`` (no gradients), or
    through ``camera.scaled(resolution_scale)`` beside the frame resized to it.

    Raises:
        DatasetError: the frame's size differs from the camera's.
    """
    if frame.rgb.shape[:2] != (camera.height, camera.width):
        raise DatasetError(
            f"frame {spec.frame_index} is {frame.width}x{frame.height} pixels, "
            f"the camera {camera.width}x{camera.height}"
        )
    if resolution_scale != 1.0:
        camera = view_camera(camera, resolution_scale)
        frame = resized_frame(frame, camera)
    with torch.no_grad():
        out = render(run.gaussians, camera, spec.world_from_cam, background=run.background, backend=backend)
    rgb = out.color.clamp(0.0, 1.0).numpy().astype(np.float64)
    return RenderedView(spec, frame, rgb, out.expected_depth().numpy().astype(np.float64))


def colour_mask(rgb: np.ndarray) -> np.ndarray | None:
    """H×W bool mask of the valid colour pixels (:data:`COLOUR_MASK_RULE`), ``None`` for all."""
    mask = np.asarray(rgb).max(axis=-1) > 0
    return None if mask.all() or not mask.any() else mask


def score_view(
    view: RenderedView,
    *,
    lpips_weights_dir: str | Path | None = None,
    true_depth_m: np.ndarray | None = None,
) -> ImageMetrics:
    """PSNR, SSIM and LPIPS on the valid colour pixels, depth L1 where both depths are valid
    (against ``true_depth_m`` too, on the same pixels, when given)."""
    depth = view.frame.depth
    has_depth = bool(np.any((depth > 0) & np.isfinite(depth) & (view.depth_m > 0)))
    return evaluate_view(
        view.rgb,
        view.frame.rgb,
        mask=colour_mask(view.frame.rgb),
        rendered_depth_m=view.depth_m if has_depth else None,
        reference_depth_m=depth if has_depth else None,
        true_depth_m=true_depth_m if has_depth else None,
        lpips_weights_dir=lpips_weights_dir,
    )


def rendering_table(evaluation: RunEvaluation) -> str:
    """The text table of an :func:`evaluate_run` result's rendering groups, with the protocol line
    (the reason when there is no rendering part)."""
    rendering = evaluation.rendering
    if rendering is None:
        return evaluation.rendering_note
    groups = group_records(rendering.views)
    table = format_rendering_table({VIEW_GROUPS[k]: [r.metrics for r in v] for k, v in groups.items()})
    # The last line is the pinned protocol; this run's line adds any departure from it.
    lines = [table.rsplit("\n", 1)[0], rendering.protocol]
    if rendering.heldout_localization:
        lines.append(rendering.heldout_localization)
    return "\n".join(lines)


def format_run_evaluation(evaluation: RunEvaluation) -> str:
    """Text of an :func:`evaluate_run` result: a partial-run warning, the trajectory table
    (:func:`mgslam.eval.trajectory.format_trajectory_table`) or why there is none, then
    :func:`rendering_table` and a line per further section."""
    lines = [f"WARNING: {evaluation.partial_note}"] if evaluation.partial_note else []
    if evaluation.trajectory is not None:
        lines.append(format_trajectory_table(evaluation.trajectory))
    if evaluation.trajectory_note:
        lines.append(f"note: {evaluation.trajectory_note}")
    lines.append(rendering_table(evaluation))
    lines += [f"{section.title}: see metrics.json '{section.key}'" for section in evaluation.sections]
    return "\n".join(lines)


def _rendering_protocol(every: int, resolution_scale: float) -> str:
    line = rendering_protocol_line()
    departures = []
    if every != RENDER_EVERY_N_FRAMES:
        departures.append(f"every {every}th frame instead of every {RENDER_EVERY_N_FRAMES}th")
    if resolution_scale != 1.0:
        departures.append(f"images scaled by {resolution_scale:g}")
    if departures:
        line += " [departs from the pinned protocol: " + ", ".join(departures) + "]"
    return line


def heldout_localization_rule(localize_iters: int) -> str:
    """How the held-out views were localised before scoring (one sentence)."""
    if localize_iters <= 0:
        return "held-out views scored at the aligned ground-truth pose only (no localisation)"
    return (
        f"held-out views scored at the aligned ground-truth pose and after localising that pose against "
        f"the map: {localize_iters} Adam steps on the 6-DoF pose, colour L1 + {LOCALIZE_LAMBDA_DEPTH:g} x "
        f"depth L1 (m) at full resolution, the map frozen"
    )


def _ground_truth_by_frame(sequence: Sequence | None) -> dict[int, np.ndarray]:
    """``{frame index: 4×4 ground-truth world_from_cam}`` of the frames that have one."""
    ground_truth = None if sequence is None else sequence.ground_truth()
    if ground_truth is None:
        return {}
    gt_timestamps_s, gt_world_from_cam = ground_truth
    return {i: gt_world_from_cam[j] for i, j in _matches(sequence.timestamps, gt_timestamps_s).items()}


def heldout_sequence(sequence: Sequence) -> Sequence | None:
    """The held-out views of a sequence (synthetic data: ``heldout()``), or None."""
    return sequence.heldout() if callable(getattr(sequence, "heldout", None)) else None


def evaluate_rendering(
    run: RunFiles,
    sequence: Sequence,
    trajectory: TrajectoryEvaluation | None,
    *,
    every: int = RENDER_EVERY_N_FRAMES,
    backend: str = "auto",
    lpips_weights_dir: str | Path | None = None,
    resolution_scale: float = 1.0,
    localize_iters: int = LOCALIZE_ITERS,
) -> RenderingEvaluation:
    """Renders and scores the views of :func:`select_views` and the held-out views (when the
    sequence has them and ``trajectory`` gives the alignment: each at the aligned ground-truth pose
    and, unless ``localize_iters`` is 0, after that many localisation steps); the ``rendering``
    part of :func:`evaluate_run`.

    Raises:
        EvaluationError: no frame of the sequence has a pose in the run.
    """
    views = select_views(run, sequence.timestamps, every)
    if not views:
        raise EvaluationError(
            f"{run.root}: no frame of {sequence.path} has a pose in trajectory.txt or keyframes.txt "
            "(was the run made on this dataset?)"
        )
    heldout = heldout_sequence(sequence)
    jobs = [(sequence, v) for v in views]
    heldout_note = ""
    if heldout is None:
        heldout_note = "no held-out views in the dataset"
    elif trajectory is None:
        heldout_note = "held-out views need the ATE alignment, which needs ground truth"
    else:
        jobs += [(heldout, v) for v in heldout_views(heldout, est_from_gt_alignment(trajectory))]
    surface = SurfaceDepth.of(sequence)
    true_poses = (
        {"heldout": _ground_truth_by_frame(heldout), "trajectory": _ground_truth_by_frame(sequence)}
        if surface is not None
        else {}
    )
    def score(source: Sequence, spec: ViewSpec, frame: Frame) -> ViewRecord:
        view = render_view(
            run, source.camera, spec, frame, backend=backend, resolution_scale=resolution_scale
        )
        poses = true_poses.get("heldout" if spec.kind in HELDOUT_KINDS else "trajectory", {})
        true_pose = poses.get(spec.frame_index)
        true_depth = None
        if true_pose is not None:
            true_depth = surface.depth(view_camera(source.camera, resolution_scale), true_pose)
        metrics = score_view(view, lpips_weights_dir=lpips_weights_dir, true_depth_m=true_depth)
        return ViewRecord(spec.frame_index, spec.timestamp_s, spec.kind, spec.sampled, metrics)

    records, unreadable = [], []
    for source, spec in jobs:
        try:
            frame = source[spec.frame_index]
        except DatasetError as exc:  # a corrupt frame is reported and skipped, as the run skipped it
            logger.warning("view of frame %d left out: %s", spec.frame_index, exc)
            unreadable.append({"frame_index": spec.frame_index, "kind": spec.kind, "error": str(exc)})
            continue
        records.append(score(source, spec, frame))
        if spec.kind == "heldout_at_gt_pose" and localize_iters > 0:
            localized = localize_frame(
                run.gaussians, source.camera, spec.world_from_cam, frame.rgb, frame.depth,
                iters=localize_iters, background=run.background, backend=backend,
            )
            localized_spec = replace(spec, kind="heldout", world_from_cam=localized.world_from_cam)
            record = replace(
                score(source, localized_spec, frame),
                pose_correction_cm=100.0 * localized.correction_m,
                pose_correction_deg=localized.correction_deg,
                world_from_cam=localized.world_from_cam,
            )
            records.append(record)
    if heldout is not None and trajectory is not None and localize_iters <= 0:
        heldout_note = "held-out views not localised against the map (localize_iters 0)"
    lpips_found = find_lpips_weights(lpips_weights_dir) is not None
    return RenderingEvaluation(
        protocol=_rendering_protocol(every, resolution_scale),
        heldout_localization=heldout_localization_rule(localize_iters) if heldout is not None else None,
        every=every,
        resolution_scale=resolution_scale,
        backend=resolve_backend(backend, run.gaussians.means.device),
        colour_pixels=COLOUR_MASK_RULE,
        depth=DEPTH_RULE,
        true_depth=TRUE_DEPTH_RULE if surface is not None else None,
        lpips="AlexNet v0.1 (local weights)" if lpips_found else LPIPS_NOT_AVAILABLE,
        views=records,
        unreadable_views=unreadable,
        heldout_note=heldout_note,
    )


def _evaluate_meshes(
    run: RunFiles, sequence: Sequence, trajectory: TrajectoryEvaluation | None
) -> MeshSection | None:
    """Mesh scores (:func:`mgslam.eval.mesh_quality.evaluate_run_meshes`) when there is ground truth."""
    ground_truth = sequence.ground_truth()
    if ground_truth is None or trajectory is None:
        return None
    gt_from_est = trajectory.pose_alignment().matrix()  # the orientations fix the tilt (see its doc)
    scores = evaluate_run_meshes(run.root, sequence.path, sequence.camera, ground_truth[1], gt_from_est)
    return None if scores is None else MeshSection(scores)


def _evaluate_structure(
    run: RunFiles, sequence: Sequence, trajectory: TrajectoryEvaluation | None
) -> StructureSection | None:
    """Structure-completion figures (:func:`mgslam.eval.structure_completion.evaluate_structure`)
    when the run was completed; without a scene mesh the section holds no figures."""
    from mgslam.eval.structure_completion import StructureSection, evaluate_structure  # imports this module

    if not RunDirectory(run.root, create=False).map_completed_ply.is_file():
        return None
    if not (sequence.path / "scene" / "mesh.ply").is_file():
        return StructureSection(None)
    try:
        return StructureSection(evaluate_structure(run.root, sequence))
    except MgslamError as exc:
        logger.warning("structure completion not evaluated: %s", exc)
        return StructureSection(None)


SECTION_EVALUATORS.extend([_evaluate_structure, _evaluate_meshes])


def evaluate_run(
    run_dir: str | Path,
    sequence: Sequence,
    *,
    every: int = RENDER_EVERY_N_FRAMES,
    backend: str = "auto",
    lpips_weights_dir: str | Path | None = None,
    resolution_scale: float = 1.0,
    localize_iters: int = LOCALIZE_ITERS,
    write_metrics: bool = True,
) -> RunEvaluation:
    """Evaluates a finished run against its dataset (see the module docstring) and, unless
    ``write_metrics`` is false, writes the result into the run's ``metrics.json`` as ``"evaluation"``
    (the run's own sections kept; see :meth:`mgslam.io.run_dir.RunDirectory.write_evaluation`).

    Args:
        run_dir: the run folder (``trajectory.txt``, ``keyframes.txt``, ``map.ply``).
        sequence: the dataset the run was made on (held-out views when it has ``heldout()``).
        every: render every ``every``-th frame (the protocol's 5).
        backend: :func:`mgslam.render.render` backend.
        lpips_weights_dir: where to look first for the LPIPS weights.
        resolution_scale: render and compare at this fraction of the image size (1 in the
            protocol; 0.5, say, to score a map at the mapping resolution it was trained at).
        localize_iters: localisation steps of each held-out view before it is scored again
            (0: held-out views only at the aligned ground-truth pose).

    Returns:
        :class:`~mgslam.eval.run_results.RunEvaluation`: dataset, run (poses, keyframes, Gaussians,
        map.ply size, whether the run is partial), trajectory (or None and why), rendering
        (:func:`evaluate_rendering`; None for a run without ``map.ply``, and why), the sections of
        :data:`SECTION_EVALUATORS`, the time taken.

    Raises:
        DatasetError: a run file or a frame is missing or malformed.
        EvaluationError: ``every`` < 1, or the run and the sequence share no frame.
    """
    if every < 1:
        raise EvaluationError(f"render every N-th frame needs N >= 1, got {every}")
    if not 0 < resolution_scale <= 1:
        raise EvaluationError(f"resolution scale must be in (0, 1], got {resolution_scale}")
    start = time.perf_counter()
    run = read_run(run_dir)
    has_map = run.map_ply.is_file()
    n_gaussians = len(run.gaussians) if has_map else 0  # a bad map.ply fails before any work
    trajectory, trajectory_note = evaluate_run_trajectory(run, sequence)
    rendering, rendering_note = (
        None,
        f"{run.map_ply}: not found (a run without mapping); no rendering metrics",
    )
    if has_map:
        rendering_note = ""
        rendering = evaluate_rendering(
            run,
            sequence,
            trajectory,
            every=every,
            backend=backend,
            lpips_weights_dir=lpips_weights_dir,
            resolution_scale=resolution_scale,
            localize_iters=localize_iters,
        )
    heldout = heldout_sequence(sequence)
    evaluation = RunEvaluation(
        protocol=EVALUATION_PROTOCOL,
        dataset=DatasetInfo(
            path=str(sequence.path),
            name=sequence.name,
            format=sequence.format_name,
            n_frames=len(sequence),
            n_heldout=len(heldout) if heldout is not None else 0,
            camera=sequence.camera.to_dict(),
        ),
        run=RunInfo(
            path=str(run.root),
            n_poses=len(run.timestamps_s),
            n_keyframes=len(run.keyframe_timestamps_s),
            n_gaussians=n_gaussians,
            map_ply_mb=run.map_ply_bytes / 1e6 if has_map else None,
            completeness=RunDirectory(run.root, create=False).completeness(),
        ),
        trajectory=trajectory,
        trajectory_note=trajectory_note,
        rendering=rendering,
        rendering_note=rendering_note,
        elapsed_s=0.0,
    )
    evaluation.sections = [
        s for s in (evaluate(run, sequence, trajectory) for evaluate in SECTION_EVALUATORS) if s
    ]
    evaluation.elapsed_s = time.perf_counter() - start
    if evaluation.run.partial:
        logger.warning("%s: %s", run.root, evaluation.partial_note)
    logger.info("evaluated %s in %.1f s", run.root, evaluation.elapsed_s)
    if write_metrics:
        RunDirectory(run.root, create=False).write_evaluation(evaluation.to_dict())
    return evaluation
