"""Mesh stage benchmark: our SuGaR-style mesh against the TSDF baseline of the same rendered views.

For each case (a finished ``mgslam run`` folder and its synthetic data set) the mesh stage runs in
a child process (wall time and that process's peak RSS), then both meshes are scored against the
ground-truth scene mesh (:mod:`mgslam.eval.mesh_quality`, after the trajectory's pose alignment).
Targets (issue 13): F@5cm >= 1.1x TSDF and F@2cm >= TSDF on the noisy ``room`` and ``partial``
presets; floor normal error <= 2 deg; mesh stage <= 120 s and <= 4 GiB peak RSS for the 300-frame room.

    .venv/bin/python benchmarks/mesh.py --case room RUN_DIR DATA [--case partial RUN_DIR DATA]

``--previous`` also runs the stage with the defaults before the stage-time work (``PREVIOUS``) on
each case in the same process, and reports the CPU-time ratio of the two.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

from _common import write_results
from mgslam.config import load_yaml
from mgslam.config.mesh import MeshConfig
from mgslam.config.slam import SlamConfig
from mgslam.datasets import open_sequence
from mgslam.eval.mesh_quality import evaluate_run_meshes
from mgslam.eval.trajectory import evaluate_trajectory
from mgslam.io.trajectory import read_tum_trajectory

RESULTS = Path(__file__).resolve().parent / "results" / "mesh.json"
#: What the child process leaves in the work folder: each method's timings and refinement figures.
STAGE_SUMMARY = "mesh_stage.json"
#: The mesh defaults before the stage-time and floor work (issue 13), for ``--previous``.
PREVIOUS = {"floor_planarise": False, "poisson_depth": 9}
TARGETS = {"f5_ratio": 1.1, "f2_ratio": 1.0, "floor_normal_deg": 2.0, "wall_s": 120.0, "peak_rss_gib": 4.0}


def _stage(run_dir: str, data: str, mesh: str) -> None:
    import logging

    from mgslam.mesh import build_meshes

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")

    config = load_yaml(SlamConfig, Path(run_dir) / "config.yaml")
    if mesh != "run":
        config = dataclasses.replace(config, mesh=MeshConfig(**(PREVIOUS if mesh == "previous" else {})))
    camera = open_sequence(Path(data)).camera
    results = build_meshes(
        run_dir, camera, config.mesh, background=config.mapping.background, seed=config.seed
    )
    summary = {method: result.to_dict() for method, result in results.items()}
    (Path(run_dir) / STAGE_SUMMARY).write_text(json.dumps(summary))


def run_stage(run_dir: Path, data: Path, mesh: str) -> tuple[float, float, float]:
    """Runs the mesh stage in a child process; returns (wall s, the child's CPU s, its peak RSS GiB).

    ``mesh``: ``run`` (the run's config.yaml), ``default`` (MeshConfig()) or ``previous`` (PREVIOUS).

    The CPU time (user + system) does not grow with the load of other processes as the wall time does.
    """
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    child = mp.get_context("spawn").Process(target=_stage, args=(str(run_dir), str(data), mesh))
    child.start()
    child.join()
    if child.exitcode != 0:
        raise SystemExit(f"mesh stage failed on {run_dir} (exit {child.exitcode})")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_s = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return time.perf_counter() - start, cpu_s, after.ru_maxrss / 2**20


def score(run_dir: Path, data: Path) -> dict:
    sequence = open_sequence(data)
    gt_t, gt_poses = sequence.ground_truth()
    est_t, est_poses = read_tum_trajectory(run_dir / "trajectory.txt")
    trajectory = evaluate_trajectory(gt_t, gt_poses, est_t, est_poses)
    gt_from_est = trajectory.pose_alignment().matrix()
    return evaluate_run_meshes(run_dir, data, sequence.camera, gt_poses, gt_from_est)["meshes"]


def measure_case(run_dir: Path, data: Path, mesh: str) -> dict:
    """The mesh stage of a copy of ``run_dir`` (see :func:`run_stage` for ``mesh``), timed and scored."""
    work = Path(tempfile.mkdtemp(prefix="mesh_bench_"))
    for item in run_dir.iterdir():  # the stage writes into a copy; the run stays as it was
        if item.is_file() and not item.name.startswith("mesh"):
            shutil.copy2(item, work / item.name)
    load = os.getloadavg()
    wall_s, cpu_s, peak_gib = run_stage(work, data, mesh)
    stage = json.loads((work / STAGE_SUMMARY).read_text())
    meshes = score(work, data)
    shutil.rmtree(work)
    ours, tsdf = meshes["mesh.ply"], meshes["mesh_tsdf.ply"]
    return {
        "run_dir": str(run_dir),
        "data": str(data),
        "mesh_settings": mesh,
        "load_average_at_start": load,
        "wall_s": wall_s,
        "cpu_s": cpu_s,
        "peak_rss_gib": peak_gib,
        "stage": stage,
        "sugar": ours,
        "tsdf": tsdf,
        "f5_ratio": ours["surface"]["fscore_5cm"] / max(tsdf["surface"]["fscore_5cm"], 1e-9),
        "f2_ratio": ours["surface"]["fscore_2cm"] / max(tsdf["surface"]["fscore_2cm"], 1e-9),
    }


def print_case(name: str, case: dict) -> None:
    """One case's table rows: both meshes' scores, the ratios, the stage's time and sub-steps."""
    nan = float("nan")
    for method in ("sugar", "tsdf"):
        s, f = case[method]["surface"], case[method]["floor"] or {}
        print(
            f"{name:12s} {method:6s} {s['fscore_5cm']:.3f}  {s['fscore_2cm']:.3f} {s['accuracy_cm']:6.2f} "
            f"{s['completion_cm']:7.2f}  {s['completion_ratio']:.3f}  {s['normal_consistency']:.3f}  "
            f"{f.get('completion_ratio', nan):10.3f}  {f.get('normal_error_deg', nan):6.2f}"
        )
    print(
        f"{name:12s} ratio   F@5 {case['f5_ratio']:.3f} (target >= {TARGETS['f5_ratio']}), "
        f"F@2 {case['f2_ratio']:.3f} (target >= {TARGETS['f2_ratio']}); stage {case['wall_s']:.1f} s "
        f"(CPU {case['cpu_s']:.1f} s), "
        f"peak RSS {case['peak_rss_gib']:.2f} GiB, load {case['load_average_at_start'][0]:.1f}"
    )
    for method, summary in case["stage"].items():
        steps = ", ".join(
            f"{k} {v:.1f} s (CPU {summary['cpu_s'].get(k, nan):.1f})" for k, v in summary["timings_s"].items()
        )
        print(f"{name:12s} {method:6s} sub-steps: {steps}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--case", nargs=3, action="append", metavar=("NAME", "RUN_DIR", "DATA"), required=True
    )
    parser.add_argument(
        "--default-mesh",
        action="store_true",
        help="use the default mesh settings, not those saved in the run's config.yaml",
    )
    parser.add_argument(
        "--previous", action="store_true", help="also run each case with the previous defaults (PREVIOUS)"
    )
    parser.add_argument("--results", type=Path, default=RESULTS, help=f"results JSON (default {RESULTS})")
    args = parser.parse_args()
    load_before = os.getloadavg()
    cases = {}
    for name, run_dir, data in args.case:
        case = measure_case(Path(run_dir), Path(data), "default" if args.default_mesh else "run")
        if args.previous:
            case["previous"] = measure_case(Path(run_dir), Path(data), "previous")
            case["cpu_ratio_vs_previous"] = case["cpu_s"] / case["previous"]["cpu_s"]
            case["wall_ratio_vs_previous"] = case["wall_s"] / case["previous"]["wall_s"]
        cases[name] = case
    print(f"load average before: {load_before[0]:.2f} (1 min)")
    print("case         method  F@5cm  F@2cm  acc cm  comp cm  comp<5  NC     floor comp  floor n deg")
    for name, case in cases.items():
        print_case(name, case)
        if "previous" in case:
            print_case(f"{name}-prev", case["previous"])
            print(
                f"{name:12s} vs previous defaults: CPU {case['cpu_ratio_vs_previous']:.3f}x, "
                f"wall {case['wall_ratio_vs_previous']:.3f}x"
            )
    write_results(
        args.results,
        " ".join(sys.argv),
        load_before,
        {"targets": TARGETS, "previous": PREVIOUS, "cases": cases},
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
