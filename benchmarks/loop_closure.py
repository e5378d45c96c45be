"""Benchmark of loop closure in the tracker: ATE with loop closure vs ``--no-loop``, loops closed.

Sequences: the synthetic ``loop`` preset (two rooms joined by two doors; the path returns to its
start), ``two_rooms_same_layout`` (two rooms of the same plan, no return: a loop closed there is
a false one), ``multiroom`` (the living room is entered again from the kitchen), the synthetic
``room``, and icl_office_kt0 / tum_fr1_rpy from ../shared/data where
present (their ATE must not get worse). Each runs with loop closure and without it, in the same
process, offline (deterministic); the ratio is with / without. ATE: the pinned protocol
(SE(3) Umeyama, all frames, 0.02 s association) of the final trajectory, in centimetres; beside
it, where the error sits (:func:`_drift_split`): windowed ATE and the first-to-last-frame error.

    .venv/bin/python benchmarks/loop_closure.py [--size 320x240] [--frames N] [--sequences a,b]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from _common import cached_synthetic, write_results
from mgslam.config.loop import LoopConfig
from mgslam.config.tracking import tracking_preset
from mgslam.datasets import open_sequence
from mgslam.eval.trajectory import absolute_trajectory_error, associate_poses
from mgslam.geometry import invert
from mgslam.tracking import STATE_LOST, Tracker

RESULTS = Path(__file__).resolve().parent / "results" / "loop_closure.json"
DATA = Path(os.environ.get("MGSLAM_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
SYNTHETIC = ("loop", "two_rooms_same_layout", "multiroom", "room")
#: Frames per window of the windowed ATE (:func:`_drift_split`).
WINDOW = 100
REAL = ("icl_office_kt0", "tum_fr1_rpy")


def _drift_split(gt: np.ndarray, est: np.ndarray) -> dict:
    """Where the error sits: the ATE of windows of ``WINDOW`` frames, each aligned on its own (the
    error no loop correction can remove: per-frame noise and short-range drift), and the relative
    pose error between the first and the last frame (the drift accumulated along the tour; on a
    closed tour this is what a loop closure removes)."""
    windows = [
        absolute_trajectory_error(gt[s : s + WINDOW], est[s : s + WINDOW]).stats.rmse
        for s in range(0, len(gt) - WINDOW + 1, WINDOW)
    ]
    end = invert(invert(gt[0]) @ gt[-1]) @ (invert(est[0]) @ est[-1])
    angle = np.degrees(np.arccos(np.clip((np.trace(end[:3, :3]) - 1) / 2, -1, 1)))
    windowed = 100 * float(np.sqrt(np.mean(np.square(windows)))) if windows else float("nan")
    return {
        f"window_{WINDOW}_ate_cm": round(windowed, 3),
        "first_to_last_error_cm": round(100 * float(np.linalg.norm(end[:3, 3])), 3),
        "first_to_last_error_deg": round(float(angle), 3),
    }


def _track(sequence, loop: LoopConfig, n_frames: int) -> dict:
    start = time.perf_counter()
    with Tracker(sequence.camera, tracking_preset("default"), loop) as tracker:
        states = [tracker.track(sequence[i]).state for i in range(min(n_frames, len(sequence)))]
        timestamps, poses, _ = tracker.trajectory()
        loops = [(e.query_id, e.candidate_id, e.n_inliers, e.n_projected) for e in tracker.loop_closer.loops]
        timings = tracker.timing_summary()
    gt_ts, gt_poses = sequence.ground_truth()
    pairs = associate_poses(gt_ts, gt_poses, timestamps, poses)
    ate = absolute_trajectory_error(pairs.gt_world_from_cam, pairs.est_world_from_cam).stats.rmse
    return {
        "ate_cm": round(100 * ate, 3),
        **_drift_split(pairs.gt_world_from_cam, pairs.est_world_from_cam),
        "frames": len(states),
        "lost": sum(s == STATE_LOST for s in states),
        "loops": loops,
        "wall_s": round(time.perf_counter() - start, 1),
        "loop_closing_ms": {k: v for k, v in timings.items() if k.startswith("mapping/loop_closing")},
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x480", help="synthetic image size WxH")
    parser.add_argument("--frames", type=int, default=0, help="synthetic frames (0 = the preset's)")
    parser.add_argument("--sequences", default="", help="comma-separated subset")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    names = [s for s in args.sequences.split(",") if s] or [*SYNTHETIC, *REAL]
    load = os.getloadavg()
    print(f"load average {load}")
    results = {}
    for name in names:
        if name in REAL:
            if not (DATA / name).is_dir():
                print(f"{name}: not in {DATA}, skipped")
                continue
            sequence = open_sequence(DATA / name)
        else:
            sequence = open_sequence(cached_synthetic(name, args.frames, width, height))
        with_loop = _track(sequence, LoopConfig(), len(sequence))
        without = _track(sequence, LoopConfig(enabled=False), len(sequence))
        ratio = with_loop["ate_cm"] / max(without["ate_cm"], 1e-9)
        results[name] = {"loop": with_loop, "no_loop": without, "ate_ratio": round(ratio, 3)}
        print(
            f"{name:24s} ATE {with_loop['ate_cm']:7.2f} cm with loops ({len(with_loop['loops'])} closed), "
            f"{without['ate_cm']:7.2f} cm --no-loop, ratio {ratio:.2f}; --no-loop: {WINDOW}-frame windows "
            f"{without[f'window_{WINDOW}_ate_cm']:.2f} cm, first-to-last "
            f"{without['first_to_last_error_cm']:.2f} cm {without['first_to_last_error_deg']:.2f} deg; "
            f"load {os.getloadavg()[0]:.1f}",
            flush=True,
        )
    write_results(RESULTS, " ".join(sys.argv), load, {"sequences": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
