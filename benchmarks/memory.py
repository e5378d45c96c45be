"""Memory over a long run: does anything but the map grow?

Synthesises a long synthetic room sequence (2000 frames at 320x240 by default; cached under
``benchmarks/.cache``), runs ``SlamSystem`` offline with a light mapping schedule (few iterations
per keyframe: the memory, not the map quality, is measured) and reads the samples the run records
every ``MEMORY_EVERY_FRAMES`` frames in metrics.json: process RSS, the Gaussian parameters
(``map_mb``) and the stored keyframe images (``keyframe_images_mb``). The Adam optimiser keeps two
moments per parameter, so the map's own footprint is ``3 x map_mb + keyframe_images_mb``; the rest
(``other_mb``) must stay flat. The baseline is the run's own sample after the first quarter of
the frames: growth is reported against it, in MB per 1000 frames.

    .venv/bin/python benchmarks/memory.py [--frames 2000] [--width 320 --height 240]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import cached_synthetic, write_results
from mgslam.config.slam import slam_preset
from mgslam.datasets import open_sequence
from mgslam.io.run_dir import RunDirectory
from mgslam.pipeline.system import SlamSystem

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "memory.json"
ADAM_COPIES = 3  # parameters + two Adam moments


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=2000)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--iters-per-keyframe", type=int, default=5)
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args()

    data = cached_synthetic("room", args.frames, args.width, args.height)
    base = slam_preset("default")
    mapping = dataclasses.replace(base.mapping, iters_per_keyframe=args.iters_per_keyframe, refine_iters=0)
    config = dataclasses.replace(base, mapping=mapping)
    load_before = os.getloadavg()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = RunDirectory(Path(tmp) / "run")
        summary = SlamSystem(open_sequence(data), config, run_dir).run(show_progress=True)
        metrics = run_dir.read_metrics()
    wall_s = time.perf_counter() - start

    samples = metrics["memory"]["samples"]
    for s in samples:
        s["map_footprint_mb"] = ADAM_COPIES * s["map_mb"] + s["keyframe_images_mb"]
        s["other_mb"] = s["rss_mb"] - s["map_footprint_mb"]
    baseline = next(s for s in samples if s["frame_index"] >= args.frames // 4)
    later = [s for s in samples if s["frame_index"] >= baseline["frame_index"]]
    slope = np.polyfit([s["frame_index"] for s in later], [s["other_mb"] for s in later], 1)[0] * 1000
    last = samples[-1]

    print(f"\n{'frame':>6} {'RSS MB':>8} {'map MB':>8} {'kf img MB':>10} {'3map+kf':>8} {'other MB':>9}")
    for s in [*samples[:: max(1, len(samples) // 12)], last]:
        print(
            f"{s['frame_index']:>6} {s['rss_mb']:8.1f} {s['map_mb']:8.1f} {s['keyframe_images_mb']:10.1f} "
            f"{s['map_footprint_mb']:8.1f} {s['other_mb']:9.1f}"
        )
    growth = last["other_mb"] - baseline["other_mb"]
    print(
        f"\n{summary.n_frames} frames, {summary.n_keyframes} keyframes, {summary.n_gaussians} Gaussians, "
        f"{wall_s:.0f} s; peak RSS {metrics['memory']['peak_rss_mb']:.0f} MB"
    )
    print(
        f"memory beyond the map: {baseline['other_mb']:.0f} MB at frame {baseline['frame_index']}, "
        f"{last['other_mb']:.0f} MB at frame {last['frame_index']} "
        f"({growth:+.0f} MB; fit {slope:+.1f} MB per 1000 frames; ratio end/baseline "
        f"{last['other_mb'] / baseline['other_mb']:.3f})"
    )
    command = "benchmarks/memory.py " + " ".join(
        f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items() if k != "output"
    )
    results = {
        "n_frames": summary.n_frames,
        "n_keyframes": summary.n_keyframes,
        "n_gaussians": summary.n_gaussians,
        "wall_s": wall_s,
        "peak_rss_mb": metrics["memory"]["peak_rss_mb"],
        "baseline_frame": baseline["frame_index"],
        "other_mb_baseline": baseline["other_mb"],
        "other_mb_end": last["other_mb"],
        "other_mb_growth": growth,
        "other_mb_per_1000_frames": float(slope),
        "samples": samples,
    }
    write_results(args.output, command, load_before, results)


if __name__ == "__main__":
    main()
