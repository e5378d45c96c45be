"""Structure completion on the synthetic ``partial`` room (and the Manhattan axes of icl_office_kt0).

Reuses (or makes, with ``mgslam run``) a run of the cached ``partial`` preset (640x480, 300 frames,
depth noise), then completes copies of its run folder in this process: the default (patch
colours, semantic labels), the same with the labels removed (geometry path), the knn and
PointNet++ colour models, and the axes refined from the planes (``refine_axes``); each
completed map is scored against the scene's ground truth (:mod:`mgslam.eval.structure_completion`).
The stage time is reported without the colour model, and each colour model's time apart, as a
ratio to the knn baseline run in the same process.
icl_office_kt0: a tracking-only run gives the 3D lines; the axes are compared with its world
frame (aligned with the room) after the trajectory alignment (the structure evaluation's, from the
camera orientations; the ATE's position-only one beside it).

    .venv/bin/python benchmarks/structure.py [--run DIR --data DIR] [--no-icl]
        [--preset P --seed S --frames N --size W H]   (another room, synthesised and run on first use)
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import CACHE, cached_synthetic, write_results
from mgslam.cli import main as mgslam_main
from mgslam.config.structure import StructureConfig
from mgslam.datasets import open_sequence
from mgslam.eval.run_evaluation import est_from_gt_alignment, evaluate_run_trajectory, read_run
from mgslam.eval.structure_completion import (
    axis_error_deg,
    est_from_gt_pose_alignment,
    evaluate_structure,
    rotation_angle_deg,
)
from mgslam.io.line_landmarks import read_line_landmarks
from mgslam.io.ply_gaussians import GaussianArrays
from mgslam.io.run_dir import RunDirectory
from mgslam.pipeline.structure_stage import complete_run
from mgslam.structure import StructureError
from mgslam.structure.calibration import calibrate

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "structure.json"
DATA = Path(os.environ.get("MGSLAM_SHARED_DATA", REPO.parent / "shared" / "data"))
RUN_FILES = ("map.ply", "lines.txt", "trajectory.txt", "keyframes.txt", "config.yaml")


def ensure_run(data: Path, out: Path, *extra: str) -> Path:
    if not (out / "lines.txt").is_file() or ("--no-map" not in extra and not (out / "map.ply").is_file()):
        rc = mgslam_main(["run", str(data), "--out", str(out), "--no-progress", "--no-eval", *extra])
        if rc != 0:
            raise SystemExit(f"mgslam run {data} failed with exit code {rc}")
    return out


def complete_copy(run: Path, work: Path, name: str, config: StructureConfig, use_labels: bool):
    folder = work / name
    folder.mkdir()
    for file in RUN_FILES:
        if (run / file).is_file():
            shutil.copy2(run / file, folder / file)
    start = time.perf_counter()
    result = complete_run(RunDirectory(folder), config, use_labels=use_labels)
    wall_s = time.perf_counter() - start
    colour_s = sum(v for k, v in result.timings_s.items() if k.startswith("colour_"))
    return folder, result, wall_s, colour_s


def icl_axes() -> dict | None:
    data = DATA / "icl_office_kt0"
    if not data.is_dir():
        return None
    run = ensure_run(data, CACHE / "runs" / "icl_office_kt0_tracking", "--no-map")
    sequence = open_sequence(data)
    trajectory, note = evaluate_run_trajectory(read_run(run), sequence)
    if trajectory is None:
        raise SystemExit(note)
    lines = read_line_landmarks(run / "lines.txt")
    _, poses = read_run(run).timestamps_s, read_run(run).world_from_cam
    empty = GaussianArrays(
        np.zeros((0, 3), np.float32),
        np.zeros((0, 3), np.float32),
        np.zeros((0, 4), np.float32),
        np.zeros(0, np.float32),
        np.zeros((0, 3), np.float32),
    )
    calib = calibrate(lines, empty, poses, StructureConfig())
    # ICL's world axes are the room's; the figure uses the structure evaluation's alignment (camera
    # orientations), the ATE's (positions only) is kept beside it.
    R_true = est_from_gt_pose_alignment(trajectory)[:3, :3]
    R_ate = est_from_gt_alignment(trajectory)[:3, :3]
    return {
        "axis_error_deg": axis_error_deg(calib.R_world_from_manhattan, R_true),
        "axis_error_ate_alignment_deg": axis_error_deg(calib.R_world_from_manhattan, R_ate),
        "ate_alignment_angle_deg": rotation_angle_deg(R_true, R_ate),
        "n_lines": len(lines),
        "n_votes": calib.n_votes,
        "n_inliers": calib.n_inliers,
    }


def _pct(value: float) -> str:
    return f"{100 * value:.1f} %"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, help="an existing run of the partial preset")
    parser.add_argument(
        "--data", type=Path, help="the data set of --run (default: the cached partial preset)"
    )
    parser.add_argument("--out", type=Path, default=RESULTS, help="results JSON")
    parser.add_argument("--no-icl", action="store_true")
    parser.add_argument(
        "--preset", default="partial", help="synthetic preset completed (default partial; e.g. room)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the synthesised room")
    parser.add_argument(
        "--frames", type=int, default=0, help="frames synthesised (default: the preset's 300)"
    )
    parser.add_argument(
        "--size", type=int, nargs=2, default=(640, 480), metavar=("W", "H"), help="image size"
    )
    args = parser.parse_args()
    data = args.data or cached_synthetic(args.preset, args.frames, *args.size, seed=args.seed)
    default_data = (args.preset, args.seed, args.frames, tuple(args.size)) == ("partial", 0, 0, (640, 480))
    run = args.run or ensure_run(data, CACHE / "runs" / ("partial" if default_data else data.name))
    sequence = open_sequence(data)
    load_before = os.getloadavg()
    base = StructureConfig()
    variants = {
        "patch (default)": (base, True),
        "geometry path": (base, False),
        "knn": (dataclasses.replace(base, colour_method="knn"), True),
        "pointnet": (dataclasses.replace(base, colour_method="pointnet"), True),
        "refine_axes": (dataclasses.replace(base, refine_axes=True), True),
    }
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, (config, labels)) in enumerate(variants.items()):
            try:
                folder, result, wall_s, colour_s = complete_copy(run, Path(tmp), f"v{i}", config, labels)
            except StructureError as exc:
                print(f"{name}: {exc}")
                rows[name] = {"failed": str(exc)}
                continue
            figures = evaluate_structure(folder, sequence)
            rows[name] = {
                "figures": figures.to_dict(),
                "wall_s": wall_s,
                "colour_s": colour_s,
                "stage_s": wall_s - colour_s,
                "n_added": result.n_added,
                "timings_s": result.timings_s,
                "axes_source": result.calibration.axes_source,
                "colour_stats": [s.colour_stats for s in result.surfaces],
            }
    icl = None if args.no_icl else icl_axes()
    knn_s = rows["knn"]["colour_s"]
    print(f"load average before: {load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}")
    print(
        f"{'variant':18s} {'floor':>14s} {'floor visited':>14s} {'ceiling':>14s} {'precision':>14s} "
        f"{'added':>7s} {'outside':>7s} {'top-down dB':>13s} {'stage s':>8s} {'colour s':>9s} {'/knn':>6s}"
    )
    for name, row in rows.items():
        if "failed" in row:
            print(f"{name:18s} failed: {row['failed']}")
            continue
        f = row["figures"]
        b, a = f["before"], f["after"]
        print(
            f"{name:18s} {_pct(b['floor_completion']):>6s}->{_pct(a['floor_completion']):>7s} "
            f"{_pct(b['floor_completion_visited']):>6s}->{_pct(a['floor_completion_visited']):>7s} "
            f"{_pct(b['ceiling_completion']):>6s}->{_pct(a['ceiling_completion']):>7s} "
            f"{_pct(b['precision']):>6s}->{_pct(a['precision']):>7s} {row['n_added']:7d} "
            f"{f['n_added_outside_room']:7d} {f['topdown_psnr_before_db'] or float('nan'):5.2f}->"
            f"{f['topdown_psnr_after_db'] or float('nan'):5.2f} {row['stage_s']:8.1f} {row['colour_s']:9.1f} "
            f"{row['colour_s'] / knn_s if knn_s > 0 else float('nan'):6.1f}"
        )
    default = rows["patch (default)"]["figures"]
    geometry = rows["geometry path"].get("figures")
    d_b, d_a = default["before"], default["after"]
    targets = [
        ("floor completion >= 98 %", _pct(d_a["floor_completion"]), d_a["floor_completion"] >= 0.98),
        ("  (rooms visited)", _pct(d_a["floor_completion_visited"]), d_a["floor_completion_visited"] >= 0.98),
        ("ceiling completion >= 95 %", _pct(d_a["ceiling_completion"]), d_a["ceiling_completion"] >= 0.95),
        (
            "  (rooms visited)",
            _pct(d_a["ceiling_completion_visited"]),
            d_a["ceiling_completion_visited"] >= 0.95,
        ),
        (
            "precision drop <= 1 point",
            f"{100 * (d_b['precision'] - d_a['precision']):.2f} points",
            d_b["precision"] - d_a["precision"] <= 0.01,
        ),
        (
            "no added Gaussian outside the room",
            str(default["n_added_outside_room"]),
            default["n_added_outside_room"] == 0,
        ),
        (
            "axes within 1 deg (synthetic)",
            f"{default['axis_error_deg']:.3f} deg",
            default["axis_error_deg"] <= 1,
        ),
    ]
    if icl is not None:
        targets.append(
            (
                "axes within 2 deg (icl_office_kt0)",
                f"{icl['axis_error_deg']:.3f} deg",
                icl["axis_error_deg"] <= 2,
            )
        )
    if default["topdown_psnr_before_db"] is not None:
        gain = default["topdown_psnr_after_db"] - default["topdown_psnr_before_db"]
        targets.append(("top-down PSNR +6 dB", f"{gain:+.2f} dB", gain >= 6))
    for key in ("floor_completion", "ceiling_completion"):
        gap = abs(geometry["after"][key] - d_a[key]) if geometry else float("nan")
        targets.append((f"geometry path {key} within 2 points", f"{100 * gap:.2f} points", gap <= 0.02))
    stage_s = rows["patch (default)"]["stage_s"]
    targets.append(
        (
            "stage <= 60 s (colour apart)",
            f"{stage_s:.1f} s + colour {rows['patch (default)']['colour_s']:.1f} s",
            stage_s <= 60,
        )
    )
    print()
    for label, value, ok in targets:
        print(f"{label:40s} {value:>28s}  {'met' if ok else 'NOT MET'}")
    command = "benchmarks/structure.py" + (f" --run {args.run} --data {args.data}" if args.run else "")
    command += (
        ""
        if default_data
        else f" --preset {args.preset} --seed {args.seed} --frames {args.frames}"
        f" --size {args.size[0]} {args.size[1]}"
    )
    write_results(
        args.out,
        command,
        load_before,
        {
            "data": str(data),
            "run": str(run),
            "variants": rows,
            "icl_office_kt0": icl,
            "targets": [{"target": t, "value": v, "met": bool(ok)} for t, v, ok in targets],
        },
    )


if __name__ == "__main__":
    main()
