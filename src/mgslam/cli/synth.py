"""``mgslam synth``: generate a synthetic Manhattan scene as an RGB-D sequence with ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path

from mgslam.cli.options import check_at_least


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "synth",
        help="synthesise a furnished Manhattan scene (RGB-D, semantics, GT poses, mesh, held-out views)",
        description="Ray-casts a procedurally furnished scene along a hand-held camera path and writes it in "
        "the common layout (rgb/, depth/, semantic/, groundtruth.txt, intrinsics.json) with scene/mesh.ply, "
        "scene/manhattan.json and heldout/. The output is identical for the same options and seed.",
    )
    parser.add_argument(
        "--preset",
        default="room",
        metavar="NAME",
        help="room (default), textureless, partial, loop, multiroom, two_rooms_same_layout, bare "
        "or bare_fast",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of every random choice (default: 0)")
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="output folder (replaced when it holds an earlier synthetic data set)",
    )
    add_synthesis_options(parser)
    parser.set_defaults(handler=run)


def add_synthesis_options(parser: argparse.ArgumentParser) -> None:
    """Options shared with ``mgslam demo``."""
    parser.add_argument("--frames", type=int, metavar="N", help="trajectory frames (default: the preset's)")
    parser.add_argument("--width", type=int, default=640, metavar="W", help="image width (default: 640)")
    parser.add_argument("--height", type=int, default=480, metavar="H", help="image height (default: 480)")
    parser.add_argument(
        "--noise",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="Kinect-like depth noise on the trajectory frames (default: on)",
    )
    parser.add_argument("--heldout", type=int, default=8, metavar="N", help="held-out views (default: 8)")
    parser.add_argument(
        "--write-threads",
        type=int,
        default=2,
        metavar="N",
        help="threads writing PNGs while frames render; 0 = write inline (default: 2)",
    )


def config_from_args(args: argparse.Namespace, preset: str, seed: int):
    from mgslam.datasets.synthetic import SynthConfig

    return SynthConfig(
        preset=preset,
        seed=seed,
        frames=args.frames,
        width=args.width,
        height=args.height,
        noise=args.noise,
        heldout_views=args.heldout,
        write_threads=args.write_threads,
    )


def synthesize_with_progress(config, out_dir: Path):
    """Runs :func:`~mgslam.datasets.synthetic.synthesize` with a tqdm bar; returns the summary."""
    from tqdm import tqdm

    from mgslam.datasets.synthetic import synthesize

    bar = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, unit="frame", desc=f"synth {config.preset}", leave=False)
        bar.update(done - bar.n)

    try:
        return synthesize(config, out_dir, progress=progress)
    finally:
        if bar is not None:
            bar.close()


def run(args: argparse.Namespace) -> int:
    from mgslam.io.output_folder import check_output_folder

    config = config_from_args(args, args.preset, check_at_least(args.seed, "--seed", 0))
    summary = synthesize_with_progress(config, check_output_folder(args.out))
    print(f"wrote {args.out}")
    print("\n".join(summary.lines()))
    return 0
