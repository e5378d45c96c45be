"""Benchmark of the point + line tracker: ATE on real and synthetic sequences, ablation, speed.

Sequences: icl_office_kt0 (400 frames) and tum_fr1_rpy (300 frames) from ../shared/data, the
synthetic ``room`` and ``textureless`` presets (300 frames, Kinect-like depth noise) and the harder
textureless presets ``bare`` (300 frames) and ``bare_fast`` (240 frames, the same tour 1.25x
faster), seeds 0-2 each (generated once into ``$MGSLAM_BENCH_CACHE`` or /tmp/mgslam-bench-synth).
On the harder presets the tracker also runs with the depth term off (``depth_off``: the
points + lines tracker before the depth term), which shows the failure the term fixes.
ATE is the pinned protocol of
:mod:`mgslam.eval` (SE(3) Umeyama, all frames, 0.02 s association) of the final trajectory
(frames relative to their bundle-adjusted reference keyframe) and of the online estimates.

Accuracy runs are ``offline`` (local mapping synchronous, deterministic). Speed is measured with
local mapping on its own thread (``offline=False``), as the system runs: per stage the median
wall time of the tracking thread, its FPS, and its CPU time (``time.thread_time``, robust to other
jobs on the machine; the feature extractor's line thread is not included in it; offline runs
leave out the keyframes, whose synchronous local mapping runs in the same thread). The reference
figures are ORB-SLAM2 RGB-D / ManhattanSLAM / Open3D on these frames (../shared/data/README.md);
ratios are ours / theirs. The ablation (points / + lines / + fusion / + depth term, and the depth
term without its motion prior (``-prior``) or with bundle adjustment free to move the keyframes
tracked by depth (``-hold``)) runs on ``--ablation`` sequences; its ratio is against points only, in
the same process. The speed
section compares the default tracker with the same tracker without the depth term, in the same
process (``tracking_ms_vs_depth_off``), and records the load average.

    .venv/bin/python benchmarks/tracking.py [--quick] [--preset paper] [--skip-synthetic]
        [--sequences a,b] [--ablation a,b] [--skip-speed] [--out FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mgslam.config.tracking import TRACKING_PRESETS, TrackingConfig, tracking_preset
from mgslam.datasets import open_sequence
from mgslam.eval.trajectory import absolute_trajectory_error, associate_poses
from mgslam.tracking import STATE_LOST, Tracker

RESULTS = Path(__file__).resolve().parent / "results" / "tracking.json"
DATA = Path(os.environ.get("MGSLAM_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
CACHE = Path(os.environ.get("MGSLAM_BENCH_CACHE", "/tmp/mgslam-bench-synth"))
#: ../shared/data/README.md: ATE (cm) and ms/frame of the peers on the same frames, 2 cores, quiet
#: machine (ORB-SLAM2: 1.70 cm (1.2-2.2 over runs) and 18.6-22.0 ms on icl_office_kt0, the middle
#: kept here; 2.38 cm (2.4-3.7) and 23.9 ms on tum_fr1_rpy). Best peer: ManhattanSLAM and Open3D
#: RGB-D odometry on icl_office_kt0 (0.88 cm), ORB-SLAM2 on tum_fr1_rpy.
REFERENCE = {
    "icl_office_kt0": {"orbslam2_ate_cm": 1.70, "orbslam2_ms": 20.3, "best_ate_cm": 0.88},
    "tum_fr1_rpy": {"orbslam2_ate_cm": 2.38, "orbslam2_ms": 23.9, "best_ate_cm": 2.38},
}
SYNTH_PRESETS = ("room", "textureless")
HARD_PRESETS = ("bare", "bare_fast")
HARD_SEEDS = (0, 1, 2)
DEFAULT_ABLATION = (
    "synthetic_textureless",
    "synthetic_bare_seed0",
    "synthetic_bare_fast_seed0",
    "synthetic_bare_fast_seed1",
    "icl_office_kt0",
)
TRACKING_STAGES = ("extract", "track", "local_map", "keyframe")


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _synthetic(preset: str, frames: int | None, seed: int = 0) -> Path:
    """The cached synthetic sequence of ``preset`` (generated on first use)."""
    from mgslam.datasets.synthetic import SynthConfig, synthesize

    out = CACHE / f"{preset}_seed{seed}_{frames or 'default'}"
    if not (out / "groundtruth.txt").is_file():
        print(f"generating synthetic '{preset}' seed {seed} into {out} ...", flush=True)
        synthesize(SynthConfig(preset=preset, seed=seed, frames=frames, heldout_views=0), out)
    return out


def _all_sequences(skip_synthetic: bool) -> dict[str, Callable[[], Path]]:
    """Every known sequence by name; each value gives its folder (synthetic ones are generated on
    first use, so that a run of some sequences generates only those)."""
    sequences: dict[str, Callable[[], Path]] = {
        name: (lambda name=name: DATA / name) for name in REFERENCE if (DATA / name).is_dir()
    }
    if not skip_synthetic:
        for preset in SYNTH_PRESETS:
            sequences[f"synthetic_{preset}"] = lambda preset=preset: _synthetic(preset, None)
        for preset in HARD_PRESETS:
            for seed in HARD_SEEDS:
                sequences[f"synthetic_{preset}_seed{seed}"] = lambda p=preset, s=seed: _synthetic(p, None, s)
    return sequences


def _with_depth(config: TrackingConfig, **changes) -> TrackingConfig:
    """``config`` with ``changes`` to its depth-term settings."""
    return dataclasses.replace(config, depth=dataclasses.replace(config.depth, **changes))


def _depth_off(config: TrackingConfig) -> TrackingConfig:
    return _with_depth(config, enabled=False)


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
    lost = [i for i, s in enumerate(states) if s == STATE_LOST]
    return {
        "frames": len(states),
        "ate_cm": round(_ate_cm(sequence, timestamps, poses), 3),
        "ate_online_cm": round(_ate_cm(sequence, timestamps, np.asarray(online)), 3),
        "lost": len(lost),
        "first_lost": lost[:5],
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
    plain = _depth_off(base)
    return {
        "points": dataclasses.replace(plain, features=dataclasses.replace(f, use_lines=False)),
        "+lines": dataclasses.replace(
            plain, features=dataclasses.replace(f, fusion=dataclasses.replace(f.fusion, enabled=False))
        ),
        "+fusion": plain,
        "+depth": base,
        "+depth -prior": _with_depth(base, motion_prior=False),
        "+depth -hold": _with_depth(base, hold_keyframes=False),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="first 100 frames of each sequence")
    parser.add_argument("--preset", default="default", choices=TRACKING_PRESETS, help="accuracy runs")
    parser.add_argument("--skip-synthetic", action="store_true")
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--sequences", help="comma-separated accuracy sequences (default: all; '' = none)")
    parser.add_argument(
        "--ablation", default=",".join(DEFAULT_ABLATION), help="ablation sequences ('' = none)"
    )
    parser.add_argument("--out", type=Path, default=RESULTS, help="JSON results file")
    args = parser.parse_args()
    n = 100 if args.quick else 10**9
    base = tracking_preset(args.preset)
    machine = platform.processor() or platform.machine()
    out: dict = {"preset": args.preset, "load_before": _load(), "machine": machine}
    sequences = _all_sequences(args.skip_synthetic)
    chosen = list(sequences) if args.sequences is None else [a for a in args.sequences.split(",") if a]
    missing = [name for name in chosen + [a for a in args.ablation.split(",") if a] if name not in sequences]
    if missing:
        parser.error(f"unknown or absent sequences: {', '.join(missing)}; known: {', '.join(sequences)}")

    print(f"tracking benchmark, preset {args.preset}, load {out['load_before']}")
    accuracy = {}
    for name in chosen:
        seq = open_sequence(sequences[name]())
        accuracy[name] = run(seq, base, n)
        ref = REFERENCE.get(name, {})
        if "orbslam2_ate_cm" in ref:
            accuracy[name]["ate_vs_orbslam2"] = round(accuracy[name]["ate_cm"] / ref["orbslam2_ate_cm"], 3)
            accuracy[name]["ate_vs_best_peer"] = round(accuracy[name]["ate_cm"] / ref["best_ate_cm"], 3)
        if name.startswith(tuple(f"synthetic_{p}_seed" for p in HARD_PRESETS)):
            accuracy[name]["depth_off"] = run(seq, _depth_off(base), n)
        accuracy[name]["load"] = _load()
        print(f"  {name:28s} {json.dumps(accuracy[name])}", flush=True)
    out["accuracy_offline"] = accuracy

    ablation = {}
    for name in [a for a in args.ablation.split(",") if a]:
        seq = open_sequence(sequences[name]())
        ablation[name] = {label: run(seq, cfg, n) for label, cfg in _ablation_configs(base).items()}
        for r in ablation[name].values():
            r["ate_vs_points"] = round(r["ate_cm"] / ablation[name]["points"]["ate_cm"], 3)
        print(
            f"  ablation {name}: "
            + json.dumps({k: (v["ate_cm"], v["lost"]) for k, v in ablation[name].items()})
        )
    out["ablation"] = ablation

    speed = {}
    if not args.skip_speed:
        for name in ("icl_office_kt0", "tum_fr1_rpy"):
            if name not in sequences:
                continue
            seq = open_sequence(sequences[name]())
            threaded = dataclasses.replace(base, offline=False)
            speed[name] = {"load_before": _load()}
            speed[name]["default"] = run(seq, threaded, n)
            speed[name]["depth_off"] = run(seq, _depth_off(threaded), n)
            speed[name]["load_after"] = _load()
            on, off = (speed[name][k]["median_ms"]["tracking_thread"] for k in ("default", "depth_off"))
            speed[name]["tracking_ms_vs_depth_off"] = round(on / off, 3)
            speed[name]["tracking_ms_vs_orbslam2"] = round(on / REFERENCE[name]["orbslam2_ms"], 3)
    out["speed_threaded"] = speed
    out["load_after"] = _load()

    print(
        "\nATE RMSE (cm), offline, final trajectory | online | lost | keyframes | tracking ms"
        " | depth off: ATE, lost"
    )
    for name, r in accuracy.items():
        ref = REFERENCE.get(name, {})
        refs = f"  (ORB-SLAM2 {ref['orbslam2_ate_cm']}, best peer {ref['best_ate_cm']})" if ref else ""
        off = f" | {r['depth_off']['ate_cm']:7.3f} {r['depth_off']['lost']:4d}" if "depth_off" in r else ""
        print(
            f"  {name:28s} {r['ate_cm']:7.3f} | {r['ate_online_cm']:7.3f} | {r['lost']:4d} | "
            f"{r['keyframes']:4d} | {r['median_ms']['tracking_thread']:6.1f}{off}{refs}"
        )
    for name, rows in ablation.items():
        print(f"\nablation on {name}: ATE cm (ratio vs points) | lost")
        for label, r in rows.items():
            print(f"  {label:13s} {r['ate_cm']:7.3f} ({r['ate_vs_points']:.2f}) | {r['lost']}")
    for name, r in speed.items():
        print(f"\nspeed on {name}, local mapping threaded (load {r['load_before']} -> {r['load_after']}):")
        for label in ("default", "depth_off"):
            stages = " ".join(f"{k}={v}" for k, v in r[label]["median_ms"].items())
            print(
                f"  {label:9s} {stages} | FPS {r[label]['fps_tracking_thread']} | ATE {r[label]['ate_cm']} cm"
            )
        print(
            f"  tracking-thread ms, default / depth off: x{r['tracking_ms_vs_depth_off']}; "
            f"/ ORB-SLAM2 (quiet machine): x{r['tracking_ms_vs_orbslam2']}"
        )
    print(f"load before {out['load_before']}, after {out['load_after']}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(out, indent=2))
    tmp.replace(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
