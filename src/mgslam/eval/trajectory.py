"""Trajectory metrics: association, ATE after Umeyama alignment, keyframe ATE, RPE.

Poses are ``world_from_cam`` (N×4×4 float64, metres). The estimate is aligned onto the ground
truth (``gt_world_from_est_world``) by :func:`mgslam.geometry.umeyama_alignment` on the camera
positions: SE(3) by default (the pinned protocol for RGB-D), Sim(3) on request.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mgslam.errors import EvaluationError
from mgslam.eval.protocol import ATE_MAX_DT_S, trajectory_protocol_line
from mgslam.geometry import Similarity, invert, pose_alignment, umeyama_alignment
from mgslam.io.association import associate_timestamps
from mgslam.io.trajectory import read_tum_trajectory

RPE_DELTA_UNITS = ("frames", "m")


@dataclass(frozen=True)
class ErrorStats:
    """Summary of N non-negative errors (units of the errors)."""

    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    count: int

    @classmethod
    def of(cls, errors: np.ndarray) -> ErrorStats:
        """Statistics of a non-empty 1-D array of errors."""
        errors = np.asarray(errors, dtype=np.float64).reshape(-1)
        if errors.size == 0:
            raise EvaluationError("no errors to summarise (empty selection of poses)")
        return cls(
            rmse=float(np.sqrt(np.mean(errors**2))),
            mean=float(np.mean(errors)),
            median=float(np.median(errors)),
            std=float(np.std(errors)),
            min=float(np.min(errors)),
            max=float(np.max(errors)),
            count=int(errors.size),
        )

    def as_dict(self) -> dict[str, float | int]:
        return {
            "rmse": self.rmse,
            "mean": self.mean,
            "median": self.median,
            "std": self.std,
            "min": self.min,
            "max": self.max,
            "count": self.count,
        }


@dataclass(frozen=True)
class AssociatedPoses:
    """Estimate and ground-truth poses paired by timestamp.

    Attributes:
        timestamps_s: K estimate timestamps (seconds), increasing order of the estimate file.
        gt_world_from_cam: K×4×4 ground-truth poses.
        est_world_from_cam: K×4×4 estimated poses (in the estimate's own world frame).
        max_dt_s: association threshold used.
        n_gt, n_est: number of poses before association.
    """

    timestamps_s: np.ndarray
    gt_world_from_cam: np.ndarray
    est_world_from_cam: np.ndarray
    max_dt_s: float
    n_gt: int
    n_est: int

    def __len__(self) -> int:
        return len(self.timestamps_s)


@dataclass(frozen=True)
class AteResult:
    """Absolute trajectory error.

    Attributes:
        stats: statistics of ``errors_m``.
        errors_m: K translation errors after alignment, metres.
        alignment: ``gt_world_from_est_world`` applied to the estimate.
        aligned_est_world_from_cam: K×4×4 estimate poses after alignment.
        with_scale: whether the alignment estimated a scale (Sim(3)).
    """

    stats: ErrorStats
    errors_m: np.ndarray
    alignment: Similarity
    aligned_est_world_from_cam: np.ndarray
    with_scale: bool


@dataclass(frozen=True)
class RpeResult:
    """Relative pose error over pose pairs ``(i, j)``.

    Attributes:
        translation: statistics of ``translation_errors_m`` (metres).
        rotation: statistics of ``rotation_errors_deg`` (degrees).
        pairs: P×2 indices into the associated poses.
        delta: the pair spacing, in ``delta_unit`` ("frames" or "m" of ground-truth path).
    """

    translation: ErrorStats
    rotation: ErrorStats
    translation_errors_m: np.ndarray
    rotation_errors_deg: np.ndarray
    pairs: np.ndarray
    delta: float
    delta_unit: str


def _check_poses(name: str, timestamps_s: np.ndarray, world_from_cam: np.ndarray) -> None:
    if world_from_cam.ndim != 3 or world_from_cam.shape[1:] != (4, 4):
        raise EvaluationError(f"{name} poses must be N×4×4, got shape {world_from_cam.shape}")
    if timestamps_s.shape != (len(world_from_cam),):
        raise EvaluationError(
            f"{name}: {timestamps_s.size} timestamps for {len(world_from_cam)} poses; they must match"
        )
    if not (np.all(np.isfinite(world_from_cam)) and np.all(np.isfinite(timestamps_s))):
        raise EvaluationError(f"{name} poses or timestamps contain NaN or infinite values")


def associate_poses(
    gt_timestamps_s: np.ndarray,
    gt_world_from_cam: np.ndarray,
    est_timestamps_s: np.ndarray,
    est_world_from_cam: np.ndarray,
    *,
    max_dt_s: float = ATE_MAX_DT_S,
) -> AssociatedPoses:
    """Pairs estimate and ground-truth poses whose timestamps differ by at most ``max_dt_s``.

    Raises:
        EvaluationError: bad shapes, NaN, or no pair within ``max_dt_s`` (the message gives both
            time ranges, which shows a clock offset at a glance).
    """
    gt_ts = np.asarray(gt_timestamps_s, dtype=np.float64)
    est_ts = np.asarray(est_timestamps_s, dtype=np.float64)
    gt_poses = np.asarray(gt_world_from_cam, dtype=np.float64)
    est_poses = np.asarray(est_world_from_cam, dtype=np.float64)
    _check_poses("ground-truth", gt_ts, gt_poses)
    _check_poses("estimated", est_ts, est_poses)
    index_est, index_gt = associate_timestamps(est_ts, gt_ts, max_dt_s=max_dt_s)
    if len(index_est) == 0:
        raise EvaluationError(
            f"no estimated pose lies within {max_dt_s:g} s of a ground-truth pose (estimate "
            f"{est_ts.min():.3f}..{est_ts.max():.3f} s, ground truth {gt_ts.min():.3f}..{gt_ts.max():.3f} s)"
        )
    return AssociatedPoses(
        timestamps_s=est_ts[index_est],
        gt_world_from_cam=gt_poses[index_gt],
        est_world_from_cam=est_poses[index_est],
        max_dt_s=float(max_dt_s),
        n_gt=len(gt_ts),
        n_est=len(est_ts),
    )


def absolute_trajectory_error(
    gt_world_from_cam: np.ndarray, est_world_from_cam: np.ndarray, *, with_scale: bool = False
) -> AteResult:
    """ATE of K associated poses: translation error after Umeyama alignment of the positions.

    Args:
        gt_world_from_cam: K×4×4 ground truth.
        est_world_from_cam: K×4×4 estimate, same order (K >= 3).
        with_scale: Sim(3) instead of SE(3) alignment.
    """
    gt = np.asarray(gt_world_from_cam, dtype=np.float64)
    est = np.asarray(est_world_from_cam, dtype=np.float64)
    if gt.shape != est.shape:
        raise EvaluationError(f"ATE needs poses of equal shape, got {gt.shape} and {est.shape}")
    alignment = umeyama_alignment(est[:, :3, 3], gt[:, :3, 3], with_scale=with_scale)
    aligned = alignment.transform_poses(est)
    errors_m = np.linalg.norm(aligned[:, :3, 3] - gt[:, :3, 3], axis=1)
    return AteResult(
        stats=ErrorStats.of(errors_m),
        errors_m=errors_m,
        alignment=alignment,
        aligned_est_world_from_cam=aligned,
        with_scale=with_scale,
    )


def keyframe_ate(
    associated: AssociatedPoses,
    keyframe_timestamps_s: np.ndarray,
    *,
    with_scale: bool = False,
    tolerance_s: float = 1e-4,
) -> AteResult:
    """ATE of the keyframes alone: the associated poses whose timestamp is a keyframe's, aligned
    among themselves (the keyframe trajectory as its own estimate).

    Args:
        associated: all associated poses of the run.
        keyframe_timestamps_s: timestamps of the keyframes (as written in ``keyframes.txt``).
        tolerance_s: how close a keyframe timestamp must be to an estimate timestamp.

    Raises:
        EvaluationError: fewer than 3 keyframes among the associated poses.
    """
    index_pose, _ = associate_timestamps(
        associated.timestamps_s, np.asarray(keyframe_timestamps_s, dtype=np.float64), max_dt_s=tolerance_s
    )
    if len(index_pose) < 3:
        raise EvaluationError(
            f"keyframe ATE needs at least 3 keyframes with associated ground truth, found {len(index_pose)}"
        )
    return absolute_trajectory_error(
        associated.gt_world_from_cam[index_pose],
        associated.est_world_from_cam[index_pose],
        with_scale=with_scale,
    )


def _rpe_pairs(gt_world_from_cam: np.ndarray, delta: float, delta_unit: str) -> np.ndarray:
    count = len(gt_world_from_cam)
    if delta_unit == "frames":
        step = int(delta)
        if step != delta or step < 1:
            raise EvaluationError(f"RPE delta in frames must be a whole number >= 1, got {delta}")
        first = np.arange(count - step)
        return np.stack([first, first + step], axis=1)
    if not delta > 0:
        raise EvaluationError(f"RPE delta in metres must be > 0, got {delta}")
    steps = np.linalg.norm(np.diff(gt_world_from_cam[:, :3, 3], axis=0), axis=1)
    path_m = np.concatenate([[0.0], np.cumsum(steps)])
    second = np.searchsorted(path_m, path_m + delta, side="left")
    first = np.flatnonzero(second < count)
    return np.stack([first, second[first]], axis=1)


def relative_pose_error(
    gt_world_from_cam: np.ndarray,
    est_world_from_cam: np.ndarray,
    *,
    delta: float = 1,
    delta_unit: str = "frames",
) -> RpeResult:
    """RPE of K associated poses over every pair ``(i, j)`` spaced by ``delta``.

    For ``delta_unit="frames"`` the pairs are ``(i, i + delta)``; for ``"m"``, ``j`` is the first
    pose after ``i`` whose ground-truth path length from ``i`` reaches ``delta`` metres. The error
    of a pair is ``E = (gt_i^-1 gt_j)^-1 (est_i^-1 est_j)``: its translation norm (m) and rotation
    angle (deg). A rigid alignment of the estimate does not change RPE; pass Sim(3)-aligned poses
    to correct the scale.

    Raises:
        EvaluationError: unknown unit, bad delta, or a trajectory too short for one pair.
    """
    if delta_unit not in RPE_DELTA_UNITS:
        raise EvaluationError(f"RPE delta unit must be one of {RPE_DELTA_UNITS}, got {delta_unit!r}")
    gt = np.asarray(gt_world_from_cam, dtype=np.float64)
    est = np.asarray(est_world_from_cam, dtype=np.float64)
    if gt.shape != est.shape:
        raise EvaluationError(f"RPE needs poses of equal shape, got {gt.shape} and {est.shape}")
    pairs = _rpe_pairs(gt, delta, delta_unit)
    if len(pairs) == 0:
        raise EvaluationError(
            f"RPE: the trajectory ({len(gt)} poses) is too short for a delta of {delta:g} {delta_unit}"
        )
    gt_j_from_i = invert(gt[pairs[:, 1]]) @ gt[pairs[:, 0]]
    est_i_from_j = invert(est[pairs[:, 0]]) @ est[pairs[:, 1]]
    # (gt_i^-1 gt_j)^-1 (est_i^-1 est_j) = gt_j^-1 gt_i est_i^-1 est_j
    error = gt_j_from_i @ est_i_from_j
    translation_m = np.linalg.norm(error[:, :3, 3], axis=1)
    rotation_deg = np.degrees(Rotation.from_matrix(error[:, :3, :3]).magnitude())
    return RpeResult(
        translation=ErrorStats.of(translation_m),
        rotation=ErrorStats.of(rotation_deg),
        translation_errors_m=translation_m,
        rotation_errors_deg=rotation_deg,
        pairs=pairs,
        delta=float(delta),
        delta_unit=delta_unit,
    )


@dataclass(frozen=True)
class TrajectoryEvaluation:
    """ATE and RPE of one estimate against its ground truth, with the protocol line;
    ``keyframe_ate`` when keyframe timestamps were given."""

    associated: AssociatedPoses
    ate: AteResult
    rpe: RpeResult
    protocol: str
    keyframe_ate: AteResult | None = None

    def pose_alignment(self) -> Similarity:
        """Rigid ``gt_world_from_est_world`` whose rotation is the mean rotation between the associated
        camera orientations (:func:`mgslam.geometry.pose_alignment`). The ATE's fit of the positions
        leaves the tilt loose on a path at one height; surfaces (floor, ceiling, mesh) are scored after
        this one."""
        return pose_alignment(self.associated.est_world_from_cam, self.associated.gt_world_from_cam)

    def to_dict(self) -> dict:
        """JSON-ready summary (metres, degrees)."""
        alignment = self.ate.alignment
        return {
            "protocol": self.protocol,
            "n_gt": self.associated.n_gt,
            "n_est": self.associated.n_est,
            "n_associated": len(self.associated),
            "max_dt_s": self.associated.max_dt_s,
            "alignment": {
                "type": "Sim3" if self.ate.with_scale else "SE3",
                "scale": alignment.scale,
                "rotation": alignment.rotation.tolist(),
                "translation_m": alignment.translation.tolist(),
            },
            "ate_m": self.ate.stats.as_dict(),
            "keyframe_ate_m": None if self.keyframe_ate is None else self.keyframe_ate.stats.as_dict(),
            "rpe": {
                "delta": self.rpe.delta,
                "delta_unit": self.rpe.delta_unit,
                "translation_m": self.rpe.translation.as_dict(),
                "rotation_deg": self.rpe.rotation.as_dict(),
            },
        }


def evaluate_trajectory(
    gt_timestamps_s: np.ndarray,
    gt_world_from_cam: np.ndarray,
    est_timestamps_s: np.ndarray,
    est_world_from_cam: np.ndarray,
    *,
    with_scale: bool = False,
    max_dt_s: float = ATE_MAX_DT_S,
    rpe_delta: float = 1,
    rpe_delta_unit: str = "frames",
    keyframe_timestamps_s: np.ndarray | None = None,
) -> TrajectoryEvaluation:
    """Associates, aligns, and computes ATE and RPE (on the aligned estimate), and the keyframe
    ATE (:func:`keyframe_ate`) when ``keyframe_timestamps_s`` is given."""
    associated = associate_poses(
        gt_timestamps_s, gt_world_from_cam, est_timestamps_s, est_world_from_cam, max_dt_s=max_dt_s
    )
    ate = absolute_trajectory_error(
        associated.gt_world_from_cam, associated.est_world_from_cam, with_scale=with_scale
    )
    rpe = relative_pose_error(
        associated.gt_world_from_cam,
        ate.aligned_est_world_from_cam,
        delta=rpe_delta,
        delta_unit=rpe_delta_unit,
    )
    keyframes = None
    if keyframe_timestamps_s is not None:
        keyframes = keyframe_ate(associated, keyframe_timestamps_s, with_scale=with_scale)
    protocol = trajectory_protocol_line(with_scale=with_scale, max_dt_s=max_dt_s)
    return TrajectoryEvaluation(
        associated=associated, ate=ate, rpe=rpe, protocol=protocol, keyframe_ate=keyframes
    )


def evaluate_trajectory_files(
    gt_path: str | Path, est_path: str | Path, *, keyframes_path: str | Path | None = None, **options
) -> TrajectoryEvaluation:
    """:func:`evaluate_trajectory` on TUM files; errors name the files.

    Args:
        keyframes_path: optional TUM file of the keyframes (``keyframes.txt`` of a run); only its
            timestamps are used, to select the keyframes among the estimated poses.

    Raises:
        DatasetError: a file is missing or malformed (from :func:`read_tum_trajectory`).
        EvaluationError: the trajectories cannot be compared (no association, too few poses).
    """
    gt_ts, gt_poses = read_tum_trajectory(gt_path)
    est_ts, est_poses = read_tum_trajectory(est_path)
    keyframe_ts = None if keyframes_path is None else read_tum_trajectory(keyframes_path)[0]
    try:
        return evaluate_trajectory(
            gt_ts, gt_poses, est_ts, est_poses, keyframe_timestamps_s=keyframe_ts, **options
        )
    except EvaluationError as exc:
        raise EvaluationError(f"{est_path} against {gt_path}: {exc}") from exc


def format_trajectory_table(evaluation: TrajectoryEvaluation) -> str:
    """Text table of ATE and RPE statistics (cm, deg), association, alignment and protocol."""
    assoc, ate, rpe = evaluation.associated, evaluation.ate, evaluation.rpe
    alignment = f"Sim(3), scale {ate.alignment.scale:.6f}" if ate.with_scale else "SE(3)"
    unit = "frame" if rpe.delta_unit == "frames" and rpe.delta == 1 else rpe.delta_unit
    delta = f"delta {rpe.delta:g} {unit}"
    header = f"{'':32s}{'rmse':>10s}{'mean':>10s}{'median':>10s}{'std':>10s}{'min':>10s}{'max':>10s}{'n':>7s}"

    def row(label: str, stats: ErrorStats, factor: float) -> str:
        values = (stats.rmse, stats.mean, stats.median, stats.std, stats.min, stats.max)
        return f"{label:32s}" + "".join(f"{v * factor:10.4f}" for v in values) + f"{stats.count:7d}"

    lines = [
        f"associated poses  {len(assoc)} of {assoc.n_est} estimated, {assoc.n_gt} ground truth "
        f"(max dt {assoc.max_dt_s:g} s)",
        f"alignment         {alignment}",
        header,
        row("ATE [cm]", ate.stats, 100.0),
    ]
    if evaluation.keyframe_ate is not None:
        lines.append(row("ATE keyframes [cm]", evaluation.keyframe_ate.stats, 100.0))
    lines += [
        row(f"RPE trans [cm] ({delta})", rpe.translation, 100.0),
        row(f"RPE rot [deg] ({delta})", rpe.rotation, 1.0),
        evaluation.protocol,
    ]
    return "\n".join(lines)
