"""The report.html section of structure completion: figures and top-down pictures before/after."""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

import numpy as np
from PIL import Image

from mgslam.io.ply_gaussians import read_gaussian_ply
from mgslam.io.run_dir import RunDirectory
from mgslam.io.structure_file import read_structure
from mgslam.structure.topdown import orthographic_view

BAND_M = 0.3  # the pictures show this much above the floor / below the ceiling


def _png(image: np.ndarray, alt: str) -> str:
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG")
    data = base64.b64encode(buffer.getvalue()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def structure_section(run_dir: str | Path, evaluation: dict | None = None) -> str:
    """HTML of the section, or "" when the run has no ``structure.json`` / ``map_completed.ply``.

    ``evaluation``: :meth:`StructureEvaluation.to_dict` when ground truth was available.
    """
    files = RunDirectory(run_dir)
    if not files.structure_json.is_file() or not files.map_completed_ply.is_file():
        return ""
    structure = read_structure(files.structure_json)
    before, after = read_gaussian_ply(files.map_ply), read_gaussian_ply(files.map_completed_ply)
    lo, hi = structure.boundary_min_m, structure.boundary_max_m
    R = structure.R_world_from_manhattan
    pictures = []
    for label, down, box_lo, box_hi in (
        ("floor from above", True, [lo[0], lo[1], lo[2] - BAND_M], [hi[0], hi[1], lo[2] + BAND_M]),
        ("ceiling from below", False, [lo[0], lo[1], hi[2] - BAND_M], [hi[0], hi[1], hi[2] + BAND_M]),
    ):
        row = [
            _png(orthographic_view(m, R, box_lo, box_hi, looking_down=down), f"{label}, {when}")
            for m, when in ((before, "before"), (after, "after"))
        ]
        pictures.append(f"<p>{html.escape(label)}: before | after completion</p>" + " ".join(row))
    counts = structure.counts
    rows = [f"<tr><td>{html.escape(k)}</td><td>{v}</td></tr>" for k, v in sorted(counts.items())]
    rows += [
        f"<tr><td>{p.kind} (axis {p.axis}, {p.source})</td><td>{p.offset_m:.3f} m</td></tr>"
        for p in structure.planes
    ]
    if evaluation:
        for when in ("before", "after"):
            for key, value in evaluation[when].items():
                rows.append(f"<tr><td>{when}: {html.escape(key)}</td><td>{value:.4g}</td></tr>")
        for key in (
            "axis_error_deg",
            "n_added_outside_room",
            "topdown_psnr_before_db",
            "topdown_psnr_after_db",
        ):
            if evaluation.get(key) is not None:
                rows.append(f"<tr><td>{key}</td><td>{evaluation[key]:.4g}</td></tr>")
    return "\n".join(
        [
            "<h2>Structure completion</h2>",
            f"<p>Manhattan axes from {html.escape(structure.axes_source)}; "
            f"{counts.get('added', 0)} Gaussians added.</p>",
            "<table>" + "".join(rows) + "</table>",
            *pictures,
        ]
    )
