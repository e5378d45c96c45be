"""Checkpoint write and read time: the plain-array file against the pickle it replaced.

Builds a mapper state of the shape ``Mapper.state_dict()`` returns (``--gaussians`` Gaussians with
their two Adam moments, ``--keyframes`` keyframes of ``--width`` x ``--height`` colour, depth and
labels) and times, in the same process, alternating runs of

- ``npz``: :func:`mgslam.io.checkpoint_file.write_checkpoint` (atomic, fsync) and
  :func:`~mgslam.io.checkpoint_file.read_checkpoint` (no pickle), the current checkpoint;
- ``torch.save``: ``torch.save`` into an atomic write and ``torch.load(weights_only=False)``, the
  checkpoint before it (the baseline).

Prints the median of ``--repeats`` runs of each, their ratio and the file sizes, and writes
``benchmarks/results/checkpoint.json`` with the load average.

    .venv/bin/python benchmarks/checkpoint.py [--gaussians 200000] [--keyframes 30] [--repeats 5]
"""

from __future__ import annotations

import argparse
import io
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from _common import write_results
from mgslam.io.checkpoint_file import read_checkpoint, write_checkpoint
from mgslam.utils.atomic import atomic_write_bytes

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "checkpoint.json"
PARAM_WIDTHS = {
    "means": 3, "log_scales": 3, "quats_xyzw": 4, "opacity_logits": 1, "colors": 3, "semantics": 3
}


def mapper_state(n_gaussians: int, n_keyframes: int, width: int, height: int) -> dict:
    """A state of ``Mapper.state_dict()``'s shape and size, random contents."""
    rng = np.random.default_rng(0)
    params = {k: torch.randn(n_gaussians, w) for k, w in PARAM_WIDTHS.items()}
    keyframes = [
        {
            "kf_id": i,
            "rgb": rng.integers(0, 256, (height, width, 3), dtype=np.uint8),
            "depth_m": rng.uniform(0.5, 4.0, (height, width)).astype(np.float32),
            "semantics": rng.integers(0, 4, (height, width), dtype=np.uint8),
            "segments_px": rng.uniform(0, width, (40, 4)),
            "world_from_cam": np.eye(4),
        }
        for i in range(n_keyframes)
    ]
    return {
        "seed": 0,
        "generator": torch.Generator().manual_seed(0).get_state(),
        "map": {
            "params": params,
            "exp_avg": {k: torch.randn_like(v) for k, v in params.items()},
            "exp_avg_sq": {k: torch.rand_like(v) for k, v in params.items()},
            "adam_step": {k: torch.tensor(100.0) for k in params},
            "anchor_kf": torch.randint(0, n_keyframes, (n_gaussians,)),
            "birth_iter": torch.randint(0, 1000, (n_gaussians,)),
            "step_count": 1000,
            "scene_extent_m": 3.2,
            "semantic_dim": 3,
        },
        "keyframes": {"keyframes": keyframes},
    }


def time_npz(state: dict, path: Path) -> tuple[float, float]:
    start = time.perf_counter()
    write_checkpoint(path, {"n_messages": 10}, state)
    middle = time.perf_counter()
    read_checkpoint(path, tensor_from_array=torch.from_numpy)
    return middle - start, time.perf_counter() - middle


def time_torch(state: dict, path: Path) -> tuple[float, float]:
    start = time.perf_counter()
    buffer = io.BytesIO()
    torch.save(state, buffer)
    atomic_write_bytes(path, buffer.getvalue())
    middle = time.perf_counter()
    torch.load(path, weights_only=False)
    return middle - start, time.perf_counter() - middle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gaussians", type=int, default=200_000)
    parser.add_argument("--keyframes", type=int, default=30)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args()

    state = mapper_state(args.gaussians, args.keyframes, args.width, args.height)
    load_before = os.getloadavg()
    times: dict[str, list[tuple[float, float]]] = {"npz": [], "torch.save": []}
    sizes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):  # alternate, so load changes hit both alike
            for name, run in (("npz", time_npz), ("torch.save", time_torch)):
                path = Path(tmp) / f"{name}.bin"
                times[name].append(run(state, path))
                sizes[name] = path.stat().st_size
    rows = {}
    print(f"{'format':12s}{'write [s]':>11s}{'read [s]':>10s}{'size [MB]':>11s}")
    for name, samples in times.items():
        write_s = statistics.median(s[0] for s in samples)
        read_s = statistics.median(s[1] for s in samples)
        rows[name] = {"write_s": write_s, "read_s": read_s, "size_mb": sizes[name] / 1e6}
        print(f"{name:12s}{write_s:11.3f}{read_s:10.3f}{sizes[name] / 1e6:11.1f}")
    ratios = {
        "write_ratio_npz_over_torch": rows["npz"]["write_s"] / rows["torch.save"]["write_s"],
        "read_ratio_npz_over_torch": rows["npz"]["read_s"] / rows["torch.save"]["read_s"],
    }
    print(
        f"npz / torch.save: write x{ratios['write_ratio_npz_over_torch']:.2f}, "
        f"read x{ratios['read_ratio_npz_over_torch']:.2f}; load average {os.getloadavg()[0]:.1f}"
    )
    command = (
        f".venv/bin/python benchmarks/checkpoint.py --gaussians {args.gaussians} "
        f"--keyframes {args.keyframes} --width {args.width} --height {args.height} --repeats {args.repeats}"
    )
    write_results(args.output, command, load_before, {"results": rows, **ratios, "repeats": args.repeats})


if __name__ == "__main__":
    main()
