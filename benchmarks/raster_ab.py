"""Same-process A/B of the tile kernels: csrc/raster/rasterize.cc of a base revision against the
working tree's, on the 640x480 benchmark scene of benchmarks/raster.py, for each SIMD path.

Both kernels are compiled with g++ into one small harness (the base one in a renamed namespace) and
run interleaved on one thread; each figure is the minimum over the rounds of the thread CPU time,
which a shared machine disturbs least. The harness also checks that both kernels give bitwise the
same image, transmittance, counters and gradients. Prints a table and writes
benchmarks/results/raster_ab.json.

    .venv/bin/python benchmarks/raster_ab.py [--base e7b9b56] [--rounds 20]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

from _common import write_results
from mgslam.ops.raster import project_gaussians
from mgslam.render.render import camera_from_world_matrix
from raster import camera_at, room_scene

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "raster_ab.json"
FLAGS = ["-O3", "-march=x86-64-v3", "-fopenmp", "-fno-math-errno", "-std=c++17", "-w"]
SOURCES = ("raster/raster.h", "raster/simd.h", "raster/rasterize.cc")

HARNESS = Path(__file__).resolve().parent / "raster_ab_harness.cc"


def dump_scene(path: Path, n: int) -> None:
    """Projected Gaussians of the 640x480 room scene and seeded random output gradients, as raw arrays."""
    camera = camera_at(640)
    g, world_from_cam = room_scene(n, camera, seed=0)
    view = camera_from_world_matrix(world_from_cam, None, torch.device("cpu")).float()
    intr = (camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height)
    with torch.no_grad():
        m2d, conics, depths, radii = project_gaussians(g.means, g.log_scales, g.quats_xyzw, view, *intr, 0.01)
        channels = torch.cat([g.colors, g.features, depths[:, None]], 1)
    nc = channels.shape[1]
    gen = torch.Generator().manual_seed(1)
    grad_image = torch.randn(camera.height, camera.width, nc, generator=gen)
    grad_t = torch.randn(camera.height, camera.width, generator=gen)
    with open(path, "wb") as f:
        np.array([n, camera.width, camera.height, nc], np.int64).tofile(f)
        for t in (m2d, conics, torch.sigmoid(g.opacity_logits), depths, channels, grad_image, grad_t):
            t.numpy().astype(np.float32).tofile(f)
        radii.numpy().astype(np.int32).tofile(f)


def build(tmp: Path, base: str) -> Path:
    """The harness binary: the base revision's rasterize.cc (namespace mgslam_base) and the tree's."""
    base_dir = tmp / "base"
    for rel in SOURCES:
        text = subprocess.run(
            ["git", "-C", str(REPO), "show", f"{base}:csrc/{rel}"], capture_output=True, text=True, check=True
        ).stdout
        (base_dir / rel).parent.mkdir(parents=True, exist_ok=True)
        (base_dir / rel).write_text(text)
    jobs = [
        ([f"-I{base_dir}", "-Dmgslam=mgslam_base", str(base_dir / "raster/rasterize.cc")], "base.o"),
        ([f"-I{REPO / 'csrc'}", str(REPO / "csrc/raster/rasterize.cc")], "new.o"),
        ([f"-I{REPO / 'csrc'}", str(REPO / "csrc/raster/bin.cc")], "bin.o"),
        ([f"-I{REPO / 'csrc'}", str(HARNESS)], "harness.o"),
    ]
    procs = [subprocess.Popen(["g++", *FLAGS, *args, "-c", "-o", str(tmp / o)]) for args, o in jobs]
    if any(p.wait() for p in procs):
        raise SystemExit("raster_ab: compiling the harness failed (see the g++ messages above)")
    objs = [str(tmp / o) for _, o in jobs]
    exe = tmp / "raster_ab"
    subprocess.run(["g++", *FLAGS, *objs, "-o", str(exe)], check=True)
    return exe


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="e7b9b56", help="git revision of the old kernel")
    parser.add_argument("--rounds", type=int, default=20, help="interleaved rounds (minimum reported)")
    parser.add_argument("--gaussians", type=int, default=100_000)
    args = parser.parse_args()
    if shutil.which("g++") is None:
        raise SystemExit("raster_ab: needs g++ on PATH to build the A/B harness")
    paths = ["avx2"] + (["avx512"] if "avx512f" in Path("/proc/cpuinfo").read_text() else [])
    load_before = os.getloadavg()
    rows = {}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        dump_scene(tmp / "scene.bin", args.gaussians)
        exe = build(tmp, args.base)
        for path in paths:
            run = subprocess.run(
                [str(exe), str(tmp / "scene.bin"), str(args.rounds), path],
                capture_output=True, text=True, check=True, env={**os.environ, "OMP_NUM_THREADS": "1"},
            )  # fmt: skip
            rows[path] = json.loads(run.stdout)
    print(
        f"tile kernels, {args.base} vs working tree, 640x480 {args.gaussians} Gaussians, 1 thread, "
        f"min of {args.rounds} interleaved rounds (CPU ms), "
        f"load {load_before[0]:.1f} -> {os.getloadavg()[0]:.1f}"
    )
    head = f"{'fwd base':>8} {'fwd new':>8} {'ratio':>6} | {'bwd base':>8} {'bwd new':>8} {'ratio':>6}"
    print(f"{'path':>6} | {head} | identical")
    for path, r in rows.items():
        b, n = r["base"], r["new"]
        r["forward_ratio"] = n["forward_ms"] / b["forward_ms"]
        r["backward_ratio"] = n["backward_ms"] / b["backward_ms"]
        print(
            f"{path:>6} | {b['forward_ms']:8.2f} {n['forward_ms']:8.2f} {r['forward_ratio']:6.3f} | "
            f"{b['backward_ms']:8.2f} {n['backward_ms']:8.2f} {r['backward_ratio']:6.3f} | "
            f"{r['bitwise_identical']}"
        )
    write_results(
        RESULTS,
        "benchmarks/raster_ab.py " + " ".join(sys.argv[1:]),
        load_before,
        dict(base_revision=args.base, gaussians=args.gaussians, rounds=args.rounds, paths=rows),
    )


if __name__ == "__main__":
    main()
