"""Benchmark of the mapping backend: time per iteration and per keyframe, PSNR and depth error reached.

Maps keyframes of a ../shared/data sequence (or ``--data DIR``) with its ground-truth poses, or
those of ``--poses FILE`` (every ``--kf-every``-th frame of the first ``--frames``), runs the final
refinement, then renders every keyframe ("training views"), every 5th other frame
("non-keyframes") and the ``heldout/`` views when the folder has them, at the mapping resolution
and at full resolution. Also times one mapping iteration (render + loss + backward) of the final map with
the native ``cpu`` renderer against the pure-PyTorch reference in the same process, and (unless
``--quick``) sweeps the opacity pruning threshold. ``--keyframes FILE`` maps exactly the frames a
TUM file lists instead (a run's ``keyframes.txt``: the frames that run mapped, here at the
ground-truth poses, which separates map quality from tracking error). Prints tables, writes
benchmarks/results/mapping.json.

    .venv/bin/python benchmarks/mapping.py [--quick] [--sequence icl_office_kt0] [--preset cpu]
        [--frames 100] [--kf-every 10] [--keyframes FILE] [--set name=value ...] [--data DIR] [--poses FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from mgslam.config import config_to_dict
from mgslam.config.mapping import MAPPING_PRESETS, MappingConfig
from mgslam.datasets import open_sequence
from mgslam.eval.image import depth_l1_cm, psnr
from mgslam.io.association import associate_timestamps
from mgslam.io.trajectory import read_tum_trajectory
from mgslam.mapping import Mapper
from mgslam.mapping.keyframe_window import resize_depth
from mgslam.mapping.losses import mapping_loss
from mgslam.render import render

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "mapping.json"
DATA = Path(os.environ.get("MGSLAM_SHARED_DATA", REPO.parent / "shared" / "data"))
PRUNE_SWEEP = (0.6, 0.3, 0.1, 0.005)


def parse_overrides(items: list[str]) -> dict:
    """``name=value`` strings → typed MappingConfig overrides."""
    types = {f.name: f.type for f in dataclasses.fields(MappingConfig)}
    out = {}
    for item in items:
        name, _, value = item.partition("=")
        if name not in types:
            sys.exit(f"--set: unknown MappingConfig field {name!r}")
        kind = str(types[name])
        out[name] = (
            value.lower() in ("1", "true", "yes")
            if kind == "bool"
            else int(value)
            if kind == "int"
            else float(value)
            if kind == "float"
            else value
        )
    return out


def evaluate(mapper: Mapper, sequence, indices: list[int]) -> dict:
    """Mean PSNR (dB) and depth L1 (cm, expected depth) at mapping and at full resolution."""
    cam = mapper.map_camera
    scores = {"psnr_map_db": [], "depth_l1_map_cm": [], "psnr_full_db": [], "depth_l1_full_cm": []}
    for i in indices:
        frame = sequence[i]
        small_rgb = cv2.resize(frame.rgb, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
        small_depth = resize_depth(frame.depth, cam.width, cam.height)
        for suffix, camera, rgb, depth in (
            ("map", cam, small_rgb, small_depth),
            ("full", mapper.camera, frame.rgb, frame.depth),
        ):
            out = mapper.render_view(frame.world_from_cam, camera)
            scores[f"psnr_{suffix}_db"].append(psnr(out.color.clamp(0, 1).numpy(), rgb))
            scores[f"depth_l1_{suffix}_cm"].append(depth_l1_cm(out.expected_depth().detach().numpy(), depth))
    return {k: float(np.mean(v)) for k, v in scores.items()} | {"n_views": len(indices)}


class PosedSequence:
    """A sequence whose frames carry poses from a TUM file (matched by timestamp within 0.02 s)."""

    def __init__(self, sequence, poses_path: Path) -> None:
        timestamps, poses = read_tum_trajectory(poses_path)
        frame_idx, pose_idx = associate_timestamps(sequence.timestamps, timestamps)
        self.camera = sequence.camera
        self._sequence = sequence
        self._poses = {int(i): poses[j] for i, j in zip(frame_idx, pose_idx, strict=True)}
        if len(self._poses) < len(sequence):
            sys.exit(f"--poses {poses_path}: only {len(self._poses)} of {len(sequence)} frames have a pose")

    def __len__(self) -> int:
        return len(self._sequence)

    def __getitem__(self, index: int):
        return dataclasses.replace(self._sequence[index], world_from_cam=self._poses[index])


def run_mapping(sequence, config: MappingConfig, keyframes: list[int], others: list[int], seed: int) -> dict:
    mapper = Mapper(sequence.camera, config, seed=seed)
    kf_ms, iter_ms, stats = [], [], None
    start = time.perf_counter()
    for i in keyframes:
        frame = sequence[i]
        stats = mapper.add_keyframe(i, frame, frame.world_from_cam)
        kf_ms.append(stats["ms"])
        iter_ms.append(stats["ms_per_iter"])
    mapping_s = time.perf_counter() - start
    refine = mapper.refine()
    total_s = time.perf_counter() - start
    return {
        "mapper": mapper,
        "n_keyframes": len(keyframes),
        "n_gaussians": len(mapper.gaussian_map),
        "map_mb": mapper.map_nbytes() / 1e6,
        "keyframe_ms_median": statistics.median(kf_ms),
        "iter_ms_median": statistics.median(iter_ms[1:] or iter_ms),
        "refine_iter_ms": refine.get("ms_per_iter", 0.0),
        "mapping_s": mapping_s,
        "total_s": total_s,
        "last_keyframe": {k: v for k, v in (stats or {}).items() if isinstance(v, (int, float))},
        "train": evaluate(mapper, sequence, keyframes),
        "non_keyframes": evaluate(mapper, sequence, others) if others else None,
    }


def time_iteration(mapper: Mapper, sequence, kf_id: int, backend: str, repeats: int) -> float:
    """Median ms of one mapping iteration (render, loss, backward) of the final map with ``backend``."""
    kf = mapper.keyframes[kf_id]
    target = kf.targets(mapper.config, mapper.map_camera.width, mapper.map_camera.height)
    gmap = mapper.gaussian_map
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        out = render(
            mapper.render_params(),
            mapper.map_camera,
            kf.world_from_cam,
            background=mapper.config.background,
            backend=backend,
        )
        loss, _ = mapping_loss(out, target, mapper.config)
        gmap.zero_grad()
        loss.backward()
        samples.append((time.perf_counter() - start) * 1e3)
    gmap.zero_grad()
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="short segment, no pruning sweep")
    parser.add_argument("--sequence", default="icl_office_kt0", help="a folder of ../shared/data")
    parser.add_argument("--data", type=Path, default=None, help="any sequence folder (overrides --sequence); "
                        "its heldout/ views are evaluated too")
    parser.add_argument("--preset", default="cpu", choices=sorted(MAPPING_PRESETS))
    parser.add_argument("--frames", type=int, default=None, help="first N frames (default 100, quick 40)")
    parser.add_argument("--kf-every", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE", help="MappingConfig overrides")
    parser.add_argument("--no-sweep", action="store_true", help="skip the pruning-threshold sweep")
    parser.add_argument("--poses", type=Path, default=None, help="TUM trajectory to use instead of the GT")
    parser.add_argument("--keyframes", type=Path, default=None,
                        help="map the frames this TUM file lists (e.g. a run's keyframes.txt) instead of "
                        "every --kf-every-th of the first --frames")
    parser.add_argument("--output", type=Path, default=RESULTS)
    parser.add_argument("--save-ply", type=Path, default=None, help="also write the final map here")
    args = parser.parse_args()
    torch.set_num_threads(os.cpu_count() or 1)

    path = args.data or DATA / args.sequence
    if not path.is_dir():
        sys.exit(f"benchmark needs {path} (../shared/data); not found")
    sequence = open_sequence(path)
    if args.keyframes:
        frame_idx, _ = associate_timestamps(sequence.timestamps, read_tum_trajectory(args.keyframes)[0])
        keyframes = sorted(int(i) for i in frame_idx)
        if not keyframes:
            sys.exit(f"--keyframes {args.keyframes}: no timestamp matches a frame of {path}")
        n_frames = keyframes[-1] + 1
    else:
        n_frames = min(args.frames or (40 if args.quick else 100), len(sequence))
        keyframes = list(range(0, n_frames, args.kf_every))
    if args.poses:
        sequence = PosedSequence(sequence, args.poses)
    others = [i for i in range(0, n_frames, 5) if i not in keyframes]
    overrides = parse_overrides(args.set)
    if args.quick:
        overrides.setdefault("refine_iters", 100)
    config = dataclasses.replace(MAPPING_PRESETS[args.preset], **overrides)
    load_before = os.getloadavg()

    main_run = run_mapping(sequence, config, keyframes, others, args.seed)
    mapper = main_run.pop("mapper")
    if args.save_ply:
        mapper.save_ply(args.save_ply)
    if (path / "heldout").is_dir():
        heldout = open_sequence(path / "heldout")
        main_run["heldout"] = evaluate(mapper, heldout, list(range(len(heldout))))
    kf_id = keyframes[len(keyframes) // 2]
    cpu_ms = time_iteration(mapper, sequence, kf_id, "cpu", repeats=5)
    torch_ms = time_iteration(mapper, sequence, kf_id, "torch", repeats=1 if args.quick else 2)

    sweep = []
    if not (args.quick or args.no_sweep):
        for threshold in PRUNE_SWEEP:
            run = run_mapping(
                sequence, dataclasses.replace(config, prune_opacity=threshold), keyframes, others, args.seed
            )
            run.pop("mapper")
            sweep.append({"prune_opacity": threshold, **run})

    cam = mapper.map_camera
    print(
        f"mapping benchmark: {path.name}, frames 0-{n_frames - 1}, {len(keyframes)} keyframes "
        f"({args.keyframes.name if args.keyframes else f'every {args.kf_every}'}), "
        f"preset {args.preset} {overrides or ''}, mapping at {cam.width}x{cam.height}, "
        f"{'poses ' + args.poses.name if args.poses else 'ground-truth poses'}; "
        f"load average {load_before[0]:.1f} (2-core machine, shared)"
    )
    print(f"{'':>24} {'PSNR map':>9} {'PSNR full':>9} {'depth map':>9} {'depth full':>10}")
    for name in ("train", "non_keyframes", "heldout"):
        r = main_run.get(name)
        if r:
            print(
                f"{name:>24} {r['psnr_map_db']:8.2f}dB {r['psnr_full_db']:8.2f}dB "
                f"{r['depth_l1_map_cm']:7.2f}cm {r['depth_l1_full_cm']:8.2f}cm"
            )
    print(
        f"ms per mapping iteration (median over keyframes): {main_run['iter_ms_median']:.1f}; per keyframe "
        f"({config.iters_per_keyframe} iterations + insertion): {main_run['keyframe_ms_median']:.0f} ms; "
        f"refinement {config.refine_iters} iterations at {main_run['refine_iter_ms']:.1f} ms each"
    )
    print(
        f"whole run {main_run['total_s']:.1f} s; {main_run['n_gaussians']} Gaussians, "
        f"{main_run['map_mb']:.2f} MB"
    )
    print(
        f"one iteration on the final map: cpu {cpu_ms:.1f} ms, torch reference {torch_ms:.1f} ms "
        f"-> cpu is {torch_ms / cpu_ms:.1f}x faster"
    )
    if sweep:
        print("pruning sweep (PSNR dB at mapping / full resolution):")
        print(f"{'prune_opacity':>14} {'train PSNR':>14} {'non-kf PSNR':>14} {'Gaussians':>9} {'time s':>7}")
        nan = {"psnr_map_db": float("nan"), "psnr_full_db": float("nan")}
        for row in sweep:
            train, non = row["train"], row["non_keyframes"] or nan
            print(
                f"{row['prune_opacity']:>14} {train['psnr_map_db']:8.2f}/{train['psnr_full_db']:5.2f} "
                f"{non['psnr_map_db']:8.2f}/{non['psnr_full_db']:5.2f} {row['n_gaussians']:>9} "
                f"{row['total_s']:7.1f}"
            )

    result = {
        "sequence": str(args.data) if args.data else args.sequence,
        "frames": n_frames,
        "keyframes": keyframes,
        "preset": args.preset,
        "overrides": overrides,
        "config": config_to_dict(config),
        "mapping_resolution": [cam.width, cam.height],
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        **main_run,
        "iteration_ms_cpu": cpu_ms,
        "iteration_ms_torch_reference": torch_ms,
        "cpu_speedup_vs_torch": torch_ms / cpu_ms,
        "prune_sweep": sweep,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.output.relative_to(REPO) if args.output.is_relative_to(REPO) else args.output}")


if __name__ == "__main__":
    main()
