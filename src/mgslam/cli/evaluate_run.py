"""``mgslam eval run RUN_DIR DATA``: evaluate a finished run against its dataset (trajectory and
rendering under the pinned protocol), merge the result into metrics.json and write report.html."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path

from mgslam.cli.run import add_strict_argument
from mgslam.errors import ConfigError
from mgslam.eval.protocol import RENDER_EVERY_N_FRAMES


def register(targets: argparse._SubParsersAction) -> None:
    """Adds the ``run`` target to the ``mgslam eval`` sub-parsers."""
    parser = targets.add_parser(
        "run",
        help="evaluate a run folder against its dataset (ATE, PSNR/SSIM/depth L1) and write report.html",
        description="Reads RUN_DIR/trajectory.txt, keyframes.txt and map.ply, computes the all-frame and "
        "keyframe ATE against DATA's ground truth, renders the map at every Nth frame, every keyframe "
        "and the held-out views, prints the tables, adds them to RUN_DIR/metrics.json under "
        "'evaluation' and writes RUN_DIR/report.html.",
    )
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="run folder written by `mgslam run`")
    parser.add_argument("data", type=Path, metavar="DATA", help="the dataset folder the run was made on")
    parser.add_argument(
        "--every",
        type=int,
        default=RENDER_EVERY_N_FRAMES,
        metavar="N",
        help=f"render every Nth frame (default {RENDER_EVERY_N_FRAMES}, the pinned protocol)",
    )
    parser.add_argument(
        "--backend", default="auto", help="render backend: auto, cpu, torch or gsplat (default auto)"
    )
    parser.add_argument(
        "--depth-scale", type=float, metavar="UNITS", help="depth units per metre, overriding the dataset's"
    )
    parser.add_argument(
        "--scale",
        type=float,
        default=1.0,
        metavar="F",
        help="render and compare at this fraction of the image size (default 1, the pinned protocol; "
        "e.g. 0.5 for a map trained at half resolution)",
    )
    parser.add_argument(
        "--localize-iters",
        type=int,
        default=None,
        metavar="N",
        help="localisation steps of each held-out view against the map before it is scored again "
        "(default: mgslam.mapping.localize.LOCALIZE_ITERS; 0 = only the aligned ground-truth pose)",
    )
    parser.add_argument("--lpips-dir", type=Path, metavar="DIR", help="folder holding the LPIPS weight files")
    parser.add_argument("--no-report", action="store_true", help="do not write report.html")
    add_strict_argument(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from mgslam.datasets import open_sequence
    from mgslam.io.run_dir import RunDirectory
    from mgslam.io.run_lock import RunLock
    from mgslam.render import BACKENDS

    if args.backend not in BACKENDS:
        raise ConfigError(f"--backend must be one of {', '.join(BACKENDS)}, got {args.backend!r}")
    if args.localize_iters is not None and args.localize_iters < 0:
        raise ConfigError(f"--localize-iters must be >= 0, got {args.localize_iters}")
    sequence = open_sequence(args.data, depth_scale=args.depth_scale, strict=args.strict)
    run_dir = RunDirectory(args.run_dir, create=False)
    # One process owns a run folder at a time: not while a run (or another evaluation) writes it.
    with RunLock(run_dir.lock) if args.run_dir.is_dir() else contextlib.nullcontext():
        return _evaluate(args, sequence)


def _evaluate(args: argparse.Namespace, sequence) -> int:
    from mgslam.eval.report import write_report
    from mgslam.eval.run_evaluation import evaluate_run, format_run_evaluation
    from mgslam.mapping.localize import LOCALIZE_ITERS

    evaluation = evaluate_run(
        args.run_dir,
        sequence,
        every=args.every,
        backend=args.backend,
        lpips_weights_dir=args.lpips_dir,
        resolution_scale=args.scale,
        localize_iters=LOCALIZE_ITERS if args.localize_iters is None else args.localize_iters,
    )
    run_info = evaluation.run
    state = "PARTIAL (interrupted before its final outputs)" if run_info.partial else run_info.completeness
    print(f"run               {args.run_dir} ({state})")
    print(f"dataset           {args.data} ({evaluation.dataset.format}, {len(sequence)} frames)")
    size = "no map.ply" if run_info.map_ply_mb is None else f"{run_info.map_ply_mb:.2f} MB"
    print(
        f"map               {run_info.n_gaussians} Gaussians, {size}; "
        f"{run_info.n_keyframes} keyframes, {run_info.n_poses} poses"
    )
    print(format_run_evaluation(evaluation))
    print(f"metrics           {args.run_dir / 'metrics.json'} (key 'evaluation')")
    if not args.no_report:
        print(f"report            {write_report(args.run_dir, evaluation, sequence, backend=args.backend)}")
    return 0
