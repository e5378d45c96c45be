"""Benchmark of point and line feature extraction, fusion, depth association and matching.

Real 640x480 frames (icl_office_kt0 from ../shared/data, every 5th frame; tum_fr1_rpy too when
present). For N_p = 1000 / 2000 / 4000 keypoints, points only and points + N_l = 200 lines, each
frame is extracted sequentially (baseline) and with the points/lines threads (the Extractor's
default), in the same process; the ratio is sequential / threaded wall time. Per stage the
median wall time is reported (stages run concurrently in threaded mode, so they do not add up),
plus the total wall and CPU time per frame and ``cpu_path``: the CPU time of the longer of the two
threads (sequential: of both), i.e. the wall time two otherwise idle cores would give without GIL
waits — the figure that stays meaningful when other jobs share the machine. Matching is timed
between consecutive benchmark frames: descriptor matching, and projection search with the
ground-truth pose.

The machine may be shared: the load average before and after is recorded, and medians over all
frames and repeats are reported. Prints a table and writes benchmarks/results/features.json.

    .venv/bin/python benchmarks/features.py [--quick] [--repeats N]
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

import cv2
import numpy as np

from mgslam.config.features import FeatureConfig, LineConfig, OrbConfig
from mgslam.datasets import open_sequence
from mgslam.features import (
    Extractor,
    match_lines,
    match_points,
    search_lines_by_projection,
    search_points_by_projection,
)

RESULTS = Path(__file__).resolve().parent / "results" / "features.json"
DATA = Path(os.environ.get("MGSLAM_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
TARGET_MS = 15.0


def _frames(quick: bool) -> list[tuple[str, object, object]]:
    """(sequence name, frame, camera) of the benchmark frames."""
    out = []
    for name, step, count in (("icl_office_kt0", 5, 40), ("tum_fr1_rpy", 5, 20)):
        path = DATA / name
        if not path.is_dir():
            continue
        seq = open_sequence(path)
        count = min(count // 4 if quick else count, len(seq) // step)
        out += [(name, seq[i * step], seq.camera) for i in range(count)]
    if not out:
        raise SystemExit(f"no benchmark frames: {DATA} has neither icl_office_kt0 nor tum_fr1_rpy")
    return out


def _to_world(points_in_cam: np.ndarray, world_from_cam: np.ndarray) -> np.ndarray:
    return points_in_cam.astype(np.float64) @ world_from_cam[:3, :3].T + world_from_cam[:3, 3]


def _time_matching(prev, cur, frame_prev, frame_cur, camera) -> dict[str, float]:
    """Wall ms of each matcher between two consecutive frames (ground-truth predicted pose)."""
    out = {}
    t = time.perf_counter()
    match_points(
        prev.points.descriptors,
        cur.points.descriptors,
        angle_a_deg=prev.points.angle_deg,
        angle_b_deg=cur.points.angle_deg,
    )
    out["match_points"] = (time.perf_counter() - t) * 1e3
    if frame_cur.world_from_cam is None or frame_prev.world_from_cam is None:
        return out
    cam_from_world = np.linalg.inv(frame_cur.world_from_cam)
    has = prev.points.has_depth
    world = _to_world(prev.points.points_in_cam[has], frame_prev.world_from_cam)
    t = time.perf_counter()
    search_points_by_projection(
        cur.points,
        world,
        prev.points.descriptors[has],
        cam_from_world,
        camera,
        10.0,
        landmark_octave=prev.points.octave[has],
        scale_factors=cur.point_scale_factors,
        landmark_angle_deg=prev.points.angle_deg[has],
    )
    out["search_points"] = (time.perf_counter() - t) * 1e3
    if len(prev.lines) and len(cur.lines):
        t = time.perf_counter()
        match_lines(prev.lines, cur.lines)
        out["match_lines"] = (time.perf_counter() - t) * 1e3
        v = prev.lines.valid_3d
        ends = prev.lines.endpoints_in_cam[v]
        world_lines = np.concatenate(
            [
                _to_world(ends[:, :3], frame_prev.world_from_cam),
                _to_world(ends[:, 3:], frame_prev.world_from_cam),
            ],
            axis=1,
        )
        t = time.perf_counter()
        search_lines_by_projection(
            cur.lines, world_lines, prev.lines.descriptors[v], cam_from_world, camera, 6.0
        )
        out["search_lines"] = (time.perf_counter() - t) * 1e3
    return out


def _run(config: FeatureConfig, frames, repeats: int) -> dict:
    """Per-stage medians (ms) of extracting every frame ``repeats`` times, plus matching times."""
    samples: dict[str, list[float]] = {}
    counts: dict[str, list[float]] = {"points": [], "lines": [], "lines_3d": []}
    with Extractor(config) as extractor:
        for _, frame, camera in frames[:3]:  # warm-up
            extractor.extract(frame.rgb, frame.depth, camera)
        for _ in range(repeats):
            prev = prev_frame = None
            for _, frame, camera in frames:
                cpu0 = time.process_time()
                t0 = time.perf_counter()
                f = extractor.extract(frame.rgb, frame.depth, camera)
                wall = (time.perf_counter() - t0) * 1e3
                cpu = (time.process_time() - cpu0) * 1e3
                tm = f.timings_ms
                stage = {
                    "wall_total": wall,
                    "cpu_total": cpu,
                    "point_extract": tm["points"],
                    "point_depth": tm["point_depth"],
                }
                # CPU of the longest thread: the wall time two idle cores would give (no GIL waits).
                main_cpu = tm["points_cpu"] + tm.get("line_depth_cpu", 0.0)
                line_cpu = tm.get("lines_2d_cpu", 0.0)
                stage["cpu_path"] = max(main_cpu, line_cpu) if config.threaded else main_cpu + line_cpu
                if config.use_lines:
                    stage.update(
                        line_extract=tm["line_detect"] + tm["line_describe"],
                        line_fusion=tm["line_fusion"],
                        line_depth=tm["line_depth"],
                    )
                if prev is not None and prev_frame.index < frame.index:
                    stage.update(_time_matching(prev, f, prev_frame, frame, camera))
                for k, v in stage.items():
                    samples.setdefault(k, []).append(v)
                counts["points"].append(len(f.points))
                counts["lines"].append(len(f.lines))
                counts["lines_3d"].append(int(f.lines.valid_3d.sum()))
                prev, prev_frame = f, frame
    med = {k: statistics.median(v) for k, v in samples.items()}
    med.update({f"n_{k}": statistics.median(v) for k, v in counts.items()})
    return med


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames (a smoke run)")
    parser.add_argument("--repeats", type=int, default=2, help="passes over the frames per setting")
    args = parser.parse_args()
    frames = _frames(args.quick)
    load_before = os.getloadavg()
    rows = []
    for n_points in (1000, 2000, 4000):
        for use_lines in (False, True):
            base = FeatureConfig(
                orb=OrbConfig(n_features=n_points), lines=LineConfig(n_lines=200), use_lines=use_lines
            )
            row = {"n_points": n_points, "lines": use_lines}
            for mode, threaded in (("sequential", False), ("threaded", True)):
                if not use_lines and threaded:
                    continue  # points only: nothing runs beside the points
                row[mode] = _run(dataclasses.replace(base, threaded=threaded), frames, args.repeats)
            if use_lines:
                row["speedup_threaded"] = row["sequential"]["wall_total"] / row["threaded"]["wall_total"]
            rows.append(row)
    # cv2.setNumThreads: OpenCV's own pool competes with our two threads on two cores.
    cv_default = cv2.getNumThreads()
    target = FeatureConfig(orb=OrbConfig(n_features=2000), lines=LineConfig(n_lines=200))
    cv_rows = {}
    for n in (1, cv_default):
        cv_rows[str(n)] = _run(dataclasses.replace(target, opencv_threads=n), frames, args.repeats)
    cv2.setNumThreads(cv_default)
    load_after = os.getloadavg()

    header = (
        f"{'N_p':>5} {'lines':>5} {'mode':>10} {'wall':>7} {'cpu':>7} {'cpupath':>7} {'pt ext':>7} "
        f"{'pt dep':>7} {'ln ext':>7} {'fusion':>7} {'ln dep':>7} {'m pts':>7} {'s pts':>7} "
        f"{'m lns':>7} {'s lns':>7} "
        f"{'#pts':>6} {'#lns':>5}"
    )
    print(f"features benchmark: {len(frames)} frames x {args.repeats} repeats, medians in ms per frame")
    print(f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f} on {os.cpu_count()} CPUs")
    print(header)

    def fmt(v):
        return f"{v:7.2f}" if v is not None else f"{'-':>7}"

    for row in rows:
        for mode in ("sequential", "threaded"):
            r = row.get(mode)
            if r is None:
                continue
            keys = (
                "wall_total",
                "cpu_total",
                "cpu_path",
                "point_extract",
                "point_depth",
                "line_extract",
                "line_fusion",
            )
            keys += ("line_depth", "match_points", "search_points", "match_lines", "search_lines")
            cells = " ".join(fmt(r.get(k)) for k in keys)
            print(
                f"{row['n_points']:>5} {('yes' if row['lines'] else 'no'):>5} {mode:>10} {cells} "
                f"{r['n_points']:6.0f} {r['n_lines']:5.0f}"
            )
        if "speedup_threaded" in row:
            print(f"{'':>22}sequential / threaded wall: {row['speedup_threaded']:.2f}x")
    for n, r in cv_rows.items():
        print(
            f"2000 + lines threaded, cv2.setNumThreads({n}): "
            f"wall {r['wall_total']:.2f} ms, cpu {r['cpu_total']:.2f} ms"
        )
    target_ms = rows[3]["threaded"]["wall_total"]
    target_cpu_path = rows[3]["threaded"]["cpu_path"]
    print(
        f"target: 2000 points + 200 lines extracted, fused and lifted in <= {TARGET_MS} ms: "
        f"{target_ms:.2f} ms wall; {target_cpu_path:.2f} ms CPU on the longer thread"
    )

    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(
        json.dumps(
            {
                "benchmark": "features",
                "frames": len(frames),
                "sequences": sorted({name for name, _, _ in frames}),
                "repeats": args.repeats,
                "machine": {
                    "cpus": os.cpu_count(),
                    "processor": platform.processor() or platform.machine(),
                    "load_average_before": load_before,
                    "load_average_after": load_after,
                    "opencv": cv2.__version__,
                    "opencv_threads_default": cv_default,
                },
                "units": "ms per frame, medians over frames x repeats",
                "rows": rows,
                "opencv_threads": cv_rows,
                "baseline": "sequential extraction (points then lines) in the same process",
                "target": {
                    "description": "2000 points + 200 lines, threaded, wall",
                    "limit_ms": TARGET_MS,
                    "ms": target_ms,
                },
            },
            indent=2,
        )
        + "\n"
    )
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
