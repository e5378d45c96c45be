"""Benchmark of the Gaussian rasteriser: native CPU forward and forward+backward vs the torch twin.

Scenes are Gaussian maps initialised the way mapping initialises them: back-projected from the
depth of three views of a synthetic room (six textured planes and two boxes, ray-cast here),
one flat Gaussian per sampled pixel with the scale of the pixel footprint, oriented along the
surface. The middle view is rendered. Prints a table and writes benchmarks/results/raster.json.

    .venv/bin/python benchmarks/raster.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from mgslam.ops.native import build_info, core
from mgslam.ops.raster import (
    bin_gaussians,
    force_simd_path,
    project_gaussians,
    rasterize_backward_native,
    rasterize_forward_native,
    simd_path,
    tile_fragments,
)
from mgslam.render import GaussianParams, render
from mgslam.types import Camera

ROOM_M = np.array([5.0, 4.0, 2.7])
BOXES_M = [((0.6, 2.6, 0.0), (1.6, 3.6, 0.8)), ((3.4, 0.4, 0.0), (4.2, 1.0, 1.9))]
RESULTS = Path(__file__).resolve().parent / "results" / "raster.json"


def _look(yaw_deg: float, position: np.ndarray) -> np.ndarray:
    """world_from_cam of an OpenCV camera at ``position`` looking along ``yaw`` (z-up world), 12° down."""
    yaw, pitch = math.radians(yaw_deg), math.radians(-12.0)
    forward = np.array([math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch), math.sin(pitch)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    out = np.eye(4)
    out[:3, :3] = np.stack([right, down, forward], axis=1)
    out[:3, 3] = position
    return out


def _raycast(camera: Camera, world_from_cam: np.ndarray):
    """Per-pixel hit points, normals and albedo of the room (all H×W×3, world frame)."""
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    rays_cam = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones_like(u)], -1)
    dirs = rays_cam @ world_from_cam[:3, :3].T
    origin = world_from_cam[:3, 3]
    best = np.full(u.shape, np.inf)
    normal = np.zeros((*u.shape, 3))
    for axis in range(3):  # the room's inside faces
        for bound, sign in ((0.0, 1.0), (ROOM_M[axis], -1.0)):
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (bound - origin[axis]) / dirs[..., axis]
            hit = (t > 0) & (t < best)
            best = np.where(hit, t, best)
            normal[hit] = np.eye(3)[axis] * sign
    for lo, hi in BOXES_M:  # slab test, outside faces
        lo, hi = np.asarray(lo), np.asarray(hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            t0, t1 = (lo - origin) / dirs, (hi - origin) / dirs
        t_near = np.minimum(t0, t1).max(-1)
        t_far = np.maximum(t0, t1).min(-1)
        hit = (t_near > 0) & (t_near < t_far) & (t_near < best)
        best = np.where(hit, t_near, best)
        face = np.argmax(np.minimum(t0, t1), axis=-1)
        n = -np.sign(np.take_along_axis(dirs, face[..., None], -1)) * np.eye(3)[face]
        normal[hit] = n[hit]
    points = origin + best[..., None] * dirs
    checker = (np.floor(points * 2.0).sum(-1) % 2)[..., None]
    base = 0.35 + 0.5 * np.abs(normal) @ np.diag([0.9, 0.6, 0.3]) + 0.1 * np.sin(points * 7.0)
    albedo = np.clip(base * (0.75 + 0.25 * checker), 0, 1)
    return points, normal, albedo


def _rotation_to_normal(normals: np.ndarray) -> np.ndarray:
    """Quaternions (xyzw) rotating the local z axis onto each normal."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, normals)
    w = 1.0 + normals @ z
    quat = np.concatenate([axis, w[:, None]], axis=1)
    flip = w < 1e-6
    quat[flip] = [1.0, 0.0, 0.0, 0.0]
    return quat / np.linalg.norm(quat, axis=1, keepdims=True)


def room_scene(n: int, camera: Camera, seed: int = 0) -> tuple[GaussianParams, np.ndarray]:
    """``n`` Gaussians back-projected from three views of the room; returns them and the middle view."""
    rng = np.random.default_rng(seed)
    position = np.array([2.2, 1.9, 1.5])
    views = [_look(yaw, position) for yaw in (-25.0, 20.0, 65.0)]
    per_view = n // len(views)
    stride = math.sqrt(camera.width * camera.height / per_view)
    chunks = []
    for k, world_from_cam in enumerate(views):
        count = per_view if k < len(views) - 1 else n - per_view * (len(views) - 1)
        points, normals, albedo = _raycast(camera, world_from_cam)
        pick = rng.choice(
            camera.width * camera.height, size=count, replace=count > camera.width * camera.height
        )
        p, nrm, col = points.reshape(-1, 3)[pick], normals.reshape(-1, 3)[pick], albedo.reshape(-1, 3)[pick]
        dist = np.linalg.norm(p - world_from_cam[:3, 3], axis=1)
        sigma = 0.5 * stride * dist / camera.fx * rng.uniform(0.7, 1.3, count)
        scales = np.stack([sigma, sigma * rng.uniform(0.6, 1.0, count), 0.05 * sigma], axis=1)
        chunks.append((p, scales, _rotation_to_normal(nrm), col, nrm))
    p, scales, quats, colors, normals = (np.concatenate(c) for c in zip(*chunks, strict=True))
    semantic = np.abs(normals)  # floor/ceiling vs the two wall families, as a 3-channel feature
    as_t = lambda a: torch.as_tensor(np.ascontiguousarray(a), dtype=torch.float32)  # noqa: E731
    gaussians = GaussianParams(
        means=as_t(p),
        log_scales=as_t(np.log(scales)),
        quats_xyzw=as_t(quats),
        opacity_logits=as_t(rng.normal(1.5, 0.7, n)),
        colors=as_t(colors),
        features=as_t(semantic),
    )
    return gaussians, views[1]


# Floating-point operations per Gaussian-pixel evaluation in the tile kernels, counted from
# csrc/raster/rasterize.cc for 7 channels (colour, 3 features, depth); an FMA counts as 2.
FLOP_PER_FRAGMENT = {"forward": 52, "backward": 95}
FLOP_PER_CYCLE_PER_CORE = {"avx512": 64, "avx2": 32}  # 2 FMA ports x 16 or 8 lanes x 2


def _cpu_ghz() -> float:
    """Nominal clock from /proc/cpuinfo (the KVM guest reports the host's base frequency)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("cpu MHz"):
                return float(line.split(":")[1]) / 1000.0
    except OSError:
        pass
    return 2.6


def _targets(camera: Camera, world_from_cam: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """The ray-cast albedo and depth of the rendered view: what a mapping loss compares against."""
    points, _, albedo = _raycast(camera, world_from_cam)
    depth = (points - world_from_cam[:3, 3]) @ world_from_cam[:3, 2]
    return torch.as_tensor(albedo, dtype=torch.float32), torch.as_tensor(depth, dtype=torch.float32)


def _median_ms(fn, repeats: int, clock=time.perf_counter) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = clock()
        fn()
        times.append(clock() - start)
    return 1000.0 * statistics.median(times)


def _leaves(g: GaussianParams) -> tuple[torch.Tensor, ...]:
    return (g.means, g.log_scales, g.quats_xyzw, g.opacity_logits, g.colors, g.features)


class _OneThread:
    """Runs the native core and torch on one thread (restored on exit)."""

    def __enter__(self):
        self.core_threads, self.torch_threads = core().get_num_threads(), torch.get_num_threads()
        core().set_num_threads(1)
        torch.set_num_threads(1)

    def __exit__(self, *exc):
        core().set_num_threads(self.core_threads)
        torch.set_num_threads(self.torch_threads)


def time_case(g: GaussianParams, camera: Camera, world_from_cam: np.ndarray, backend: str, repeats: int):
    """Timings (ms) of a forward render and of forward + backward of a mapping-style loss (L1 colour
    + 0.1 L1 depth against the ray-cast view, gradients for the map and the pose): medians of wall
    time with all threads, and medians of the CPU time of the same work on one thread (what other
    jobs on a shared machine disturb least)."""
    rgb, depth = _targets(camera, world_from_cam)

    def forward():
        with torch.no_grad():
            render(g, camera, world_from_cam, backend=backend)

    def forward_backward():
        out = render(
            g, camera, world_from_cam, pose_delta=torch.zeros(6, requires_grad=True), backend=backend
        )
        ((out.color - rgb).abs().mean() + 0.1 * (out.depth - depth).abs().mean()).backward()
        for t in _leaves(g):
            t.grad = None

    result = {"forward_ms": _median_ms(forward, repeats)}
    with _OneThread():
        result["forward_cpu_ms_1thread"] = _median_ms(forward, repeats, time.thread_time)
    for t in _leaves(g):
        t.requires_grad_(True)
    try:
        result["forward_backward_ms"] = _median_ms(forward_backward, repeats)
        with _OneThread():
            result["forward_backward_cpu_ms_1thread"] = _median_ms(
                forward_backward, repeats, time.thread_time
            )
    finally:
        for t in _leaves(g):
            t.requires_grad_(False)
    return result


def _stage_calls(g: GaussianParams, camera: Camera, world_from_cam: np.ndarray) -> dict:
    """The native stages of one render and its backward as zero-argument calls (shared inputs)."""
    from mgslam.render.render import camera_from_world_matrix

    view = camera_from_world_matrix(world_from_cam, None, torch.device("cpu")).float()
    intr = (camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height)
    size = (camera.width, camera.height)
    with torch.no_grad():
        m2d, conics, depths, radii = project_gaussians(g.means, g.log_scales, g.quats_xyzw, view, *intr, 0.01)
        opacities = torch.sigmoid(g.opacity_logits)
        channels = torch.cat([g.colors, g.features, depths[:, None]], 1).contiguous()
        background = torch.zeros(channels.shape[1])
        bins = bin_gaussians(m2d, conics, opacities, depths, radii, *size)
        image, trans, _, last, _ = rasterize_forward_native(
            m2d, conics, opacities, channels, background, bins, *size
        )
    saved = (m2d, conics, opacities, channels, background, trans, last)
    n = g.means.shape[0]
    grads = [torch.empty(n, 3), torch.empty(n, 3), torch.empty(n, 4), torch.empty(4, 4)]
    ones_n = torch.ones(n)
    return {
        "project": lambda: core().raster_project_forward(
            g.means, g.log_scales, g.quats_xyzw, view, *intr, 0.01, m2d, conics, depths, radii
        ),
        "bin": lambda: bin_gaussians(m2d, conics, opacities, depths, radii, *size),
        "tile forward": lambda: rasterize_forward_native(
            m2d, conics, opacities, channels, background, bins, *size
        ),
        "tile backward + reduction": lambda: rasterize_backward_native(
            saved, bins, *size, torch.ones_like(image), torch.ones_like(trans)
        ),
        "project backward": lambda: core().raster_project_backward(
            g.means, g.log_scales, g.quats_xyzw, view, *intr, radii, m2d, conics, ones_n, *grads
        ),
    }


def fragments(g: GaussianParams, camera: Camera, world_from_cam: np.ndarray) -> tuple[int, int]:
    """Gaussian-pixel evaluations of one native forward and one backward pass."""
    from mgslam.render.render import camera_from_world_matrix

    view = camera_from_world_matrix(world_from_cam, None, torch.device("cpu")).float()
    intr = (camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height)
    with torch.no_grad():
        m2d, conics, depths, radii = project_gaussians(g.means, g.log_scales, g.quats_xyzw, view, *intr, 0.01)
        channels = torch.cat([g.colors, g.features, depths[:, None]], 1)
        return tile_fragments(
            m2d, conics, torch.sigmoid(g.opacity_logits), channels, depths, radii, *intr[4:]
        )


def stage_times(g: GaussianParams, camera: Camera, world_from_cam: np.ndarray, repeats: int) -> dict:
    """Median 1-thread CPU time (ms) of each native stage of one render and its backward. What
    ``render`` spends besides (pose, concatenation, sigmoid, the loss, autograd) is the forward or
    forward+backward time minus the stages it contains, up to the noise of separate medians."""
    calls = _stage_calls(g, camera, world_from_cam)
    with _OneThread():
        return {name: _median_ms(call, repeats, time.thread_time) for name, call in calls.items()}


BASELINE_KERNEL = "tile kernels before issue #15 item 1 (commit e7b9b56)"


def baseline_row(path: Path) -> dict | None:
    """The old kernel's 640x480 100k figures, carried from run to run in ``path``: its stored
    ``baseline`` entry, else (first run after the change) the 640x480 100k row that file holds."""
    try:
        previous = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if previous.get("baseline"):
        return previous["baseline"]
    old = next((r for r in previous.get("rows", []) if r["width"] == 640 and r["gaussians"] == 100_000), None)
    if old is None:
        return None
    return dict(
        kernel=BASELINE_KERNEL,
        load_average_before=previous.get("load_average_before"),
        simd_path=previous.get("cpu", {}).get("simd_path"),
        **old,
    )


def camera_at(width: int) -> Camera:
    """The 640x480 benchmark camera, or the same camera scaled to ``width``."""
    full = Camera(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480)
    return full if width == 640 else full.scaled(width / 640)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats per case (median reported)")
    parser.add_argument("--quick", action="store_true", help="3 repeats, 10k and 100k only, no reference")
    args = parser.parse_args()
    repeats = 3 if args.quick else args.repeats
    sizes = (10_000, 100_000) if args.quick else (10_000, 100_000, 300_000)
    ghz, cores, path = _cpu_ghz(), os.cpu_count() or 1, simd_path()
    peak_gflops = cores * ghz * FLOP_PER_CYCLE_PER_CORE[path]
    load_before = os.getloadavg()
    print(
        f"raster benchmark: {cores} cores, SIMD path {path}, assumed FP32 peak {peak_gflops:.0f} GFLOP/s "
        f"({cores} x {ghz:.2f} GHz x {FLOP_PER_CYCLE_PER_CORE[path]} FLOP/cycle), "
        f"load average {load_before[0]:.1f}"
    )
    print(
        "wall = median wall time, all threads; 1t cpu = median CPU time of the same work on one thread; "
        "2-core est. = 1t cpu / 2"
    )
    print(
        f"{'size':>8} {'N':>7} | {'fwd wall':>8} {'1t cpu':>7} {'2c est':>7} | {'f+b wall':>8} {'1t cpu':>7} "
        f"{'2c est':>7} | {'Gfrag/s':>7} {'%peak':>6} (forward, 2-core est.)"
    )
    rows, scenes = [], {}
    for width in (640, 320):
        camera = camera_at(width)
        for n in sizes:
            g, world_from_cam = room_scene(n, camera, seed=0)
            scenes[(width, n)] = (g, world_from_cam, camera)
            fwd_frags, bwd_frags = fragments(g, camera, world_from_cam)
            t = time_case(g, camera, world_from_cam, "cpu", repeats)
            fwd_est_s = t["forward_cpu_ms_1thread"] / cores / 1000
            fb_est_s = t["forward_backward_cpu_ms_1thread"] / cores / 1000
            flop_fwd = fwd_frags * FLOP_PER_FRAGMENT["forward"]
            flop_fb = flop_fwd + bwd_frags * FLOP_PER_FRAGMENT["backward"]
            row = dict(
                width=camera.width,
                height=camera.height,
                gaussians=n,
                **t,
                forward_ms_2core_estimate=1000 * fwd_est_s,
                forward_backward_ms_2core_estimate=1000 * fb_est_s,
                forward_fragments=fwd_frags,
                backward_fragments=bwd_frags,
                forward_fragments_per_s=fwd_frags / fwd_est_s,
                forward_backward_fragments_per_s=(fwd_frags + bwd_frags) / fb_est_s,
                forward_peak_fraction=flop_fwd / fwd_est_s / (peak_gflops * 1e9),
                forward_backward_peak_fraction=flop_fb / fb_est_s / (peak_gflops * 1e9),
                forward_fragments_per_s_wall=fwd_frags / (t["forward_ms"] / 1000),
            )
            rows.append(row)
            print(
                f"{camera.width:>4}x{camera.height:<3} {n:>7} | {t['forward_ms']:>8.1f} "
                f"{t['forward_cpu_ms_1thread']:>7.1f} {1000 * fwd_est_s:>7.1f} | "
                f"{t['forward_backward_ms']:>8.1f} "
                f"{t['forward_backward_cpu_ms_1thread']:>7.1f} {1000 * fb_est_s:>7.1f} | "
                f"{row['forward_fragments_per_s'] / 1e9:>7.2f} {100 * row['forward_peak_fraction']:>6.1f}"
            )

    # Where the time goes: per-stage 1-thread CPU time of the 640x480 100k case.
    g, world_from_cam, camera = scenes[(640, 100_000)]
    row = next(r for r in rows if r["width"] == 640 and r["gaussians"] == 100_000)
    stages = stage_times(g, camera, world_from_cam, repeats)
    print("stages, 640x480 100k, median 1-thread CPU ms:")
    for name, ms in stages.items():
        print(f"  {name:30s} {ms:6.1f}")
    native_forward = stages["project"] + stages["bin"] + stages["tile forward"]
    print(
        f"  native stages of the forward {native_forward:.1f} of {row['forward_cpu_ms_1thread']:.1f}; "
        f"of forward+backward {sum(stages.values()):.1f} of {row['forward_backward_cpu_ms_1thread']:.1f} "
        "(the rest: torch around the native ops)"
    )
    baseline = baseline_row(RESULTS)
    if baseline is not None:
        keys = ("forward_cpu_ms_1thread", "forward_backward_cpu_ms_1thread")
        keys += ("forward_ms", "forward_backward_ms")
        for key in keys:
            print(
                f"vs stored baseline ({baseline['kernel']}, load {baseline['load_average_before'][0]:.1f}): "
                f"{key} {baseline[key]:.1f} -> {row[key]:.1f} ms ({baseline[key] / row[key]:.2f}x)"
            )

    # Does the AVX-512 path pay? The 640x480 100k scene through both kernels.
    simd = {}
    for forced in ("avx2", "avx512") if path == "avx512" else ("avx2",):
        force_simd_path(forced)
        try:
            simd[forced] = time_case(g, camera, world_from_cam, "cpu", repeats)
        finally:
            force_simd_path("")
        v = simd[forced]
        print(
            f"SIMD {forced:6s} 640x480 100k: forward {v['forward_ms']:.1f} ms wall / "
            f"{v['forward_cpu_ms_1thread']:.1f} ms 1-thread cpu, forward+backward "
            f"{v['forward_backward_ms']:.1f} ms wall / "
            f"{v['forward_backward_cpu_ms_1thread']:.1f} ms 1-thread cpu"
        )

    reference = None
    if not args.quick:
        # The torch twin on the largest of our scenes it renders in reasonable time and memory.
        g, world_from_cam, camera = scenes[(640, 10_000)]
        ref = time_case(g, camera, world_from_cam, "torch", 1)
        cpu_row = next(r for r in rows if r["width"] == 640 and r["gaussians"] == 10_000)
        reference = dict(width=640, height=480, gaussians=10_000, torch=ref)
        for key in (
            "forward_ms",
            "forward_cpu_ms_1thread",
            "forward_backward_ms",
            "forward_backward_cpu_ms_1thread",
        ):
            reference[f"speedup_{key}"] = ref[key] / cpu_row[key]
        print(
            f"torch reference 640x480 10k: forward {ref['forward_ms']:.0f} ms wall "
            f"({reference['speedup_forward_ms']:.0f}x the cpu backend; "
            f"{reference['speedup_forward_cpu_ms_1thread']:.0f}x on one thread), forward+backward "
            f"{ref['forward_backward_ms']:.0f} ms ({reference['speedup_forward_backward_ms']:.0f}x; "
            f"{reference['speedup_forward_backward_cpu_ms_1thread']:.0f}x on one thread)"
        )

    load_after = os.getloadavg()
    print(f"load average after: {load_after[0]:.1f} (the machine is shared: wall times are noisy)")
    result = dict(
        benchmark="raster",
        scene="Gaussians back-projected from three ray-cast views of a synthetic room; middle view rendered",
        cpu=dict(
            cores=cores,
            ghz=ghz,
            simd_path=path,
            flop_per_cycle_per_core=FLOP_PER_CYCLE_PER_CORE[path],
            assumed_peak_gflops=peak_gflops,
            flop_per_fragment=FLOP_PER_FRAGMENT,
        ),
        build_info=build_info(),
        platform=platform.platform(),
        repeats=repeats,
        load_average_before=load_before,
        load_average_after=load_after,
        rows=rows,
        stages_640x480_100k_cpu_ms_1thread=stages,
        simd_paths_640x480_100k=simd,
        torch_reference=reference,
    )
    result["baseline"] = baseline_row(RESULTS)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    tmp = RESULTS.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    tmp.replace(RESULTS)
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
