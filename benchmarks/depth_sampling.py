"""Benchmark of the dense term's depth sampling: block medians against single pixels (main before).

The keyframe maps and source points of :mod:`mgslam.tracking.depth_alignment` are block medians
of the depth (4×4 blocks for the maps, 8×8 and 16×16 for the sources). Before (main at e7b9b56)
they took one pixel per block, whose Kinect-like noise made the normals so noisy that
``planar_mask`` dropped most of a plain wall; tracking then found too few depth inliers to accept
a correct pose (bare_fast seed 1, frame 205). Per sequence, on every ``--step``-th frame, this
prints the fraction of map pixels that keep a vertex, the source points, and the wall time of
each sampling, both ways in the same process (ratio: block medians / single pixels).

    .venv/bin/python benchmarks/depth_sampling.py [--step 10] [--out FILE]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

from _common import write_results
from mgslam.config.depth_term import DepthTermConfig
from mgslam.datasets import open_sequence
from mgslam.ops.pointcloud import backproject_depth
from mgslam.tracking.depth_alignment import (
    SOURCE_LEVELS,
    depth_sources,
    keyframe_depth,
    planar_mask,
)

RESULTS = Path(__file__).resolve().parent / "results" / "depth_sampling.json"
DATA = Path(os.environ.get("MGSLAM_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
#: The synthetic sequence of benchmarks/tracking.py (its cache), where the failure was found.
CACHE = Path(os.environ.get("MGSLAM_BENCH_CACHE", "/tmp/mgslam-bench-synth"))
BARE_FAST_SEED1 = CACHE / "bare_fast_seed1_default"


def _single_pixel_planar(depth: np.ndarray, camera, stride: int, offset: int, config: DepthTermConfig):
    """main's sampling: pixel ``offset + stride * i``; returns the kept (planar, usable) mask."""
    z = np.asarray(depth, np.float32)[offset::stride, offset::stride].copy()
    z[~(np.isfinite(z) & (z > config.min_depth_m) & (z < config.max_depth_m))] = 0.0
    fx, fy = camera.fx / stride, camera.fy / stride
    _, normal, _ = backproject_depth(z, fx, fy, (camera.cx - offset) / stride, (camera.cy - offset) / stride)
    return planar_mask(normal) & (z > 0)


def _single_pixel_sources(depth: np.ndarray, camera, config: DepthTermConfig) -> int:
    strides = [config.source_stride_px * 2**level for level in range(SOURCE_LEVELS)]
    return sum(int(_single_pixel_planar(depth, camera, s, s // 2, config).sum()) for s in strides)


def _timed(fn, *args) -> tuple[object, float]:
    t0 = time.perf_counter()
    out = fn(*args)
    return out, (time.perf_counter() - t0) * 1e3


def measure(path: Path, step: int, config: DepthTermConfig) -> dict:
    seq = open_sequence(path)
    rows = {k: [] for k in ("map_kept", "map_kept_main", "sources", "sources_main")}
    ms = {k: [] for k in ("map", "map_main", "sources", "sources_main")}
    stride = config.target_stride_px
    for i in range(0, len(seq), step):
        depth = seq[i].depth
        kf, t = _timed(keyframe_depth, depth, seq.camera, config)
        ms["map"].append(t)
        rows["map_kept"].append(float(np.mean(kf.vertex[..., 2] > 0)))
        kept, t = _timed(_single_pixel_planar, depth, seq.camera, stride, 0, config)
        ms["map_main"].append(t)
        rows["map_kept_main"].append(float(np.mean(kept)))
        src, t = _timed(depth_sources, depth, seq.camera, config)
        ms["sources"].append(t)
        rows["sources"].append(len(src))
        n, t = _timed(_single_pixel_sources, depth, seq.camera, config)
        ms["sources_main"].append(t)
        rows["sources_main"].append(n)
    out = {k: round(statistics.median(v), 3) for k, v in rows.items()}
    out["map_kept_min"] = round(min(rows["map_kept"]), 3)
    out["map_kept_main_min"] = round(min(rows["map_kept_main"]), 3)
    out["median_ms"] = {k: round(statistics.median(v), 2) for k, v in ms.items()}
    out["ms_ratio_vs_main"] = {
        k: round(out["median_ms"][k] / out["median_ms"][f"{k}_main"], 2) for k in ("map", "sources")
    }
    out["frames"] = len(rows["map_kept"])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--step", type=int, default=10, help="every this many frames")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    load = os.getloadavg()
    config = DepthTermConfig()
    paths = {name: DATA / name for name in ("tum_fr1_rpy", "icl_office_kt0")}
    paths["synthetic_bare_fast_seed1"] = BARE_FAST_SEED1
    results = {}
    print(f"depth sampling, load {load}: map pixels kept (median, min) | sources | ms (map, sources)")
    for name, path in paths.items():
        if not path.is_dir():
            print(f"  {name}: not found at {path}, skipped")
            continue
        r = results[name] = measure(path, args.step, config)
        print(
            f"  {name:26s} block medians {r['map_kept']:.3f} ({r['map_kept_min']:.3f}) | "
            f"{r['sources']:6.0f} | "
            f"{r['median_ms']['map']:5.1f} {r['median_ms']['sources']:5.1f}   single pixels "
            f"{r['map_kept_main']:.3f} ({r['map_kept_main_min']:.3f}) | {r['sources_main']:6.0f} | "
            f"{r['median_ms']['map_main']:5.1f} {r['median_ms']['sources_main']:5.1f}   "
            f"ms ratio {r['ms_ratio_vs_main']}"
        )
    write_results(args.out, f"benchmarks/depth_sampling.py --step {args.step}", load, {"sequences": results})


if __name__ == "__main__":
    main()
