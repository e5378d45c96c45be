"""Ablation of the mapping schedule's levers: each alone and all together against main's schedule.

Runs the SLAM pipeline (tracking, mapping, refinement, outputs; no structure completion or mesh)
on a cut of the synthetic room once per variant, each in its own child process (so each peak RSS
is its own; same data, seed and frames; ``--parallel`` of them at a time), evaluates the rendering
as ``mgslam run`` does, and prints per variant: the run's CPU time (all threads: the fair figure on
a loaded machine or with ``--parallel``), mapping-stage wall time (tracking + keyframe mapping),
refinement time, PSNR of
training views / non-keyframes / the last ``--tail`` frames, Gaussian count, map MB, keyframe-image
MB and peak RSS, each with its ratio to the ``main`` variant (every lever off). Writes
benchmarks/results/mapping_schedule.json.

    .venv/bin/python benchmarks/mapping_schedule.py [--frames 120] [--width 320] [--only main,all]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import cached_synthetic, write_results

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "mapping_schedule.json"

#: main's schedule: every lever of this benchmark off.
MAIN = {
    "slam": {"map_closing_min_seen_fraction": 0.0},
    "mapping": {"plateau_window": 0, "refine_loss_weighted": False, "densify_max_growth": 0.0,
                "full_resolution_depth": True},
}
#: Each lever's setting when on.
LEVERS = {
    "closing": {"slam": {"map_closing_min_seen_fraction": 0.95}},
    "plateau": {"mapping": {"plateau_window": 8}},
    "worst_views": {"mapping": {"refine_loss_weighted": True}},
    "densify_cap": {"mapping": {"densify_max_growth": 0.05}},
    "map_res_depth": {"mapping": {"full_resolution_depth": False}},
}


def variant_changes(name: str) -> dict:
    """``{"slam": {...}, "mapping": {...}}`` overrides of the default preset for one variant:
    ``main`` (every lever off), one lever's name (that one on) or ``all``."""
    changes = {section: dict(values) for section, values in MAIN.items()}
    on = LEVERS if name == "all" else ({} if name == "main" else {name: LEVERS[name]})
    for lever in on.values():
        for section, values in lever.items():
            changes[section].update(values)
    return changes


def run_variant(name: str, data: Path, frames: int, out: Path) -> dict:
    """Child process: one pipeline run and its evaluation; returns the figures."""
    from mgslam.config.slam import slam_preset
    from mgslam.datasets import open_sequence
    from mgslam.eval.run_evaluation import evaluate_run
    from mgslam.io.run_dir import RunDirectory
    from mgslam.pipeline.system import SlamSystem

    changes = variant_changes(name)
    config = slam_preset("default")
    config = dataclasses.replace(
        config,
        max_frames=frames,
        mapping=dataclasses.replace(config.mapping, **changes["mapping"]),
        structure=dataclasses.replace(config.structure, enabled=False),
        mesh=dataclasses.replace(config.mesh, enabled=False),
        **changes["slam"],
    )
    sequence = open_sequence(data)
    start, start_cpu = time.perf_counter(), time.process_time()
    system = SlamSystem(sequence, config, RunDirectory(out))
    system.run(show_progress=False)
    wall_s, cpu_s = time.perf_counter() - start, time.process_time() - start_cpu
    metrics = json.loads((out / "metrics.json").read_text())
    evaluation = evaluate_run(out, sequence, every=config.evaluate_every, write_metrics=False)
    groups = evaluation.rendering.groups
    n = min(frames, len(sequence)) if frames else len(sequence)
    tail = [v.psnr_db for v in evaluation.rendering.views
            if v.kind in ("keyframe", "non_keyframe") and v.sampled and v.frame_index >= n - TAIL_FRAMES]
    refine_ms = metrics["mapping"]["refine"].get("ms", 0.0)
    return {
        "variant": name,
        "changes": changes,
        "wall_s": wall_s,
        "cpu_s": cpu_s,
        "mapping_stage_s": wall_s - refine_ms / 1e3,
        "refine_s": refine_ms / 1e3,
        "keyframe_iters": metrics["mapping"].get("iters_per_keyframe"),
        "n_keyframes": metrics["run"]["n_keyframes"],
        "n_mapping_frames": metrics["run"]["n_mapping_frames"],
        "psnr_training_db": groups["training_views"].psnr_db,
        "psnr_non_keyframes_db": groups["non_keyframes"].psnr_db,
        "psnr_tail_db": sum(tail) / len(tail) if tail else None,
        "n_gaussians": metrics["mapping"]["n_gaussians"],
        "map_mb": metrics["mapping"]["map_size_mb"],
        "keyframe_images_mb": metrics["memory"]["samples"][-1].get("keyframe_images_mb"),
        "peak_rss_mb": metrics["memory"]["peak_rss_mb"],
    }


TAIL_FRAMES = 30


def _ratio(value, base):
    return None if value is None or base in (None, 0) else value / base


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=120, help="first N frames of the room (0 = all 300)")
    parser.add_argument("--width", type=int, default=320, help="image width (height = 3/4 of it)")
    parser.add_argument("--only", default="main," + ",".join(LEVERS) + ",all")
    parser.add_argument("--parallel", type=int, default=1,
                        help="variants run at once (compare cpu_s then: wall times share the cores)")
    parser.add_argument("--output", type=Path, default=RESULTS)
    parser.add_argument("--child", help=argparse.SUPPRESS)  # variant name: run it, print JSON
    parser.add_argument("--child-out", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    data = cached_synthetic("room", width=args.width, height=args.width * 3 // 4)
    if args.child:
        print(json.dumps(run_variant(args.child, data, args.frames, args.child_out)))
        return
    load_before = os.getloadavg()
    rows = []
    names = args.only.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        for first in range(0, len(names), args.parallel):
            batch = names[first : first + args.parallel]
            print(f"{', '.join(batch)} ... (load {os.getloadavg()[0]:.1f})", flush=True)
            children = [
                subprocess.Popen([sys.executable, __file__, "--frames", str(args.frames), "--width",
                                  str(args.width), "--child", name, "--child-out", str(Path(tmp) / name)],
                                 stdout=subprocess.PIPE, text=True)
                for name in batch
            ]
            for child in children:
                stdout, _ = child.communicate()
                if child.returncode != 0:
                    raise SystemExit(f"a variant failed with exit code {child.returncode}")
                rows.append(json.loads(stdout.strip().splitlines()[-1]) | {"load_1min": os.getloadavg()[0]})
    base = next((r for r in rows if r["variant"] == "main"), rows[0])
    keys = ("cpu_s", "mapping_stage_s", "refine_s", "n_gaussians", "map_mb", "keyframe_images_mb",
            "peak_rss_mb")
    for row in rows:
        row["ratio_to_main"] = {k: _ratio(row[k], base[k]) for k in keys}
        row["db_vs_main"] = {k: None if row[k] is None or base[k] is None else row[k] - base[k]
                             for k in ("psnr_training_db", "psnr_non_keyframes_db", "psnr_tail_db")}
    print(f"\n{'variant':15} {'cpu s':>7} {'map s':>7} {'ref s':>6} {'KF+MF':>6} {'train':>6} {'non-KF':>6} "
          f"{'tail':>6} {'Gauss':>7} {'MB':>5} {'img MB':>6} {'RSS':>5} {'load':>5}"
          "   ratios cpu/map/ref/Gauss/RSS")
    for r in rows:
        q = r["ratio_to_main"]
        tail = "-" if r["psnr_tail_db"] is None else f"{r['psnr_tail_db']:.2f}"
        print(f"{r['variant']:15} {r['cpu_s']:7.1f} {r['mapping_stage_s']:7.1f} {r['refine_s']:6.1f} "
              f"{r['n_keyframes']:3d}+{r['n_mapping_frames']:<2d} {r['psnr_training_db']:6.2f} "
              f"{r['psnr_non_keyframes_db']:6.2f} {tail:>6} {r['n_gaussians']:7d} {r['map_mb']:5.1f} "
              f"{r['keyframe_images_mb'] or 0:6.1f} {r['peak_rss_mb']:5.0f} {r['load_1min']:5.1f}   "
              f"{q['cpu_s']:.2f}/{q['mapping_stage_s']:.2f}/{q['refine_s']:.2f}/{q['n_gaussians']:.2f}/{q['peak_rss_mb']:.2f}")
    command = (f"benchmarks/mapping_schedule.py --frames {args.frames} --width {args.width} "
               f"--only {args.only} --parallel {args.parallel}")
    write_results(args.output, command, load_before, {"tail_frames": TAIL_FRAMES, "runs": rows})


if __name__ == "__main__":
    main()
