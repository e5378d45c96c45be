"""A tiny finished run whose renders are known exactly, for the run-evaluation and report tests.

The scene is a wall of opaque Gaussians (random colours) at z = 2.5 m. The dataset's frames are
renders of that wall at the ground-truth poses (colour rounded to uint8, depth stored at 1/5000 m),
with held-out views between them. The run's estimate lives in another world frame
(``EST_FROM_GT``): its trajectory is ``EST_FROM_GT @ gt`` and its map the wall moved by the same
transform, so rendering the map at an estimated pose reproduces the captured frame, and a
held-out view is reproduced only when its ground-truth pose is mapped into the estimate's frame.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation
from tests.unit.datasets.writers import write_lists, write_rgb

from mgslam.geometry import exp_se3
from mgslam.io.images import write_depth_png
from mgslam.io.ply_gaussians import GaussianArrays, rgb_to_sh_dc, write_gaussian_ply
from mgslam.io.run_dir import RunDirectory
from mgslam.io.trajectory import write_tum_trajectory
from mgslam.render import GaussianParams, render
from mgslam.types import Camera

CAMERA = Camera(48.0, 48.0, 31.5, 23.5, 64, 48)
N_FRAMES = 12
#: Keyframes: with every 5th frame sampled (0, 5, 10), 0 and 5 are training views, 10 a non-keyframe,
#: and 7 and 11 keyframes outside the sample.
KEYFRAMES = (0, 5, 7, 11)
N_HELDOUT = 3
DEPTH_SCALE = 5000.0
EST_FROM_GT = exp_se3(np.array([0.4, -0.2, 1.0, 0.3, -0.5, 0.2]))


def wall(seed: int = 0) -> GaussianParams:
    """Gaussians on a 0.2 m grid over the plane z = 2.5 m, x in [-2.4, 2.4], y in [-1.8, 1.8]."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.arange(-2.4, 2.41, 0.2), np.arange(-1.8, 1.81, 0.2))
    means = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, 2.5)])
    n = len(means)
    return GaussianParams(
        means=torch.tensor(means, dtype=torch.float32),
        log_scales=torch.tensor(np.log([[0.13, 0.13, 0.02]] * n), dtype=torch.float32),
        quats_xyzw=torch.tensor([[0.0, 0.0, 0.0, 1.0]] * n),
        opacity_logits=torch.full((n,), 6.0),
        colors=torch.tensor(rng.uniform(0.05, 0.95, (n, 3)), dtype=torch.float32),
    )


def moved(gaussians: GaussianParams, b_from_a: np.ndarray) -> GaussianParams:
    """The same Gaussians with means and rotations moved by the rigid ``b_from_a``."""
    rotation = Rotation.from_matrix(b_from_a[:3, :3])
    means = gaussians.means.double().numpy() @ b_from_a[:3, :3].T + b_from_a[:3, 3]
    quats = (rotation * Rotation.from_quat(gaussians.quats_xyzw.double().numpy())).as_quat()
    return GaussianParams(
        means=torch.tensor(means, dtype=torch.float32),
        log_scales=gaussians.log_scales.clone(),
        quats_xyzw=torch.tensor(quats, dtype=torch.float32),
        opacity_logits=gaussians.opacity_logits.clone(),
        colors=gaussians.colors.clone(),
    )


def gt_poses(n: int, phase: float = 0.0) -> np.ndarray:
    """A camera sliding along x (±0.3 m) and turning a little, looking at the wall."""
    s = np.linspace(-1, 1, n) + phase
    return np.stack([exp_se3(np.array([0.3 * v, 0.05 * v, 0.1 * v * v, 0.02 * v, 0.08 * v, 0.0])) for v in s])


def _write_frames(root: Path, gaussians: GaussianParams, poses: np.ndarray, stamps: np.ndarray) -> None:
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    write_lists(root, stamps, "rgb", ".png", "rgb")
    write_lists(root, stamps, "depth", ".png", "depth")
    for i, pose in enumerate(poses):
        with torch.no_grad():
            out = render(gaussians, CAMERA, pose)
        rgb = np.round(out.color.clamp(0, 1).numpy() * 255).astype(np.uint8)
        write_rgb(root / "rgb" / f"{i:06d}.png", rgb)
        write_depth_png(root / "depth" / f"{i:06d}.png", out.expected_depth().numpy(), DEPTH_SCALE)
    write_tum_trajectory(root / "groundtruth.txt", stamps, poses)
    intrinsics = {
        "fx": CAMERA.fx,
        "fy": CAMERA.fy,
        "cx": CAMERA.cx,
        "cy": CAMERA.cy,
        "width": CAMERA.width,
        "height": CAMERA.height,
        "depth_scale": DEPTH_SCALE,
        "distortion": [0, 0, 0, 0, 0],
    }
    (root / "intrinsics.json").write_text(json.dumps(intrinsics))


def write_dataset(root: Path, *, heldout: bool = True) -> Path:
    """The common-layout sequence of the wall (``N_FRAMES`` frames at 30 Hz) with ``heldout/``."""
    scene = wall()
    _write_frames(root, scene, gt_poses(N_FRAMES), np.arange(N_FRAMES) / 30.0)
    if heldout:
        _write_frames(root / "heldout", scene, gt_poses(N_HELDOUT, phase=0.07), 100.0 + np.arange(N_HELDOUT))
    return root


def write_run(
    root: Path, *, est_from_gt: np.ndarray = EST_FROM_GT, non_keyframe_offset_m: float = 0.0
) -> Path:
    """A run folder on :func:`write_dataset`'s sequence: trajectory, keyframes, map.ply, metrics.json
    (run figures and timings).

    Args:
        est_from_gt: the estimate's world frame relative to the ground truth's.
        non_keyframe_offset_m: x offset added to the trajectory poses of non-keyframes (keyframes
            keep their exact poses).
    """
    stamps = np.arange(N_FRAMES) / 30.0
    est = est_from_gt @ gt_poses(N_FRAMES)
    trajectory = est.copy()
    others = [i for i in range(N_FRAMES) if i not in KEYFRAMES]
    trajectory[others] = trajectory[others] @ exp_se3(np.array([non_keyframe_offset_m, 0, 0, 0, 0, 0]))
    run = RunDirectory(root)
    run.write_trajectory(stamps, trajectory, ["tracking"] * N_FRAMES)
    run.write_keyframes(stamps[list(KEYFRAMES)], est[list(KEYFRAMES)])
    scene = moved(wall(), est_from_gt)
    n = len(scene)
    arrays = GaussianArrays(
        means=scene.means.numpy(),
        log_scales=scene.log_scales.numpy(),
        quats_xyzw=scene.quats_xyzw.numpy(),
        opacity_logits=scene.opacity_logits.numpy(),
        sh_dc=rgb_to_sh_dc(scene.colors.numpy()),
        semantics=np.zeros((n, 3), np.float32),
        anchor_kf=np.zeros(n, np.int32),
    )
    write_gaussian_ply(run.map_ply, arrays)
    timing = {"count": 12, "mean_ms": 21.5, "median_ms": 20.0, "p95_ms": 30.1, "total_ms": 258.0}
    run.write_run_metrics(  # the shape SlamSystem writes
        {
            "run": {
                "n_frames": N_FRAMES,
                "n_keyframes": len(KEYFRAMES),
                "tracking_fps": 3.2,
                "complete": True,
            },
            "timings_ms": {"tracking": {"features": timing, "pose": {**timing, "mean_ms": 950.0}}},
            "mapping": {"map_size_mb": 0.05, "ms_per_keyframe": 123.4, "refine": {"iters": 10}},
        }
    )
    return root
