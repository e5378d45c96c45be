"""``mgslam mesh RUN_DIR``: extract mesh.ply from a finished run's Gaussian map (paper §III-D)."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from mgslam.config.mesh import MESH_METHODS


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "mesh",
        help="extract a triangle mesh (mesh.ply) from a run's Gaussian map",
        description="Reads RUN_DIR/map_completed.ply (else map.ply), keyframes.txt and structure.json when "
        "present, and writes RUN_DIR/mesh.ply (binary PLY with vertex normals and colours). sugar: flat "
        "Gaussians refined with the SDF and Manhattan floor-normal terms, then screened Poisson; tsdf: "
        "TSDF fusion of the map rendered at the keyframes (the baseline, also written as mesh_tsdf.ply "
        "beside a sugar mesh unless --no-baseline).",
    )
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="run folder written by `mgslam run`")
    parser.add_argument("--method", choices=MESH_METHODS, help="override the run config's mesh.method")
    parser.add_argument(
        "--data", type=Path, help="the dataset the run was made on (default: the one metrics.json names)"
    )
    parser.add_argument("--no-baseline", action="store_true", help="do not also write mesh_tsdf.ply")
    parser.set_defaults(handler=run)


def _dataset_path(run_dir: Path, data: Path | None) -> Path:
    from mgslam.errors import DatasetError

    if data is not None:
        return data
    metrics_path = run_dir / "metrics.json"
    try:
        recorded = json.loads(metrics_path.read_text(encoding="utf-8"))["run"]["dataset"]
    except (OSError, ValueError, KeyError, TypeError):
        raise DatasetError(
            f"{metrics_path}: does not name the run's dataset; give it with --data DATA"
        ) from None
    return Path(recorded)


def run(args: argparse.Namespace) -> int:
    from mgslam.config import load_yaml
    from mgslam.config.slam import SlamConfig
    from mgslam.datasets import open_sequence
    from mgslam.io.run_dir import RunDirectory
    from mgslam.mesh import build_meshes
    from mgslam.mesh.inputs import read_map

    run_dir = args.run_dir
    read_map(run_dir)  # a missing or empty map fails before anything else is read
    config_path = run_dir / "config.yaml"
    config = load_yaml(SlamConfig, config_path) if config_path.is_file() else SlamConfig()
    mesh_config = config.mesh
    if args.method:
        mesh_config = dataclasses.replace(mesh_config, method=args.method)
    if args.no_baseline:
        mesh_config = dataclasses.replace(mesh_config, write_baseline=False)
    camera = open_sequence(_dataset_path(run_dir, args.data)).camera
    results = build_meshes(
        run_dir, camera, mesh_config, background=config.mapping.background, seed=config.seed
    )
    for result in results.values():
        total = sum(v for v in result.timings_s.values())
        print(
            f"{result.method:5s} {result.path}: {result.mesh.n_vertices} vertices, "
            f"{result.mesh.n_triangles} triangles ({total:.1f} s)"
        )
    RunDirectory(run_dir).write_run_metrics({"mesh": {m: r.to_dict() for m, r in results.items()}})
    return 0
