"""``report.html`` of a run: one self-contained page (inline CSS, PNGs embedded as base64).

Sections: a warning when the run is partial (interrupted before its final outputs); the headline
table (ATE, PSNR per group of views, tracking FPS, map size); the pictures (the viewer's screenshot
``viewer.png`` when ``mgslam view --screenshot`` wrote one, the trajectory against the ground truth
— top view and ATE over time, :mod:`mgslam.eval.plots` —, a grid of views (captured | rendered |
rendered depth | colour error) for the worst, median and best sampled views and a held-out view,
PSNR per keyframe); the pinned evaluation protocol; the trajectory and rendering tables with their
notes; one section per further part of the evaluation
(:attr:`mgslam.eval.run_results.RunEvaluation.sections`), written by its function in
:data:`SECTION_REPORTS` (a section without one is shown as its JSON); last the run itself: dataset,
timings per stage and the figures of ``metrics.json`` grouped by stage with units
(:mod:`mgslam.eval.report_figures`).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import tempfile
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mgslam.datasets.base import Sequence
from mgslam.errors import EvaluationError
from mgslam.eval.image import LPIPS_NOT_AVAILABLE
from mgslam.eval.mesh_pictures import shaded_view
from mgslam.eval.mesh_quality import run_mesh_files
from mgslam.eval.plots import plot_trajectory_evaluation
from mgslam.eval.report_figures import is_timing_table, stage_tables
from mgslam.eval.run_evaluation import (
    RenderedView,
    RunFiles,
    ViewSpec,
    evaluate_run_trajectory,
    heldout_sequence,
    read_run,
    render_view,
    select_views,
)
from mgslam.eval.run_results import VIEW_GROUPS, RunEvaluation, ViewRecord, group_records
from mgslam.eval.structure_report import structure_section
from mgslam.eval.trajectory import ErrorStats, TrajectoryEvaluation
from mgslam.io.run_dir import RunDirectory
from mgslam.utils.atomic import atomic_write_text

#: Colour error shown in the view grid: mean absolute RGB difference, this value drawn as white.
ERROR_DISPLAY_MAX = 0.25
#: ``{section key: function(section) -> HTML}`` of the evaluation's further sections.
#: Report functions of further sections by key: ``(section, run: RunFiles, sequence) -> html``.
SECTION_REPORTS: dict[str, Callable[[object, RunFiles, Sequence], str]] = {}

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto; max-width: 1200px;
       padding: 0 1em; color: #1d2430; background: #fbfbfd; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.25em; margin-top: 1.8em; border-bottom: 1px solid #d5d9e0; padding-bottom: 0.2em; }
p.meta { color: #5b6575; margin-top: 0; }
table { border-collapse: collapse; margin: 0.6em 0 1em; font-size: 0.92em; }
th, td { border: 1px solid #d5d9e0; padding: 0.3em 0.7em; text-align: right; }
th { background: #eef1f6; }
td.label, th.label { text-align: left; }
pre { background: #f1f3f7; padding: 0.8em 1em; border-radius: 4px; font-size: 0.88em; white-space: pre-wrap; }
img { max-width: 100%; border: 1px solid #d5d9e0; background: white; }
.note { color: #8a5a00; }
.partial { color: #8a1c00; background: #fff0e6; border: 1px solid #e0a080; padding: 0.6em 1em; }
"""


def _png_bytes(fig: Figure) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    return buffer.getvalue()


def _img(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(alt)}">'


def _fmt(value, digits: int = 3) -> str:
    """A table cell: ``-`` for None, strings as they are, floats with ``digits`` decimals."""
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    if isinstance(value, int) or not math.isfinite(value):  # bool is an int
        return str(value)
    return f"{value:.{digits}f}"


def _table(header: list[str], rows: list[list[str]]) -> str:
    """An HTML table; the first column is a left-aligned label; cells are escaped here."""
    head = "".join(
        f'<th class="{"label" if i == 0 else ""}">{html.escape(h)}</th>' for i, h in enumerate(header)
    )
    body = "".join(
        "<tr>"
        + "".join(f'<td class="{"label" if i == 0 else ""}">{html.escape(c)}</td>' for i, c in enumerate(row))
        + "</tr>"
        for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


# ------------------------------------------------------------------------------------------ figures
def trajectory_png(trajectory: TrajectoryEvaluation, title: str) -> bytes:
    """The top view and ATE-over-time figure of :func:`mgslam.eval.plots.plot_trajectory_evaluation`."""
    with tempfile.TemporaryDirectory() as folder:
        path = plot_trajectory_evaluation(trajectory, Path(folder) / "trajectory.png", title=title)
        return path.read_bytes()


def _psnr_values(records: list[ViewRecord]) -> tuple[np.ndarray, np.ndarray]:
    index = np.array([r.frame_index for r in records], dtype=float)
    psnr = np.array([r.psnr_db for r in records])
    return index, np.where(np.isfinite(psnr), psnr, np.nan)


def psnr_png(evaluation: RunEvaluation, dpi: int = 100) -> bytes:
    """PSNR of every keyframe over the frame index, the sampled non-keyframes beside it, and the
    held-out mean as a line."""
    groups = group_records(evaluation.rendering.views)
    fig = Figure(figsize=(11, 3.8), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    index, psnr = _psnr_values(groups["keyframes"])
    ax.plot(index, psnr, "o-", color="tab:blue", ms=4, lw=1.2, label=f"keyframes ({len(index)})")
    others = groups["non_keyframes"]
    if others:
        other_index, other_psnr = _psnr_values(others)
        ax.plot(
            other_index, other_psnr, "s", color="tab:orange", ms=4, label=f"non-keyframes ({len(others)})"
        )
    heldout = evaluation.rendering.groups["heldout_views"]
    if heldout.n:
        ax.axhline(
            heldout.psnr_db,
            color="tab:green",
            ls="--",
            lw=1,
            label=f"held-out mean ({heldout.n} views)",
        )
    exact = sum(not math.isfinite(r.psnr_db) for r in evaluation.rendering.views)
    title = "PSNR per keyframe"
    if exact:
        title += f" ({exact} exact renders, PSNR inf, not drawn)"
    ax.set_title(title)
    ax.set_xlabel("frame index")
    ax.set_ylabel("PSNR [dB]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return _png_bytes(fig)


def view_grid_png(views: list[tuple[str, RenderedView]], dpi: int = 90) -> bytes:
    """One row per view: captured | rendered | rendered depth | mean absolute colour error."""
    fig = Figure(figsize=(13, 2.55 * len(views) + 0.3), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.asarray(fig.subplots(len(views), 4, squeeze=False))
    for row, (label, view) in zip(axes, views, strict=True):
        captured = view.frame.rgb.astype(np.float64) / 255.0
        depth = view.frame.depth[view.frame.depth > 0]
        lo, hi = np.percentile(depth, [1, 99]) if depth.size else (0.0, float(view.depth_m.max()) or 1.0)
        error = np.abs(view.rgb - captured).mean(axis=-1)
        panels = [
            (captured, {}, "captured"),
            (view.rgb, {}, "rendered"),
            (
                view.depth_m,
                {"cmap": "turbo", "vmin": lo, "vmax": max(hi, lo + 1e-6)},
                f"rendered depth ({lo:.2f}–{hi:.2f} m)",
            ),
            (
                error,
                {"cmap": "inferno", "vmin": 0.0, "vmax": ERROR_DISPLAY_MAX},
                f"|rendered − captured| (0–{ERROR_DISPLAY_MAX})",
            ),
        ]
        for ax, (image, style, title) in zip(row, panels, strict=True):
            ax.imshow(np.clip(image, 0, 1) if image.ndim == 3 else image, interpolation="nearest", **style)
            ax.set_title(title, fontsize="small")
            ax.set_xticks([])
            ax.set_yticks([])
        row[0].set_ylabel(label.replace(", ", "\n", 1), fontsize="small")
    return _png_bytes(fig)


# ------------------------------------------------------------------------------------------- views
def choose_views(records: list[ViewRecord]) -> list[tuple[str, ViewRecord]]:
    """``(label, record)`` of the worst, median and best sampled views by PSNR, then the median
    held-out view (labels give the PSNR)."""

    def label(name: str, record: ViewRecord) -> str:
        psnr = f"PSNR {_fmt(record.psnr_db, 2)} dB"
        if record.kind == "heldout":
            return f"{name}: view {record.frame_index}, {psnr}"
        return f"{name}: frame {record.frame_index} ({record.kind.replace('_', '-')}), {psnr}"

    sampled = sorted((r for r in records if r.sampled), key=lambda r: r.psnr_db)
    chosen: list[tuple[str, ViewRecord]] = []
    for name, position in (("worst", 0), ("median", len(sampled) // 2), ("best", len(sampled) - 1)):
        if sampled and all(sampled[position] is not r for _, r in chosen):
            chosen.append((label(name, sampled[position]), sampled[position]))
    heldout = sorted((r for r in records if r.kind == "heldout"), key=lambda r: r.psnr_db)
    if heldout:
        chosen.append((label("held-out", heldout[len(heldout) // 2]), heldout[len(heldout) // 2]))
    return chosen


def _render_chosen(
    run: RunFiles,
    sequence: Sequence,
    chosen: list[tuple[str, ViewRecord]],
    every: int,
    scale: float,
    backend: str,
) -> list[tuple[str, RenderedView]]:
    specs: dict[tuple[str, int], ViewSpec] = {
        (v.kind, v.frame_index): v for v in select_views(run, sequence.timestamps, every)
    }
    heldout = heldout_sequence(sequence)
    for _, record in chosen:
        if record.kind == "heldout":  # rendered at its localised pose, as it was scored
            specs[("heldout", record.frame_index)] = ViewSpec(
                record.frame_index, record.timestamp_s, "heldout", False, record.world_from_cam
            )
    out = []
    for label, record in chosen:
        spec = specs.get((record.kind, record.frame_index))
        if spec is None:
            continue
        source = heldout if spec.kind == "heldout" else sequence
        frame = source[spec.frame_index]
        out.append(
            (label, render_view(run, source.camera, spec, frame, backend=backend, resolution_scale=scale))
        )
    return out


# ----------------------------------------------------------------------------------------- sections
def _headline_section(
    evaluation: RunEvaluation, trajectory: TrajectoryEvaluation | None, metrics: dict
) -> str:
    """The few figures a reader looks for first: ATE, PSNR per group of views, speed, map size."""
    rows = []
    if trajectory is not None:
        rows.append(["ATE RMSE, all frames", _fmt(trajectory.ate.stats.rmse * 100, 3), "cm"])
        if trajectory.keyframe_ate is not None:
            rows.append(["ATE RMSE, keyframes", _fmt(trajectory.keyframe_ate.stats.rmse * 100, 3), "cm"])
    else:
        rows.append(["ATE", "-", evaluation.trajectory_note or "no ground truth"])
    if evaluation.rendering is not None:
        for key, label in VIEW_GROUPS.items():
            group = evaluation.rendering.groups[key]
            if group.n:
                rows.append([f"PSNR, {label} ({group.n})", _fmt(group.psnr_db, 2), "dB"])
    run_metrics = _section(metrics, "run")
    if "tracking_fps" in run_metrics:
        rows.append(["tracking speed", _fmt(run_metrics["tracking_fps"], 1), "FPS"])
    if "wall_s" in run_metrics:
        rows.append(["run time (tracking to outputs)", _fmt(run_metrics["wall_s"], 1), "s"])
    run = evaluation.run
    rows.append(["Gaussians in map.ply", str(run.n_gaussians), ""])
    rows.append(["map.ply size", "-" if run.map_ply_mb is None else _fmt(run.map_ply_mb, 2), "MB"])
    added = _section(metrics, "structure").get("n_added")
    if added is not None:
        rows.append(["Gaussians added by structure completion", str(added), ""])
    return "<h2>Headline</h2>\n" + _table(["", "value", "unit"], rows)


def _section(metrics: dict, key: str) -> dict:
    value = metrics.get(key)
    return value if isinstance(value, dict) else {}


def _pictures_section(
    evaluation: RunEvaluation,
    trajectory: TrajectoryEvaluation | None,
    views: list[tuple[str, RenderedView]],
    viewer_png: Path,
) -> str:
    """The viewer's screenshot, the trajectory figure, rendered next to captured, PSNR per keyframe."""
    parts = ["<h2>Pictures</h2>"]
    if viewer_png.is_file():
        parts += [
            "<h3>The run in mgslam view</h3>",
            f"<p>{html.escape(viewer_png.name)}: the Gaussian map, the trajectory and the keyframes as "
            "<code>mgslam view --screenshot</code> drew them (headless chromium).</p>",
            _img(viewer_png.read_bytes(), "the run in mgslam view"),
        ]
    if trajectory is not None:
        parts += [
            "<h3>Trajectory against ground truth</h3>",
            _img(trajectory_png(trajectory, evaluation.dataset.name), "trajectory and ATE"),
        ]
    if views:
        rows = "; ".join(label for label, _ in views)
        parts += [
            "<h3>Rendered next to captured</h3>",
            f"<p>Rows: {html.escape(rows)}.</p>",
            _img(view_grid_png(views), "captured, rendered, depth and error"),
        ]
    if evaluation.rendering is not None:
        parts += ["<h3>PSNR per keyframe</h3>", _img(psnr_png(evaluation), "PSNR per keyframe")]
    return "\n".join(parts) if len(parts) > 1 else ""


def _run_section(evaluation: RunEvaluation, metrics: dict) -> str:
    dataset, run = evaluation.dataset, evaluation.run
    camera = dataset.camera
    rows = [
        ["dataset", f"{dataset.name} ({dataset.format}) — {dataset.path}"],
        ["frames in the dataset", str(dataset.n_frames)],
        ["held-out views", str(dataset.n_heldout)],
        ["camera", f"{camera['width']}x{camera['height']}, fx {camera['fx']:.1f}, fy {camera['fy']:.1f}"],
        ["run state", "PARTIAL (interrupted)" if run.partial else run.completeness],
        ["poses in trajectory.txt", str(run.n_poses)],
        ["keyframes", str(run.n_keyframes)],
        ["Gaussians in map.ply", str(run.n_gaussians)],
        ["map.ply size", "no map.ply" if run.map_ply_mb is None else f"{run.map_ply_mb:.2f} MB"],
        ["evaluation time", f"{evaluation.elapsed_s:.1f} s"],
    ]
    parts = ["<h2>The run</h2>", _table(["", "value"], rows)]
    timings = _timing_rows(metrics)
    if timings:
        parts += [
            "<h3>Timings per stage</h3>",
            _table(["stage", "count", "mean [ms]", "median [ms]", "p95 [ms]", "total [s]"], timings),
        ]
    for title, figures in stage_tables(metrics):
        parts += [f"<h3>{html.escape(title)}</h3>", _table(["figure", "value", "unit"], figures)]
    return "\n".join(parts)


def _timing_rows(metrics: dict, path: tuple[str, ...] = ()) -> list[list[str]]:
    """Rows of every ``{stage: {count, mean_ms, median_ms, p95_ms, total_ms}}`` table in metrics
    (:meth:`mgslam.utils.StageTimer.summary`), at any depth; stages are prefixed by the keys that
    lead to their table (without ``timings``/``timings_ms``)."""
    rows = []
    for key, value in metrics.items():
        if not path and key == "evaluation":
            continue
        if is_timing_table(value):
            prefix = ".".join(k for k in (*path, key) if k not in ("timings", "timings_ms"))
            for stage, t in value.items():
                rows.append(
                    [
                        f"{prefix}: {stage}" if prefix else stage,
                        _fmt(t.get("count")),
                        _fmt(t.get("mean_ms"), 1),
                        _fmt(t.get("median_ms"), 1),
                        _fmt(t.get("p95_ms"), 1),
                        _fmt(t.get("total_ms", math.nan) / 1e3, 2),
                    ]
                )
        elif isinstance(value, dict):
            rows += _timing_rows(value, (*path, key))
    return rows


def _stats_row(label: str, stats: ErrorStats, factor: float) -> list[str]:
    values = (stats.rmse, stats.mean, stats.median, stats.std, stats.max)
    return [label, *(_fmt(v * factor, 3) for v in values), str(stats.count)]


def _trajectory_section(evaluation: RunEvaluation, trajectory: TrajectoryEvaluation | None) -> str:
    parts = ["<h2>Trajectory against ground truth</h2>"]
    if trajectory is None:
        parts.append(f'<p class="note">{html.escape(evaluation.trajectory_note)}</p>')
        return "\n".join(parts)
    assoc = trajectory.associated
    rows = [_stats_row("ATE, all frames [cm]", trajectory.ate.stats, 100.0)]
    if trajectory.keyframe_ate is not None:
        rows.append(_stats_row("ATE, keyframes [cm]", trajectory.keyframe_ate.stats, 100.0))
    rows += [
        _stats_row("RPE translation, 1 frame [cm]", trajectory.rpe.translation, 100.0),
        _stats_row("RPE rotation, 1 frame [deg]", trajectory.rpe.rotation, 1.0),
    ]
    parts += [
        f"<p>{len(assoc)} of {assoc.n_est} estimated poses associated with {assoc.n_gt} ground-truth poses "
        f"(within {assoc.max_dt_s:g} s). {html.escape(trajectory.protocol)}</p>",
        _table(["", "rmse", "mean", "median", "std", "max", "n"], rows),
    ]
    if evaluation.trajectory_note:
        parts.append(f'<p class="note">{html.escape(evaluation.trajectory_note)}</p>')
    return "\n".join(parts)


def _rendering_section(evaluation: RunEvaluation) -> str:
    rendering = evaluation.rendering
    if rendering is None:
        return f'<h2>Rendering</h2>\n<p class="note">{html.escape(evaluation.rendering_note)}</p>'
    rows = []
    with_truth = bool(rendering.true_depth)
    groups = rendering.groups
    localised = groups["heldout_views"]
    for key, label in VIEW_GROUPS.items():
        group = groups[key]
        if not group.n:
            rows.append([label, "0", "-", "-", "-", "-"] + (["-"] if with_truth else []))
            continue
        rows.append(
            [
                label,
                str(group.n),
                _fmt(group.psnr_db, 2),
                _fmt(group.ssim, 4),
                "n/a" if group.lpips == LPIPS_NOT_AVAILABLE else _fmt(group.lpips, 4),
                _fmt(group.depth_l1_cm, 3),
            ]
            + ([_fmt(group.true_depth_l1_cm, 3)] if with_truth else [])
        )
    notes = [
        f"training views: the sampled frames (every {rendering.every}th) that are keyframes; "
        "non-keyframes: the other sampled frames; every keyframe: all keyframes at their final pose; "
        "held-out at GT pose: the held-out views rendered at the ground-truth pose mapped into "
        "the estimate's frame by the ATE alignment; held-out views: the same views after that pose is "
        "localised against the map"
        + (
            f" (mean correction {localised.pose_correction_cm:.2f} cm, "
            f"{localised.pose_correction_deg:.3f} deg)"
            if localised.pose_correction_cm is not None
            else ""
        )
        + ".",
        f"Colour metrics on {rendering.colour_pixels}; depth: {rendering.depth}"
        + (f"; {rendering.true_depth}." if with_truth else "."),
        f"LPIPS: {rendering.lpips}. Render backend: {rendering.backend}; images at "
        f"{rendering.resolution_scale:g}x the captured size.",
    ]
    if rendering.heldout_localization:
        notes.append(rendering.heldout_localization + ".")
    if rendering.heldout_note:
        notes.append(rendering.heldout_note + ".")
    for item in rendering.unreadable_views:
        notes.append(f"left out: {item['kind'].replace('_', '-')} {item['frame_index']}: {item['error']}")
    parts = [
        "<h2>Rendering</h2>",
        f"<p>{html.escape(rendering.protocol)}</p>",
        _table(
            ["views", "n", "PSNR [dB]", "SSIM", "LPIPS", "depth L1 [cm]"]
            + (["true depth L1 [cm]"] if with_truth else []),
            rows,
        ),
        *(f"<p>{html.escape(n)}</p>" for n in notes),
    ]
    return "\n".join(parts)


def _partial_banner(evaluation: RunEvaluation) -> str:
    return f'<p class="partial">{html.escape(evaluation.partial_note)}</p>' if evaluation.partial_note else ""


def _json_section(section, run: RunFiles, sequence: Sequence) -> str:
    """A further section without a report function: its title and JSON."""
    text = json.dumps(section.to_dict(), indent=2, default=str)
    return f"<h2>{html.escape(section.title)}</h2>\n<pre>{html.escape(text)}</pre>"


_MESH_COLUMNS = (
    ("accuracy_cm", "acc. cm"), ("completion_cm", "comp. cm"), ("completion_ratio", "comp. <5 cm"),
    ("fscore_5cm", "F@5 cm"), ("fscore_2cm", "F@2 cm"), ("normal_consistency", "normal cons."),
)


def _mesh_section(section, run: RunFiles, sequence: Sequence) -> str:
    """The meshes of the run: quality table (all observed surface, then the floor) and pictures."""
    from mgslam.io.ply_mesh import read_mesh_ply

    mesh_eval = section.scores

    files = run_mesh_files(run.root)
    if not files:
        return ""
    parts = ["<h2>Mesh</h2>"]
    scores = (mesh_eval or {}).get("meshes", {})
    if scores:
        rows = []
        for name, quality in scores.items():
            surface, floor = quality.get("surface") or {}, quality.get("floor") or {}
            cells = [_fmt(surface.get(key)) for key, _ in _MESH_COLUMNS]
            floor_cells = [_fmt(floor.get("completion_ratio")), _fmt(floor.get("normal_error_deg"))]
            rows.append([name, str(quality["n_triangles"]), *cells, *floor_cells])
        labels = [label for _, label in _MESH_COLUMNS]
        header = ["mesh", "triangles", *labels, "floor comp.", "floor normal deg"]
        parts += [_table(header, rows), f"<p>{html.escape(mesh_eval['protocol'])}</p>"]
    poses = run.keyframe_world_from_cam
    if len(poses):
        camera = sequence.camera.scaled(min(1.0, 320 / sequence.camera.width))
        picks = poses[[len(poses) // 4, (3 * len(poses)) // 4]]
        fig = Figure(figsize=(3.2 * len(picks), 2.6 * len(files)), dpi=90)
        FigureCanvasAgg(fig)
        for row, (name, path) in enumerate(files.items()):
            mesh = read_mesh_ply(path)
            for col, pose in enumerate(picks):
                ax = fig.add_subplot(len(files), len(picks), row * len(picks) + col + 1)
                ax.imshow(shaded_view(mesh, camera, pose))
                ax.set_axis_off()
                ax.set_title(name, fontsize=8)
        fig.tight_layout()
        parts.append(_img(_png_bytes(fig), "mesh pictures at two keyframes"))
    return "\n".join(parts)


SECTION_REPORTS["mesh"] = _mesh_section
SECTION_REPORTS["structure_completion"] = lambda section, run, sequence: structure_section(
    run.root, None if section.figures is None else section.to_dict()
)


def write_report(
    run_dir: str | Path,
    evaluation: RunEvaluation | None,
    sequence: Sequence,
    *,
    backend: str = "auto",
) -> Path:
    """Writes ``report.html`` into the run folder (atomically) and returns its path.

    Args:
        run_dir: the run folder.
        evaluation: the result of :func:`mgslam.eval.run_evaluation.evaluate_run`; ``None`` reads
            it from the run's ``metrics.json`` (further sections are then left out).
        sequence: the dataset the run was evaluated on (ground truth and captured frames).
        backend: render backend for the few views of the grid.

    Raises:
        EvaluationError: ``evaluation`` is None and metrics.json holds no evaluation.
        DatasetError: a run file is missing or malformed.
    """
    files = RunDirectory(run_dir, create=False)
    metrics = files.read_metrics()
    if evaluation is None:
        if "evaluation" not in metrics:
            raise EvaluationError(f"{files.metrics}: no evaluation; run `mgslam eval run` first")
        evaluation = RunEvaluation.from_dict(metrics["evaluation"])
    run = read_run(run_dir)
    trajectory = evaluation.trajectory
    if trajectory is None:
        trajectory, _ = evaluate_run_trajectory(run, sequence)
    rendering = evaluation.rendering
    views = []
    if rendering is not None:
        chosen = choose_views(rendering.views)
        views = _render_chosen(run, sequence, chosen, rendering.every, rendering.resolution_scale, backend)
    generated = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    title = f"mgslam run report — {run.root.name}"
    page = "\n".join(
        [
            "<!DOCTYPE html>",
            '<html lang="en">',
            "<head>",
            '<meta charset="utf-8">',
            f"<title>{html.escape(title)}</title>",
            f"<style>{_CSS}</style>",
            "</head>",
            "<body>",
            f"<h1>{html.escape(title)}</h1>",
            f'<p class="meta">{html.escape(str(run.root))} · generated {generated}</p>',
            _partial_banner(evaluation),
            _headline_section(evaluation, trajectory, metrics),
            _pictures_section(evaluation, trajectory, views, files.viewer_png),
            "<h2>Evaluation protocol</h2>",
            f"<pre>{html.escape(evaluation.protocol)}</pre>",
            _trajectory_section(evaluation, trajectory),
            _rendering_section(evaluation),
            *(
                SECTION_REPORTS.get(section.key, _json_section)(section, run, sequence)
                for section in evaluation.sections
            ),
            _run_section(evaluation, metrics),
            "</body>",
            "</html>",
        ]
    )
    atomic_write_text(files.report, page + "\n")
    return files.report
