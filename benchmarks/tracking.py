"""Benchmark of the point + line tracker: ATE on real and synthetic sequences, ablation, speed.

Sequences: icl_office_kt0 (400 frames) and tum_fr1_rpy (300 frames) from ../shared/data, and the
synthetic ``room`` and ``textureless`` presets (300 frames, Kinect-like depth noise; generated once
into ``$MGSLAM_BENCH_CACHE`` or /tmp/mgslam-bench-synth). ATE is the pinned protocol of
:mod:`mgslam.eval` (SE(3) Umeyama, all frames, 0.02 s association) of the final trajectory
(frames relative to their bundle-adjusted reference keyframe) and of the online estimates.

Accuracy runs are ``offline`` (local mapping synchronous, deterministic). Speed is measured with
local mapping on its own thread (``offline=False``), as the system runs: per stage the median
wall time of the tracking thread, its FPS, and its CPU time (``time.thread_time``, robust to other
jobs on the machine; the feature extractor's line thread is not included in it; offline runs
leave out the keyframes, whose synchronous local mapping runs in the same thread). The reference
figures are ORB-SLAM2 RGB-D / ManhattanSLAM / Open3D on these frames (../shared/data/README.md);
ratios are ours / theirs. The ablation (points / + lines / + fusion) runs on ``textureless``;
its ratio is against points only, in the same process.

    .venv/bin/python benchmarks/tracking.py [--quick] [--preset paper] [--skip-synthetic]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from mgslam.config.tracking import TRACKING_PRESETS, TrackingConfig, tracking_preset
from mgslam.datasets import open_sequence
from mgslam.eval.trajectory import absolute_trajectory_error, associate_poses
from mgslam.tracking import STATE_LOST, Tracker

RESULTS = Path(__file__).resolve().parent / "results" / "tracking.json"
DATA = Path(os.environ.get("MGSLAM_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
CACHE = Path(os.environ.get("MGSLAM_BENCH_CACHE", "/tmp/mgslam-bench-synth"))
#: ../shared/data/README.md: ATE (cm) and ms/frame of the peers on the same frames, 2 cores.
REFERENCE = {
    "icl_office_kt0": {"orbslam2_ate_cm": 2.21, "orbslam2_ms": 29.5, "best_ate_cm": 0.88},
    "tum_fr1_rpy": {"orbslam2_ate_cm": 3.73, "best_ate_cm": 3.73},
}
SYNTH_PRESETS = ("room", "textureless")
TRACKING_STAGES = ("extract", "track", "local_map", "keyframe")


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _synthetic(preset: str, frames: int | None) -> Path:
    """The cached synthetic sequence of ``preset`` (generated on first use)."""
    from mgslam.datasets.synthetic import SynthConfig, synthesize

    out = CACHE / f"{preset}_seed0_{frames or 'default'}"
    if not (out / "groundtruth.txt").is_file():
        print(f"generating synthetic '{preset}' into {out} ...", flush=True)
        synthesize(SynthConfig(preset=preset, seed=0, frames=frames, heldout_views=0), out)
    return out


def _ate_cm(sequence, timestamps: np.ndarray, poses: np.ndarray) -> float:
    gt = sequence.ground_truth()
    pairs = associate_poses(gt[0], gt[1], timestamps, poses)
    return 100.0 * absolute_trajectory_error(pairs.gt_world_from_cam, pairs.est_world_from_cam).stats.rmse


def run(sequence, config: TrackingConfig, n_frames: int) -> dict:
    """Tracks the first ``n_frames``; returns ATE, lost frames, keyframes and per-stage timings."""
    frames = (sequence[i] for i in range(min(n_frames, len(sequence))))
    stage_ms: dict[str, list[float]] = {s: [] for s in (*TRACKING_STAGES, "tracking_thread", "cpu")}
    online, states = [], []
    tracker = Tracker(sequence.camera, config)
    wall0 = time.perf_counter()
    try:
        for frame in frames:
            cpu0 = time.thread_time()
            result = tracker.track(frame)
            if "local_mapping" not in result.timings_ms:  # offline keyframes map in this thread
                stage_ms["cpu"].append((time.thread_time() - cpu0) * 1e3)
            online.append(result.world_from_cam)
            states.append(result.state)
            for s in TRACKING_STAGES:
                if s in result.timings_ms:
                    stage_ms[s].append(result.timings_ms[s])
            stage_ms["tracking_thread"].append(
                result.timings_ms.get("total", 0.0) - result.timings_ms.get("local_mapping", 0.0)
            )
        tracker.wait_for_mapping()
        wall_s = time.perf_counter() - wall0
        timestamps, poses, _ = tracker.trajectory()
        n_kf = len(tracker.keyframes())
        mapping = tracker.timing_summary()
    finally:
        tracker.close()
    median = {k: round(statistics.median(v), 2) for k, v in stage_ms.items() if v}
    return {
        "frames": len(states),
        "ate_cm": round(_ate_cm(sequence, timestamps, poses), 3),
        "ate_online_cm": round(_ate_cm(sequence, timestamps, np.asarray(online)), 3),
        "lost": int(sum(s == STATE_LOST for s in states)),
        "keyframes": n_kf,
        "median_ms": median,
        "fps_tracking_thread": round(1e3 / median["tracking_thread"], 1),
        "fps_cpu": round(1e3 / median["cpu"], 1),
        "wall_s": round(wall_s, 1),
        "local_ba_median_ms": round(mapping.get("mapping/local_ba", {}).get("median_ms", float("nan")), 1),
        "local_mapping_median_ms": round(mapping.get("mapping/total", {}).get("median_ms", float("nan")), 1),
    }


def _ablation_configs(base: TrackingConfig) -> dict[str, TrackingConfig]:
    f = base.features
    return {
        "points": dataclasses.replace(base, features=dataclasses.replace(f, use_lines=False)),
        "+lines": dataclasses.replace(
            base, features=dataclasses.replace(f, fusion=dataclasses.replace(f.fusion, enabled=False))
        ),
        "+fusion": base,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="first 100 frames of each sequence")
    parser.add_argument("--preset", default="default", choices=TRACKING_PRESETS, help="accuracy runs")
    parser.add_argument("--skip-synthetic", action="store_true")
    parser.add_argument("--skip-speed", action="store_true")
    args = parser.parse_args()
    n = 100 if args.quick else 10**9
    base = tracking_preset(args.preset)
    machine = platform.processor() or platform.machine()
    out: dict = {"preset": args.preset, "load_before": _load(), "machine": machine}
    sequences = {name: DATA / name for name in REFERENCE if (DATA / name).is_dir()}
    if not args.skip_synthetic:
        for preset in SYNTH_PRESETS:
            sequences[f"synthetic_{preset}"] = _synthetic(preset, None)

    print(f"tracking benchmark, preset {args.preset}, load {out['load_before']}")
    accuracy = {}
    for name, path in sequences.items():
        seq = open_sequence(path)
        accuracy[name] = run(seq, base, n)
        ref = REFERENCE.get(name, {})
        if "orbslam2_ate_cm" in ref:
            accuracy[name]["ate_vs_orbslam2"] = round(accuracy[name]["ate_cm"] / ref["orbslam2_ate_cm"], 3)
            accuracy[name]["ate_vs_best_peer"] = round(accuracy[name]["ate_cm"] / ref["best_ate_cm"], 3)
        print(f"  {name:24s} {json.dumps(accuracy[name])}", flush=True)
    out["accuracy_offline"] = accuracy

    if not args.skip_synthetic:
        seq = open_sequence(sequences["synthetic_textureless"])
        ablation = {label: run(seq, cfg, n) for label, cfg in _ablation_configs(base).items()}
        for r in ablation.values():
            r["ate_vs_points"] = round(r["ate_cm"] / ablation["points"]["ate_cm"], 3)
        out["ablation_textureless"] = ablation

    if not args.skip_speed and "icl_office_kt0" in sequences:
        seq = open_sequence(sequences["icl_office_kt0"])
        speed = {}
        for preset in TRACKING_PRESETS:
            cfg = dataclasses.replace(tracking_preset(preset), offline=False)
            speed[preset] = run(seq, cfg, n)
            speed[preset]["tracking_ms_vs_orbslam2"] = round(
                speed[preset]["median_ms"]["tracking_thread"] / REFERENCE["icl_office_kt0"]["orbslam2_ms"], 3
            )
        out["speed_icl_threaded"] = speed
    out["load_after"] = _load()

    print("\nATE RMSE (cm), offline, final trajectory | online | lost | keyframes | tracking ms | FPS")
    for name, r in accuracy.items():
        ref = REFERENCE.get(name, {})
        refs = f"  (ORB-SLAM2 {ref['orbslam2_ate_cm']}, best peer {ref['best_ate_cm']})" if ref else ""
        print(
            f"  {name:24s} {r['ate_cm']:7.3f} | {r['ate_online_cm']:7.3f} | {r['lost']:4d} | "
            f"{r['keyframes']:4d} | {r['median_ms']['tracking_thread']:6.1f} | "
            f"{r['fps_tracking_thread']:5.1f}{refs}"
        )
    if "ablation_textureless" in out:
        print("\nablation on synthetic textureless: ATE cm (ratio vs points) | lost")
        for label, r in out["ablation_textureless"].items():
            print(f"  {label:10s} {r['ate_cm']:7.3f} ({r['ate_vs_points']:.2f}) | {r['lost']}")
    if "speed_icl_threaded" in out:
        print("\nspeed on icl_office_kt0, local mapping threaded: median ms per stage (tracking thread)")
        for preset, r in out["speed_icl_threaded"].items():
            stages = " ".join(f"{k}={v}" for k, v in r["median_ms"].items())
            print(
                f"  {preset:8s} {stages} | FPS {r['fps_tracking_thread']} (CPU-time FPS {r['fps_cpu']}) | "
                f"vs ORB-SLAM2 29.5 ms: x{r['tracking_ms_vs_orbslam2']} | ATE {r['ate_cm']} cm"
            )
    print(f"load before {out['load_before']}, after {out['load_after']}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    tmp = RESULTS.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(out, indent=2))
    tmp.replace(RESULTS)
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
