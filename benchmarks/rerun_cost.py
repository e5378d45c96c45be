"""Cost of the rerun recording (``mgslam run --rerun FILE.rrd``) to tracking speed, in one process.

Runs :class:`~mgslam.pipeline.system.SlamSystem` on the synthetic room (cached under
``benchmarks/.cache``) with the ``preview`` preset, alternately without and with a
:class:`~mgslam.viewer.rerun_log.RerunLogger` (default :class:`RerunConfig`: every frame's
colour as JPEG and depth, features, poses, a map copy every 3 s) writing into a temporary .rrd.
Each run reports the tracker's FPS and the loop's FPS as benchmarks/viewer.py does; the cost is
``1 - median(with) / median(without)``. Also reported: the file's size per frame and the CPU time
the logging thread spends per frame (on 2 cores it competes with tracking and mapping).

    .venv/bin/python benchmarks/rerun_cost.py [--frames 60] [--size 640x480] [--repeats 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import tempfile
from pathlib import Path

from _common import cached_synthetic, write_results
from _observer_cost import alternate, timed_run
from mgslam.config.rerun_log import RerunConfig
from mgslam.config.slam import slam_preset
from mgslam.datasets import open_sequence

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "rerun.json"


def one_run(sequence, config, with_rerun: bool) -> dict:
    if not with_rerun:
        return timed_run(sequence, config)
    from mgslam.viewer.rerun_log import RerunLogger

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bench.rrd"
        recorder = RerunLogger(path, sequence.camera, RerunConfig(), name="bench")
        try:
            run = timed_run(sequence, config, (recorder,))
        finally:
            recorder.close()
        size_mb = path.stat().st_size / 1e6
    cpu_ms = 1000 * recorder.cpu_s / max(recorder.logged["frames"], 1)
    return {**run, "logged": dict(recorder.logged), "file_mb": round(size_mb, 2),
            "logger_cpu_ms_per_frame": round(cpu_ms, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--size", default="640x480", help="image size WxH of the synthetic room")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    load_before = os.getloadavg()
    width, height = (int(v) for v in args.size.split("x"))
    sequence = open_sequence(cached_synthetic("room", args.frames, width, height))
    config = dataclasses.replace(slam_preset("preview"), max_frames=args.frames)
    runs, summary = alternate(args.repeats, lambda on: one_run(sequence, config, on), "rerun")
    with_rerun = [r for r in runs if r["rerun"]]
    summary["file_mb_per_frame"] = with_rerun[0]["file_mb"] / args.frames
    summary["logger_cpu_ms_per_frame"] = statistics.median(r["logger_cpu_ms_per_frame"] for r in with_rerun)
    print(f"recording: {summary['file_mb_per_frame']:.3f} MB per frame, logging thread "
          f"{summary['logger_cpu_ms_per_frame']:.1f} ms CPU per frame (map conversions included)")
    command = f"benchmarks/rerun_cost.py --frames {args.frames} --size {args.size} --repeats {args.repeats}"
    write_results(RESULTS, command, load_before, {"runs": runs, "summary": summary})


if __name__ == "__main__":
    main()
