"""``mgslam info PATH``: detects a sequence's layout, checks it and prints what it holds."""

from __future__ import annotations

import argparse
from pathlib import Path

from mgslam.cli.bag_options import add_bag_arguments, bag_options
from mgslam.cli.run import add_strict_argument


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "info",
        help="detect and check an RGB-D sequence; print its frames, camera, depth range, ground truth",
        description="Detects the layout (common, TUM RGB-D, ICL-NUIM, Replica, ScanNet), checks the files "
        "and prints the frame count, resolution, intrinsics, distortion, depth scale and range, duration, "
        "and whether ground truth and semantics exist.",
    )
    parser.add_argument("path", type=Path, metavar="PATH", help="sequence folder or ROS bag")
    parser.add_argument(
        "--depth-scale", type=float, metavar="S", help="depth units per metre, overriding the format's value"
    )
    parser.add_argument("--sample", type=int, default=8, metavar="N", help="frames read for the depth range")
    add_strict_argument(parser)
    add_bag_arguments(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from mgslam.datasets import open_sequence
    from mgslam.datasets.realsense import is_realsense_uri
    from mgslam.datasets.summary import summarize
    from mgslam.errors import ConfigError

    if is_realsense_uri(args.path):
        raise ConfigError(f"{args.path}: mgslam info describes recorded sequences, not a live camera; "
                          "run it with: mgslam run realsense://[SERIAL] --max-frames N")
    sequence = open_sequence(
        args.path, depth_scale=args.depth_scale, strict=args.strict, bag=bag_options(args)
    )
    print(summarize(sequence, sample_frames=max(1, args.sample)).format())
    return 0
