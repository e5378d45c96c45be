"""End to end: ``mgslam run`` (tracking, mapping, refinement, evaluation, report) on the issue's table.

Runs the CLI itself, as a user would, on the default synthetic room (640x480, 300 frames, cached
under ``benchmarks/.cache``) and on ``../shared/data`` icl_office_kt0 and aicl_livingroom1_micro,
then reads each run's metrics.json: ATE, PSNR of training views / non-keyframes / held-out views
(localised against the map, and "@GT" at the aligned ground-truth pose before localisation), depth
L1 against the capture and (synthetic) against the true surface, map size, peak memory and the wall
time of the whole command. The targets of the mapping issue are printed beside them; the reference
for speed is the 10-minute budget for aicl_livingroom1_micro (ratio = wall / 600 s).

    .venv/bin/python benchmarks/slam.py [--only room,icl,aicl] [--preset default]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from _common import cached_synthetic, write_results
from mgslam.cli import main as mgslam_main

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "slam.json"
DATA = Path(os.environ.get("MGSLAM_SHARED_DATA", REPO.parent / "shared" / "data"))
BUDGET_S = {"aicl": 600.0}
TARGETS = {
    "room": "training >= 35 dB, held-out >= 30 dB, depth L1 <= 1 cm",
    "icl": "training >= 30 dB",
    "aicl": "training >= 30 dB, whole run <= 600 s",
}


def sequences(only: set[str]) -> dict[str, Path]:
    found = {
        "room": cached_synthetic("room") if "room" in only else None,
        "icl": DATA / "icl_office_kt0",
        "aicl": DATA / "aicl_livingroom1_micro",
    }
    return {k: v for k, v in found.items() if k in only and v is not None and v.is_dir()}


def group(rendering: dict | None, key: str, field: str):
    if rendering is None:
        return None
    return rendering["groups"][key].get(field)


def run_one(name: str, data: Path, preset: str, out: Path) -> dict:
    start = time.perf_counter()
    rc = mgslam_main(["run", str(data), "--out", str(out), "--preset", preset, "--no-progress"])
    wall_s = time.perf_counter() - start
    if rc != 0:
        raise SystemExit(f"mgslam run {data} failed with exit code {rc}")
    metrics = json.loads((out / "metrics.json").read_text())
    evaluation = metrics["evaluation"]
    rendering = evaluation["rendering"]
    trajectory = evaluation["trajectory"]
    return {
        "name": name,
        "data": str(data),
        "wall_s": wall_s,
        "budget_ratio": wall_s / BUDGET_S[name] if name in BUDGET_S else None,
        "n_frames": metrics["run"]["n_frames"],
        "n_keyframes": metrics["run"]["n_keyframes"],
        "n_mapping_frames": metrics["run"]["n_mapping_frames"],
        "n_lost": metrics["run"]["n_lost"],
        "tracking_fps": metrics["run"]["tracking_fps"],
        "ate_cm": None if trajectory is None else 100 * trajectory["ate_m"]["rmse"],
        "psnr_training_db": group(rendering, "training_views", "psnr_db"),
        "psnr_non_keyframes_db": group(rendering, "non_keyframes", "psnr_db"),
        "psnr_heldout_db": group(rendering, "heldout_views", "psnr_db"),
        "psnr_heldout_at_gt_pose_db": group(rendering, "heldout_at_gt_pose", "psnr_db"),
        "heldout_pose_correction_cm": group(rendering, "heldout_views", "pose_correction_cm"),
        "ssim_training": group(rendering, "training_views", "ssim"),
        "depth_l1_training_cm": group(rendering, "training_views", "depth_l1_cm"),
        "true_depth_l1_training_cm": group(rendering, "training_views", "true_depth_l1_cm"),
        "true_depth_l1_non_keyframes_cm": group(rendering, "non_keyframes", "true_depth_l1_cm"),
        "n_gaussians": metrics["mapping"]["n_gaussians"],
        "map_size_mb": metrics["mapping"]["map_size_mb"],
        "mapping_ms_per_keyframe": metrics["mapping"]["ms_per_keyframe"],
        "refine_ms": metrics["mapping"]["refine"].get("ms"),
        "peak_rss_mb": metrics["memory"]["peak_rss_mb"],
        "target": TARGETS[name],
    }


def _cell(value, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", default="room,icl,aicl", help="comma-separated subset of room, icl, aicl")
    parser.add_argument("--preset", default="default")
    parser.add_argument("--keep", type=Path, default=None, help="keep the run folders under this folder")
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args()
    load_before = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        for name, data in sequences(set(args.only.split(","))).items():
            print(f"mgslam run {data} ...", flush=True)
            rows.append(run_one(name, data, args.preset, root / name))
    header = (
        f"{'data':6} {'frames':>6} {'KFs':>4} {'+MFs':>4} {'ATE cm':>7} {'PSNR tr':>8} {'non-KF':>7} "
        f"{'held':>6} {'@GT':>6} "
        f"{'D cap':>6} {'D true':>6} {'Gauss':>7} {'MB':>6} {'RSS MB':>7} {'wall s':>7}  target"
    )
    print("\n" + header)
    for r in rows:
        print(
            f"{r['name']:6} {r['n_frames']:6d} {r['n_keyframes']:4d} {r['n_mapping_frames']:4d} "
            f"{_cell(r['ate_cm']):>7} "
            f"{_cell(r['psnr_training_db']):>8} {_cell(r['psnr_non_keyframes_db']):>7} "
            f"{_cell(r['psnr_heldout_db']):>6} {_cell(r['psnr_heldout_at_gt_pose_db']):>6} "
            f"{_cell(r['depth_l1_training_cm']):>6} "
            f"{_cell(r['true_depth_l1_training_cm']):>6} {r['n_gaussians']:7d} {r['map_size_mb']:6.1f} "
            f"{r['peak_rss_mb']:7.0f} {r['wall_s']:7.0f}  {r['target']}"
        )
    command = f"benchmarks/slam.py --only {args.only} --preset {args.preset}"
    write_results(args.output, command, load_before, {"runs": rows})


if __name__ == "__main__":
    main()
