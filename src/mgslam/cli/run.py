"""``mgslam run DATA``: track, map, evaluate and report one sequence into ``runs/<name>/``."""

from __future__ import annotations

import argparse
import dataclasses
import logging
from pathlib import Path

from mgslam.config import load_yaml
from mgslam.config.slam import SLAM_PRESETS, SlamConfig, slam_preset

logger = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run SLAM on a sequence: trajectory, Gaussian map, metrics and report",
        description="Tracks every frame, maps every keyframe into 3D Gaussians, then evaluates against "
        "ground truth when it exists and writes report.html. Outputs go to --out (default runs/<name>).",
    )
    add_run_arguments(parser)
    parser.set_defaults(handler=run)


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``mgslam run`` and ``mgslam demo``."""
    parser.add_argument(
        "data", type=Path, help="sequence folder (TUM, Replica, ScanNet, ICL-NUIM, mgslam layout)"
    )
    parser.add_argument("--out", type=Path, help="output folder (default: runs/<data folder name>)")
    parser.add_argument("--config", type=Path, help="a config.yaml (e.g. a previous run's) to start from")
    parser.add_argument(
        "--preset", choices=SLAM_PRESETS, default="default", help="named preset (default: default)"
    )
    parser.add_argument("--mode", choices=("offline", "realtime"), help="override the config's mode")
    parser.add_argument("--no-map", action="store_true", help="tracking only: no Gaussian map")
    parser.add_argument("--max-frames", type=int, help="process only the first N frames")
    parser.add_argument("--seed", type=int, help="override the config's seed")
    parser.add_argument("--depth-scale", type=float, help="override the dataset's depth units per metre")
    parser.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    parser.add_argument("--no-eval", action="store_true", help="skip evaluation and report.html")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def resolve_config(args: argparse.Namespace) -> SlamConfig:
    """The preset or --config file, with the command-line overrides applied."""
    config = load_yaml(SlamConfig, args.config) if args.config else slam_preset(args.preset)
    changes = {}
    if args.mode:
        changes["mode"] = args.mode
    if args.no_map:
        changes["mapping_enabled"] = False
    if args.max_frames is not None:
        changes["max_frames"] = args.max_frames
    if args.seed is not None:
        changes["seed"] = args.seed
    return dataclasses.replace(config, **changes) if changes else config


def run(args: argparse.Namespace) -> int:
    from mgslam.datasets import open_sequence
    from mgslam.io.run_dir import RunDirectory
    from mgslam.pipeline.system import SlamSystem

    config = resolve_config(args)
    sequence = open_sequence(args.data, depth_scale=args.depth_scale)
    run_dir = RunDirectory(args.out or Path("runs") / sequence.name)
    with _RunLog(run_dir.log):
        logger.info("run %s on %s (%d frames)", run_dir.root, sequence.path, len(sequence))
        summary = SlamSystem(sequence, config, run_dir).run(
            resume=args.resume, show_progress=not args.no_progress
        )
        print(summary.line())
        if not args.no_eval:
            evaluate_and_report(run_dir.root, sequence, config)
    print(f"outputs in {run_dir.root}")
    return 0


def evaluate_and_report(run_root: Path, sequence, config: SlamConfig) -> None:
    """Evaluates the run (ATE, rendering when a map exists), prints the tables, writes report.html."""
    from mgslam.eval.report import write_report
    from mgslam.eval.run_evaluation import evaluate_run, format_run_evaluation

    evaluation = evaluate_run(run_root, sequence, every=config.evaluate_every)
    print(format_run_evaluation(evaluation, run_root, sequence))
    evaluate_completion(run_root, sequence)
    print(f"report: {write_report(run_root, evaluation, sequence)}")


def evaluate_completion(run_root: Path, sequence) -> None:
    """Structure-completion figures into metrics.json when the run was completed on a synthetic set."""
    from mgslam.errors import MgslamError
    from mgslam.eval.structure_completion import evaluate_structure
    from mgslam.io.run_dir import RunDirectory

    files = RunDirectory(run_root)
    if not files.map_completed_ply.is_file() or not (sequence.path / "scene" / "mesh.ply").is_file():
        return
    try:
        figures = evaluate_structure(run_root, sequence)
    except MgslamError as exc:
        logger.warning("structure completion not evaluated: %s", exc)
        return
    files.write_metrics({"structure_evaluation": figures.to_dict()})
    b, a = figures.before, figures.after
    print(
        f"structure completion: floor {100 * b.floor_completion:.1f} -> {100 * a.floor_completion:.1f} %, "
        f"ceiling {100 * b.ceiling_completion:.1f} -> {100 * a.ceiling_completion:.1f} %, "
        f"precision {100 * b.precision:.1f} -> {100 * a.precision:.1f} %, "
        f"axes {figures.axis_error_deg:.2f} deg"
    )


class _RunLog:
    """Copies the ``mgslam`` loggers' INFO records into the run's log.txt while the run lasts.

    The CLI sets the root level to INFO at most (see ``mgslam.cli._configure_logging``).
    """

    def __init__(self, path: Path) -> None:
        self.handler = logging.FileHandler(path, encoding="utf-8")
        self.handler.setLevel(logging.INFO)
        self.handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        self.logger = logging.getLogger("mgslam")

    def __enter__(self) -> None:
        self.logger.addHandler(self.handler)

    def __exit__(self, *exc) -> None:
        self.logger.removeHandler(self.handler)
        self.handler.close()
