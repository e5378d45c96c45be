"""What users run today, side by side: ``mgslam run`` on every sequence of ../shared/data, in a
Markdown table beside the figures that ../shared/data/README.md quotes for ORB-SLAM2, ManhattanSLAM
and Open3D's RGB-D odometry on the same frames ("Reference results on these frames": peers built
and run on this kind of machine, 2 cores, 2026-12-17; quoted here, not re-run).

Each sequence goes through the CLI as a user would (``mgslam run DATA --no-progress``, offline
mode, so the ATE is deterministic; ``--no-map`` unless ``--map``, since the quoted figures are
tracking ones), then the run's metrics.json gives the ATE (SE(3)-aligned RMSE, all frames, as the
README's evo APE), the median tracking time per frame, lost frames, wall time, peak memory and,
with ``--map``, PSNR of the training views and the map size. The ATE ratio is mgslam's over the
best quoted ATE of the sequence (< 1: mgslam is more accurate); the speed ratio is ORB-SLAM2's
median ms/frame over mgslam's (> 1: mgslam is faster). Timings depend on the load (printed).

    .venv/bin/python benchmarks/suite.py [--only icl_office_kt0,tum_fr1_rpy,aicl_livingroom1_micro]
                                         [--map] [--max-frames N] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from _common import write_results
from mgslam.cli import main as mgslam_main

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "suite.json"
DATA = Path(os.environ.get("MGSLAM_SHARED_DATA", REPO.parent / "shared" / "data"))
SOURCE = "../shared/data/README.md, 'Reference results on these frames' (2 cores, no GPU, 2026-12-17)"

#: Sequence → system → (ATE cm or None, ms/frame or None, the README's words).
REFERENCES: dict[str, dict[str, tuple[float | None, float | None, str]]] = {
    "icl_office_kt0": {
        "ORB-SLAM2": (1.70, 18.6, "1.70 cm (1.2–2.2 over runs), 18.6–22.0 ms/frame median (45–54 FPS)"),
        "ManhattanSLAM": (0.88, 103.0, "0.88 cm, 103 ms/frame (8.7 FPS)"),
        "Open3D odometry": (0.88, 790.0, "0.88 cm, ~790 ms/frame"),
    },
    "tum_fr1_rpy": {
        "ORB-SLAM2": (2.38, 23.9, "2.38 cm (2.4–3.7 over runs), 23.9 ms/frame median (42 FPS)"),
        "ManhattanSLAM": (5.20, None, "5.20 cm"),
        "Open3D odometry": (29.3, None, "29.3 cm (drifts)"),
    },
    "aicl_livingroom1_micro": {
        "ORB-SLAM2": (None, 34.0, "34 ms/frame under load; no full GT"),
        "ManhattanSLAM": (None, 146.0, "146 ms/frame"),
        "Open3D odometry": (None, None, "—"),
    },
}


def run_one(data: Path, out: Path, with_map: bool, max_frames: int | None) -> dict:
    """``mgslam run`` on one sequence; the figures of its metrics.json."""
    args = ["run", str(data), "--out", str(out), "--no-progress", "--overwrite"]
    args += [] if with_map else ["--no-map"]
    args += [] if max_frames is None else ["--max-frames", str(max_frames)]
    start = time.perf_counter()
    if mgslam_main(args) != 0:
        raise SystemExit(f"mgslam {' '.join(args)} failed")
    wall_s = time.perf_counter() - start
    metrics = json.loads((out / "metrics.json").read_text())
    evaluation, run = metrics["evaluation"], metrics["run"]
    trajectory, rendering = evaluation["trajectory"], evaluation["rendering"]
    gt_frames = 0 if trajectory is None else trajectory["n_associated"]
    full_gt = gt_frames >= 0.9 * run["n_frames"]  # aicl_livingroom1_micro has GT for frames 0-4 only
    return {
        "sequence": data.name,
        "n_frames": run["n_frames"],
        "n_keyframes": run["n_keyframes"],
        "n_lost": run["n_lost"],
        "ate_cm": 100 * trajectory["ate_m"]["rmse"] if full_gt else None,
        "n_frames_with_gt": gt_frames,
        "tracking_ms_median": metrics["timings_ms"]["tracking"]["total"]["median_ms"],
        "tracking_fps": run["tracking_fps"],
        "psnr_training_db": None if rendering is None else rendering["groups"]["training_views"]["psnr_db"],
        "map_size_mb": metrics.get("mapping", {}).get("map_size_mb"),
        "peak_rss_mb": metrics["memory"]["peak_rss_mb"],
        "wall_s": wall_s,
        "load_average": os.getloadavg()[0],
    }


def compare(row: dict) -> dict:
    """The quoted figures of ``row``'s sequence, with the ATE and speed ratios."""
    quoted = REFERENCES.get(row["sequence"], {})
    best = min((ate for ate, _, _ in quoted.values() if ate is not None), default=None)
    orb_ms = quoted.get("ORB-SLAM2", (None, None, ""))[1]
    return {
        "quoted": {name: text for name, (_, _, text) in quoted.items()},
        "best_quoted_ate_cm": best,
        "ate_ratio_to_best": None if best is None or row["ate_cm"] is None else row["ate_cm"] / best,
        "speed_ratio_to_orbslam2": None if orb_ms is None else orb_ms / row["tracking_ms_median"],
    }


def _cell(value, digits: int = 2) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def markdown(rows: list[dict]) -> str:
    """The table: mgslam's figures, the ratios, then each quoted system's words."""
    systems = ["ORB-SLAM2", "ManhattanSLAM", "Open3D odometry"]
    header = ["sequence", "frames", "lost", "mgslam ATE cm", "ms/frame", "PSNR dB", "wall s",
              "ATE / best quoted", "speed vs ORB-SLAM2", *systems]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [r["sequence"], str(r["n_frames"]), str(r["n_lost"]), _cell(r["ate_cm"]),
                 _cell(r["tracking_ms_median"], 1), _cell(r["psnr_training_db"]), _cell(r["wall_s"], 0),
                 _cell(r["ate_ratio_to_best"]), _cell(r["speed_ratio_to_orbslam2"]),
                 *(r["quoted"].get(s, "—") for s in systems)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", default=",".join(REFERENCES), help="comma-separated sequence folders")
    parser.add_argument("--map", action="store_true", help="also build the Gaussian map (PSNR; much slower)")
    parser.add_argument("--max-frames", type=int, help="only the first N frames (ATE then not comparable)")
    parser.add_argument("--keep", type=Path, help="keep the run folders under this folder")
    args = parser.parse_args()
    load_before = os.getloadavg()
    missing = [name for name in args.only.split(",") if not (DATA / name).is_dir()]
    if missing:
        raise SystemExit(f"{DATA}: no {', '.join(missing)} (MGSLAM_SHARED_DATA names the shared data folder)")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        for name in args.only.split(","):
            print(f"mgslam run {DATA / name} ...", flush=True)
            row = run_one(DATA / name, root / name, args.map, args.max_frames)
            rows.append(row | compare(row))
    print("\n" + markdown(rows))
    print(f"\nquoted from {SOURCE}; load average before {load_before}, after {os.getloadavg()}")
    command = f"benchmarks/suite.py --only {args.only}" + (" --map" if args.map else "")
    command += "" if args.max_frames is None else f" --max-frames {args.max_frames}"
    write_results(RESULTS, command, load_before, {"source_of_quoted_figures": SOURCE, "runs": rows,
                                                  "markdown": markdown(rows)})


if __name__ == "__main__":
    main()
