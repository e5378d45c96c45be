"""``mgslam demo``: the end-to-end demonstration on the embedded synthetic data set, as steps.

Each step takes the shared :class:`DemoContext` and adds what it produced; later stages of the
project append their steps (SLAM, evaluation) to :data:`STEPS`.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mgslam.cli.run import add_config_arguments, config_from_arguments, evaluate_and_report
from mgslam.cli.synth import add_synthesis_options, config_from_args, synthesize_with_progress

DEMO_PRESET = "room"
DEMO_SEED = 0


@dataclass
class DemoContext:
    """What the demo steps share: options, the run folder and the results so far."""

    args: argparse.Namespace
    out: Path
    data: Path | None = None
    results: dict = field(default_factory=dict)


def _synthesise(ctx: DemoContext) -> None:
    ctx.data = ctx.out / "data"
    summary = synthesize_with_progress(config_from_args(ctx.args, DEMO_PRESET, DEMO_SEED), ctx.data)
    ctx.results["synthetic"] = summary
    print(f"data set        {ctx.data}")
    print("\n".join(summary.lines()))


def _slam(ctx: DemoContext) -> None:
    from mgslam.datasets import open_sequence
    from mgslam.io.run_dir import RunDirectory
    from mgslam.io.run_lock import RunLock
    from mgslam.pipeline.system import SlamSystem

    config = ctx.results["config"] = config_from_arguments(ctx.args)
    ctx.results["sequence"] = open_sequence(
        ctx.data, depth_scale=config.dataset.depth_scale, undistort=config.dataset.undistort
    )
    run_dir = ctx.results["run_dir"] = RunDirectory(ctx.out / "run")
    # Like mgslam run: one process owns the run folder while it writes it.
    with RunLock(run_dir.lock):
        summary = SlamSystem(ctx.results["sequence"], config, run_dir).run()
    print(summary.line())


def _evaluate(ctx: DemoContext) -> None:
    evaluate_and_report(ctx.results["run_dir"].root, ctx.results["sequence"], ctx.results["config"])


#: (title, step) in the order they run.
STEPS: tuple[tuple[str, Callable[[DemoContext], None]], ...] = (
    (f"synthesise the default scene ({DEMO_PRESET}, seed {DEMO_SEED})", _synthesise),
    ("track and map it (mgslam run)", _slam),
    ("evaluate against the ground truth and write report.html", _evaluate),
)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="run the demonstration: synthesise a room, track and map it, evaluate, write report.html",
        description="Runs the demo steps in order: " + "; ".join(title for title, _ in STEPS) + ".",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("runs/demo"),
        metavar="DIR",
        help="demo folder; the data set goes to DIR/data (default: runs/demo)",
    )
    add_config_arguments(parser)
    add_synthesis_options(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from mgslam.io.output_folder import check_output_folder

    ctx = DemoContext(args=args, out=check_output_folder(args.out))
    for number, (title, step) in enumerate(STEPS, 1):
        print(f"[{number}/{len(STEPS)}] {title}")
        step(ctx)
    return 0
