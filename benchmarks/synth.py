"""Benchmark of the synthetic data set generator (``mgslam synth``): time per stage and in total.

Generates the ``room`` preset (default 300 frames at 640x480, depth noise on, 8 held-out views)
into a temporary folder, once with the default 2 writer threads (frames are rendered in the
calling thread, the ray caster using every core, while the pool encodes and writes the PNGs,
compression level 1) and once with the single-threaded writer (the baseline: PNGs written
inline after each frame), in the same process. The target is at most 60 s for the whole data
set on this 2-core machine, files included. Per stage: the total over frames of the stage's own
wall time (with writer threads, writing overlaps rendering, so the stages add up to more than
the elapsed time) and the median per frame. The CPU time of the process (all threads) is
reported beside the wall time: it stays meaningful when other jobs share the machine, and
CPU / 2 is what two idle cores would need.

The machine may be shared: the load average before and after is recorded; with ``--repeats N``
the median over repeats is reported. Prints a table and writes benchmarks/results/synth.json.

    .venv/bin/python benchmarks/synth.py [--frames 300] [--repeats 1] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import tempfile
import time
from pathlib import Path

from mgslam.datasets.synthetic import SynthConfig, synthesize
from mgslam.utils import StageTimer

RESULTS = Path(__file__).resolve().parent / "results" / "synth.json"
TARGET_S = 60.0
PER_FRAME = ("render", "noise", "write", "stats")
ONCE = ("scene", "path", "lighting", "heldout", "files")


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _run(config: SynthConfig) -> dict:
    timer = StageTimer()
    with tempfile.TemporaryDirectory(prefix="mgslam-synth-bench-") as tmp:
        cpu0, wall0 = _cpu_s(), time.perf_counter()
        summary = synthesize(config, Path(tmp) / "room", timer=timer)
        wall, cpu = time.perf_counter() - wall0, _cpu_s() - cpu0
        size_mb = sum(p.stat().st_size for p in (Path(tmp) / "room").rglob("*") if p.is_file()) / 1e6
    stages = timer.summary()
    return {
        "write_threads": config.write_threads,
        "wall_s": wall,
        "cpu_s": cpu,
        "frames": summary.frames,
        "heldout_views": summary.heldout_views,
        "size_mb": size_mb,
        "stage_total_s": {k: stages[k]["total_ms"] / 1e3 for k in (*ONCE, *PER_FRAME) if k in stages},
        "stage_median_ms": {k: stages[k]["median_ms"] for k in PER_FRAME if k in stages},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument(
        "--quick", action="store_true", help="60 frames (a smoke test, not the target figure)"
    )
    args = parser.parse_args()
    frames = 60 if args.quick else args.frames
    base = SynthConfig(preset="room", seed=0, frames=frames, width=args.width, height=args.height)
    load_before = os.getloadavg()
    runs = {"threaded": [], "single": []}
    for _ in range(args.repeats):
        runs["threaded"].append(_run(base))
        runs["single"].append(_run(SynthConfig(**{**base.__dict__, "write_threads": 0})))
    load_after = os.getloadavg()

    def median(mode: str, key: str) -> float:
        return statistics.median(r[key] for r in runs[mode])

    threaded_s, single_s = median("threaded", "wall_s"), median("single", "wall_s")
    print(
        f"synthetic room: {frames} frames {args.width}x{args.height} + held-out views, noise on, "
        f"{args.repeats} repeat(s); load average {load_before[0]:.1f} -> {load_after[0]:.1f} "
        f"on {os.cpu_count()} cores"
    )
    print(
        f"{'stage':10s} {'threaded total s':>17s} {'median ms/frame':>16s} {'single total s':>15s} "
        f"{'median ms/frame':>16s}"
    )
    last_t, last_s = runs["threaded"][-1], runs["single"][-1]
    for stage in (*ONCE, *PER_FRAME):
        med_t = last_t["stage_median_ms"].get(stage)
        med_s = last_s["stage_median_ms"].get(stage)
        print(
            f"{stage:10s} {last_t['stage_total_s'][stage]:17.2f} "
            f"{'' if med_t is None else f'{med_t:.1f}':>16s} {last_s['stage_total_s'][stage]:15.2f} "
            f"{'' if med_s is None else f'{med_s:.1f}':>16s}"
        )
    print(f"{'total wall':10s} {threaded_s:17.2f} {'':16s} {single_s:15.2f}")
    cpu_t, cpu_s = median("threaded", "cpu_s"), median("single", "cpu_s")
    print(f"{'total cpu':10s} {cpu_t:17.2f} {'':16s} {cpu_s:15.2f}")
    ratio = single_s / threaded_s
    print(
        f"ratio single / threaded wall: {ratio:.2f}x; target {TARGET_S:.0f} s for {frames} frames: "
        f"{'met' if threaded_s <= TARGET_S else 'NOT met'} ({threaded_s:.1f} s wall, CPU/2 {cpu_t / 2:.1f} s)"
    )
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(
        json.dumps(
            {
                "benchmark": "synth",
                "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
                "load_average_before": load_before,
                "load_average_after": load_after,
                "config": {
                    "preset": "room",
                    "frames": frames,
                    "width": args.width,
                    "height": args.height,
                    "noise": True,
                    "heldout_views": base.heldout_views,
                    "png_compression": base.png_compression,
                },
                "runs": runs,
                "median_wall_s": {"threaded": threaded_s, "single": single_s},
                "median_cpu_s": {"threaded": cpu_t, "single": cpu_s},
                "ratio_single_over_threaded": ratio,
                "target_s": TARGET_S,
                "meets_target": threaded_s <= TARGET_S,
            },
            indent=2,
        )
        + "\n"
    )
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
