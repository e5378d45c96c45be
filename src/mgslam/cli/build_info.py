"""``mgslam build-info``: what the native core was compiled with."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("build-info", help="show how the native core was built (SIMD, OpenMP)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from mgslam.ops.native import build_info

    for key, value in sorted(build_info().items()):
        print(f"{key:18s} {value}")
    return 0
