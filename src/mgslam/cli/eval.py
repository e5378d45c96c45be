"""``mgslam eval traj GT EST``: ATE and RPE of an estimated trajectory, table, plot and JSON;
``mgslam eval protocol``: the pinned evaluation protocol; ``mgslam eval run``: see
:mod:`mgslam.cli.evaluate_run`."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from mgslam.cli import evaluate_run
from mgslam.errors import EvaluationError
from mgslam.eval.protocol import ATE_MAX_DT_S
from mgslam.eval.trajectory import RPE_DELTA_UNITS

logger = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("eval", help="evaluate results against ground truth (trajectory)")
    targets = parser.add_subparsers(dest="eval_target", metavar="TARGET", required=True)
    traj = targets.add_parser(
        "traj",
        help="ATE and RPE of an estimated TUM trajectory against ground truth",
        description="Associates the estimate with the ground truth by timestamp, aligns it (SE(3) Umeyama; "
        "Sim(3) with --sim3), prints ATE and RPE statistics and saves a plot.",
    )
    traj.add_argument(
        "gt", type=Path, metavar="GT", help="ground-truth trajectory (TUM text, camera-to-world)"
    )
    traj.add_argument(
        "est", type=Path, metavar="EST", help="estimated trajectory (TUM text, camera-to-world)"
    )
    traj.add_argument("--sim3", action="store_true", help="align with scale (Sim(3)); default SE(3)")
    traj.add_argument(
        "--max-dt",
        type=float,
        default=ATE_MAX_DT_S,
        metavar="S",
        help=f"largest timestamp difference for an association, seconds (default {ATE_MAX_DT_S})",
    )
    traj.add_argument("--rpe-delta", type=float, default=1, help="RPE pair spacing (default 1)")
    traj.add_argument(
        "--rpe-unit", choices=RPE_DELTA_UNITS, default="frames", help="unit of --rpe-delta (default frames)"
    )
    traj.add_argument(
        "--plot", type=Path, metavar="PNG", help="plot file (default: next to EST, named <EST stem>_ate.png)"
    )
    traj.add_argument(
        "--keyframes",
        type=Path,
        metavar="FILE",
        help="TUM file of the keyframes (a run's keyframes.txt): adds the keyframe-only ATE",
    )
    traj.add_argument("--json", type=Path, metavar="FILE", help="also write the results as JSON")
    traj.set_defaults(handler=run_traj)
    protocol = targets.add_parser("protocol", help="print the pinned evaluation protocol")
    protocol.set_defaults(handler=run_protocol)
    evaluate_run.register(targets)


def run_protocol(args: argparse.Namespace) -> int:
    from mgslam.eval.protocol import EVALUATION_PROTOCOL

    print(EVALUATION_PROTOCOL, end="")
    return 0


def run_traj(args: argparse.Namespace) -> int:
    from mgslam.eval.plots import plot_trajectory_evaluation
    from mgslam.eval.trajectory import evaluate_trajectory_files, format_trajectory_table
    from mgslam.utils.atomic import atomic_write_text

    evaluation = evaluate_trajectory_files(
        args.gt,
        args.est,
        keyframes_path=args.keyframes,
        with_scale=args.sim3,
        max_dt_s=args.max_dt,
        rpe_delta=args.rpe_delta,
        rpe_delta_unit=args.rpe_unit,
    )
    print(f"ground truth      {args.gt}")
    print(f"estimate          {args.est}")
    print(format_trajectory_table(evaluation), flush=True)
    plot_path = args.plot or args.est.with_name(f"{args.est.stem}_ate.png")
    try:
        plot_trajectory_evaluation(evaluation, plot_path, title=f"{args.est.name} vs {args.gt.name}")
    except OSError as exc:
        if args.plot:  # asked for: an error, once the figures are printed
            raise EvaluationError(f"{plot_path}: cannot write the plot ({exc.strerror})") from exc
        logger.warning(
            "%s: cannot write the plot (%s); skipped, choose a writable place with --plot PNG",
            plot_path, exc.strerror,
        )
        plot_path = None
    print(f"plot              {plot_path or 'skipped (not writable)'}")
    if args.json:
        record = {"gt": str(args.gt), "est": str(args.est), "plot": plot_path and str(plot_path)}
        record |= evaluation.to_dict()
        atomic_write_text(args.json, json.dumps(record, indent=2) + "\n")
        print(f"json              {args.json}")
    return 0
