"""Trajectory plots (matplotlib, Agg canvas, no pyplot state), written atomically as PNG."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mgslam.eval.trajectory import TrajectoryEvaluation
from mgslam.utils.atomic import atomic_write_bytes


def plane_of_largest_extent(points: np.ndarray) -> np.ndarray:
    """The two principal directions of N×3 points with the largest spread: 2×3 orthonormal rows."""
    centred = points - points.mean(axis=0)
    _, _, Vt = np.linalg.svd(centred, full_matrices=False)
    return Vt[:2]


def plot_trajectory_evaluation(
    evaluation: TrajectoryEvaluation, path: str | Path, *, title: str = "", dpi: int = 110
) -> Path:
    """Saves a two-panel PNG: top view of ground truth and aligned estimate, ATE over time.

    The top view projects both trajectories (in the ground-truth world frame) on the plane
    spanned by the two principal directions of the ground-truth positions.
    """
    path = Path(path)
    gt = evaluation.associated.gt_world_from_cam[:, :3, 3]
    est = evaluation.ate.aligned_est_world_from_cam[:, :3, 3]
    axes = plane_of_largest_extent(gt)
    origin = gt.mean(axis=0)
    gt_2d = (gt - origin) @ axes.T
    est_2d = (est - origin) @ axes.T
    time_s = evaluation.associated.timestamps_s - evaluation.associated.timestamps_s[0]
    errors_cm = evaluation.ate.errors_m * 100.0
    stats = evaluation.ate.stats

    fig = Figure(figsize=(12, 5.2), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    top, over_time = fig.subplots(1, 2, width_ratios=[1, 1.25])
    top.plot(gt_2d[:, 0], gt_2d[:, 1], color="0.15", lw=1.6, label="ground truth", zorder=3)
    alignment = "Sim(3)" if evaluation.ate.with_scale else "SE(3)"
    top.plot(est_2d[:, 0], est_2d[:, 1], color="tab:orange", lw=1.2, label=f"estimate ({alignment}-aligned)")
    top.plot(*gt_2d[0], "o", color="tab:green", ms=6, label="start")
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("principal axis 1 [m]")
    top.set_ylabel("principal axis 2 [m]")
    top.set_title("top view (plane of largest extent)")
    top.grid(True, alpha=0.3)
    top.legend(loc="best", fontsize="small")

    over_time.plot(time_s, errors_cm, color="tab:red", lw=1.0, label="translation error")
    over_time.axhline(
        stats.rmse * 100, color="tab:blue", ls="--", lw=1, label=f"RMSE {stats.rmse * 100:.2f} cm"
    )
    over_time.axhline(
        stats.median * 100, color="tab:gray", ls=":", lw=1, label=f"median {stats.median * 100:.2f} cm"
    )
    over_time.set_xlabel("time since first pose [s]")
    over_time.set_ylabel("ATE [cm]")
    over_time.set_ylim(bottom=0)
    over_time.set_title(f"ATE over time ({len(errors_cm)} poses)")
    over_time.grid(True, alpha=0.3)
    over_time.legend(loc="upper left", fontsize="small")
    if title:
        fig.suptitle(title)

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    atomic_write_bytes(path, buffer.getvalue())
    return path
