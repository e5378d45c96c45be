"""``mgslam complete RUN_DIR``: structure completion of an existing run (map_completed.ply,
structure.json)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from mgslam.config.structure import COLOUR_METHODS


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "complete",
        help="fill the floor and ceiling of a run's map (Manhattan structure completion)",
        description="Reads map.ply, lines.txt and trajectory.txt of RUN_DIR, calibrates the Manhattan frame, "
        "fills the holes of the floor and ceiling with new Gaussians and writes map_completed.ply and "
        "structure.json. Bad input (no lines, no floor) changes nothing in RUN_DIR.",
    )
    parser.add_argument("run_dir", type=Path, help="a folder written by 'mgslam run'")
    parser.add_argument("--colours", choices=COLOUR_METHODS, help="colour model of the new Gaussians")
    parser.add_argument("--no-labels", action="store_true", help="find floor and ceiling from geometry only")
    parser.set_defaults(handler=complete)


def complete(args: argparse.Namespace) -> int:
    from mgslam.config import load_yaml
    from mgslam.config.slam import SlamConfig
    from mgslam.config.structure import StructureConfig
    from mgslam.errors import DatasetError
    from mgslam.io.run_dir import RunDirectory
    from mgslam.pipeline.structure_stage import complete_run

    if not (args.run_dir / "map.ply").is_file():
        raise DatasetError(f"{args.run_dir}: not a run folder with a map (no map.ply)")
    run_dir = RunDirectory(args.run_dir)
    config = (
        load_yaml(SlamConfig, run_dir.config).structure if run_dir.config.is_file() else StructureConfig()
    )
    if args.colours:
        config = dataclasses.replace(config, colour_method=args.colours)
    result = complete_run(run_dir, config, use_labels=not args.no_labels)
    by_surface = ", ".join(f"{s.plane.kind} {len(s.new_xy)}" for s in result.surfaces)
    print(f"{result.n_added} Gaussians added ({by_surface}); axes from {result.calibration.axes_source}")
    print(f"outputs in {run_dir.root}: map_completed.ply, structure.json")
    return 0
