"""Tiny data sets written into tmp_path by the dataset and ``mgslam info`` tests (32x24 frames).

The scene is a fronto-parallel-ish plane, so depth is smooth and plausible (1-3 m); colours are
random. Poses are a short sideways walk.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from mgslam.geometry import exp_se3, invert
from mgslam.io.images import write_depth_png
from mgslam.io.trajectory import write_tum_trajectory
from mgslam.types import Camera

WIDTH, HEIGHT = 32, 24
CAMERA = Camera(30.0, 30.0, 15.5, 11.5, WIDTH, HEIGHT)


def plane_depth(world_from_cam: np.ndarray, camera: Camera = CAMERA) -> np.ndarray:
    """Depth (m) of the plane z_world = 2 + 0.2 x_world seen by ``camera`` at ``world_from_cam``."""
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    rays = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones_like(u)], -1)
    R, t = world_from_cam[:3, :3], world_from_cam[:3, 3]
    d = rays @ R.T  # ray directions in world
    normal, offset = np.array([-0.2, 0.0, 1.0]), 2.0  # n . x = offset
    s = (offset - normal @ t) / (d @ normal)
    return s.astype(np.float32)  # rays have z = 1 in the camera, so s is the depth


def poses(n: int) -> np.ndarray:
    return np.stack([exp_se3(np.array([0.03 * i, 0.01 * i, 0.0, 0.0, 0.02 * i, 0.0])) for i in range(n)])


def random_rgb(rng: np.random.Generator, camera: Camera = CAMERA) -> np.ndarray:
    return rng.integers(0, 256, (camera.height, camera.width, 3), dtype=np.uint8)


def write_rgb(path: Path, rgb: np.ndarray) -> None:
    """RGB → file (cv2 directly: io.images.write_rgb passes a JPEG option that PNG warns about)."""
    assert cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def write_lists(root: Path, stamps: np.ndarray, folder: str, suffix: str, name: str) -> list[str]:
    entries = [f"{folder}/{i:06d}{suffix}" for i in range(len(stamps))]
    lines = [f"# {name}", "# timestamp filename"] + [
        f"{t:.6f} {e}" for t, e in zip(stamps, entries, strict=True)
    ]
    (root / f"{name}.txt").write_text("\n".join(lines) + "\n")
    return entries


def write_common(
    root: Path,
    n: int = 4,
    *,
    depth_scale: float = 5000.0,
    semantics: bool = False,
    seed: int = 0,
    camera: Camera = CAMERA,
) -> Path:
    """A common-layout sequence of ``n`` frames at 30 Hz with per-frame ground truth."""
    rng = np.random.default_rng(seed)
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    stamps = np.arange(n) / 30.0
    world_from_cam = poses(n)
    write_lists(root, stamps, "rgb", ".png", "rgb")
    write_lists(root, stamps, "depth", ".png", "depth")
    for i in range(n):
        write_rgb(root / "rgb" / f"{i:06d}.png", random_rgb(rng, camera))
        write_depth_png(root / "depth" / f"{i:06d}.png", plane_depth(world_from_cam[i], camera), depth_scale)
    write_tum_trajectory(root / "groundtruth.txt", stamps, world_from_cam)
    intrinsics = camera.to_dict() | {"depth_scale": depth_scale}
    (root / "intrinsics.json").write_text(json.dumps(intrinsics))
    if semantics:
        (root / "semantic").mkdir()
        write_lists(root, stamps, "semantic", ".png", "semantic")
        for i in range(n):
            labels = np.full((HEIGHT, WIDTH), 3, np.uint8)
            labels[HEIGHT // 2 :] = 1
            labels[:, i] = 4
            cv2.imwrite(str(root / "semantic" / f"{i:06d}.png"), labels)
    return root


def write_tum(root: Path, rgb_stamps, depth_stamps, gt_stamps=None, seed: int = 0) -> Path:
    """A TUM folder; ground truth (when ``gt_stamps``) moves 0.1 m/s along x."""
    rng = np.random.default_rng(seed)
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    rgb_entries = write_lists(root, np.asarray(rgb_stamps), "rgb", ".png", "rgb")
    depth_entries = write_lists(root, np.asarray(depth_stamps), "depth", ".png", "depth")
    for entry in rgb_entries:
        write_rgb(root / entry, random_rgb(rng))
    for k, entry in enumerate(depth_entries):
        write_depth_png(root / entry, np.full((HEIGHT, WIDTH), 1.0 + 0.1 * k, np.float32), 5000.0)
    if gt_stamps is not None:
        gt_stamps = np.asarray(gt_stamps, dtype=np.float64)
        gt = np.tile(np.eye(4), (len(gt_stamps), 1, 1))
        gt[:, 0, 3] = 0.1 * (gt_stamps - gt_stamps[0])
        write_tum_trajectory(root / "groundtruth.txt", gt_stamps, gt)
    return root


def median_reprojection_residual_m(frame_i, frame_j, camera: Camera) -> float:
    """Median |z| difference of frame i's depth moved into frame j against frame j's depth."""
    v, u = np.mgrid[0 : camera.height : 2, 0 : camera.width : 2]
    z = frame_i.depth[v, u].astype(np.float64)
    ok = z > 0
    u, v, z = u[ok], v[ok], z[ok]
    points = np.stack([(u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z], -1)
    j_from_i = invert(frame_j.world_from_cam) @ frame_i.world_from_cam
    moved = points @ j_from_i[:3, :3].T + j_from_i[:3, 3]
    front = moved[:, 2] > 0.05
    moved = moved[front]
    uj = np.round(camera.fx * moved[:, 0] / moved[:, 2] + camera.cx).astype(int)
    vj = np.round(camera.fy * moved[:, 1] / moved[:, 2] + camera.cy).astype(int)
    inside = (uj >= 0) & (uj < camera.width) & (vj >= 0) & (vj < camera.height)
    target = frame_j.depth[vj[inside], uj[inside]]
    residual = np.abs(target - moved[inside, 2])[target > 0]
    return float(np.median(residual))


def write_replica(root: Path, n: int = 3, *, cam_params: bool = True, seed: int = 0) -> Path:
    """A Replica scene (NICE-SLAM layout) with ``cam_params.json`` in the parent folder."""
    rng = np.random.default_rng(seed)
    (root / "results").mkdir(parents=True)
    world_from_cam = poses(n)
    for i in range(n):
        write_rgb(root / "results" / f"frame{i:06d}.jpg", random_rgb(rng))
        write_depth_png(root / "results" / f"depth{i:06d}.png", plane_depth(world_from_cam[i]), 6553.5)
    (root / "traj.txt").write_text(
        "\n".join(" ".join(f"{v:.9f}" for v in T.reshape(-1)) for T in world_from_cam)
    )
    if cam_params:
        camera = {
            "w": WIDTH,
            "h": HEIGHT,
            "fx": CAMERA.fx,
            "fy": CAMERA.fy,
            "cx": CAMERA.cx,
            "cy": CAMERA.cy,
            "scale": 6553.5,
        }
        (root.parent / "cam_params.json").write_text(json.dumps({"camera": camera}))
    return root


def write_scannet(root: Path, n: int = 3, *, invalid_pose: int | None = None, seed: int = 0) -> Path:
    """A ScanNet export: colour at twice the depth resolution, mm depth, 4x4 pose and intrinsic files."""
    rng = np.random.default_rng(seed)
    for folder in ("color", "depth", "pose", "intrinsic"):
        (root / folder).mkdir(parents=True)
    world_from_cam = poses(n)
    colour_camera = Camera(60.0, 60.0, 31.5, 23.5, 2 * WIDTH, 2 * HEIGHT)
    for i in range(n):
        write_rgb(root / "color" / f"{i}.jpg", random_rgb(rng, colour_camera))
        write_depth_png(root / "depth" / f"{i}.png", plane_depth(world_from_cam[i]), 1000.0)
        pose = np.full((4, 4), -np.inf) if i == invalid_pose else world_from_cam[i]
        np.savetxt(root / "pose" / f"{i}.txt", pose)
    for name, cam in (("intrinsic_depth.txt", CAMERA), ("intrinsic_color.txt", colour_camera)):
        K = np.eye(4)
        K[:3, :3] = cam.K
        np.savetxt(root / "intrinsic" / name, K)
    return root


FLIP_Y = np.diag([1.0, -1.0, 1.0, 1.0])


def write_icl(
    root: Path, world_from_cam_opencv: np.ndarray, depths_m: list, rgbs: list, first: int = 1
) -> Path:
    """An ICL-NUIM TUM-compatible folder; poses are stored in ICL's y-flipped convention (S T S)."""
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    lines, numbers = [], first + np.arange(len(depths_m))
    for k, number in enumerate(numbers):
        write_rgb(root / "rgb" / f"{number}.png", rgbs[k])
        write_depth_png(root / "depth" / f"{number}.png", depths_m[k], 5000.0)
        lines.append(f"{number} depth/{number}.png {number} rgb/{number}.png")
    (root / "associations.txt").write_text("\n".join(lines) + "\n")
    icl_poses = FLIP_Y @ world_from_cam_opencv @ FLIP_Y
    write_tum_trajectory(root / "traj.gt.freiburg", numbers.astype(float), icl_poses)
    return root


def corrupt_png_data(path):
    """Overwrites bytes inside the image data, as a bad disk or copy would (chunk CRC no longer fits)."""
    data = bytearray(path.read_bytes())
    start = data.index(b"IDAT") + 8
    data[start : start + 6] = b"\x00\xff\x00\xff\x00\xff"
    path.write_bytes(bytes(data))
