"""Small scenes with known surfaces for the mesh tests: Gaussian maps tiling planes, and cameras."""

from __future__ import annotations

import numpy as np

from mgslam.geometry import matrix_to_quat_xyzw
from mgslam.io.ply_gaussians import GaussianArrays, rgb_to_sh_dc
from mgslam.mapping.semantics import SEMANTIC_CODES
from mgslam.types import Camera

CAMERA = Camera(60.0, 60.0, 39.5, 29.5, 80, 60)


def plane_gaussians(
    origin: np.ndarray,
    u_axis: np.ndarray,
    v_axis: np.ndarray,
    size_m: tuple[float, float],
    spacing_m: float,
    rgb: tuple[float, float, float],
    label: str = "unknown",
) -> GaussianArrays:
    """Flat Gaussians on a grid over the rectangle ``origin + a u + b v`` (a, b in [0, size]).

    In-plane scales are 0.6 spacing, the normal scale 1 mm; the local z axis is ``u × v``.
    """
    u, v = np.asarray(u_axis, float), np.asarray(v_axis, float)
    n = np.cross(u, v)
    a = np.arange(spacing_m / 2, size_m[0], spacing_m)
    b = np.arange(spacing_m / 2, size_m[1], spacing_m)
    aa, bb = np.meshgrid(a, b, indexing="ij")
    means = origin + aa.reshape(-1, 1) * u + bb.reshape(-1, 1) * v
    k = len(means)
    rotation = np.column_stack([u, v, n])
    quat = matrix_to_quat_xyzw(rotation)
    log_scales = np.log(np.array([0.6 * spacing_m, 0.6 * spacing_m, 1e-3]))
    return GaussianArrays(
        means=means.astype(np.float32),
        log_scales=np.tile(log_scales, (k, 1)).astype(np.float32),
        quats_xyzw=np.tile(quat, (k, 1)).astype(np.float32),
        opacity_logits=np.full(k, 5.0, np.float32),
        sh_dc=np.tile(rgb_to_sh_dc(np.array(rgb)), (k, 1)).astype(np.float32),
        semantics=np.tile(np.asarray(SEMANTIC_CODES[label], np.float32), (k, 1)),
    )


def concat(parts: list[GaussianArrays]) -> GaussianArrays:
    return GaussianArrays(
        **{
            name: np.concatenate([getattr(p, name) for p in parts])
            for name in ("means", "log_scales", "quats_xyzw", "opacity_logits", "sh_dc", "semantics")
        }
    )


def box_room(size_m=(3.0, 2.4, 2.2), spacing_m=0.05) -> GaussianArrays:
    """The inside of an axis-aligned box room [0, sx]×[0, sy]×[0, sz], z up, floor labelled."""
    sx, sy, sz = size_m
    ex, ey, ez = np.eye(3)
    faces = [
        plane_gaussians(np.zeros(3), ex, ey, (sx, sy), spacing_m, (0.6, 0.5, 0.4), "floor"),
        plane_gaussians(np.array([0, 0, sz]), ey, ex, (sy, sx), spacing_m, (0.9, 0.9, 0.9), "ceiling"),
        plane_gaussians(np.zeros(3), ez, ex, (sz, sx), spacing_m, (0.7, 0.3, 0.3), "wall"),
        plane_gaussians(np.array([0, sy, 0]), ex, ez, (sx, sz), spacing_m, (0.3, 0.7, 0.3), "wall"),
        plane_gaussians(np.zeros(3), ey, ez, (sy, sz), spacing_m, (0.3, 0.3, 0.7), "wall"),
        plane_gaussians(np.array([sx, 0, 0]), ez, ey, (sz, sy), spacing_m, (0.8, 0.8, 0.3), "wall"),
    ]
    return concat(faces)


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """4×4 world_from_cam of an OpenCV camera at ``eye`` looking at ``target``."""
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, y, z])
    pose[:3, 3] = eye
    return pose


def box_room_views(size_m=(3.0, 2.4, 2.2), n=12) -> np.ndarray:
    """n poses at 1.4 m height in the middle of the room, turning round, looking slightly down."""
    centre = np.array([size_m[0] / 2, size_m[1] / 2, 1.4])
    poses = []
    for i in range(n):
        yaw = 2 * np.pi * i / n
        target = centre + np.array([np.cos(yaw), np.sin(yaw), -0.45 - 0.3 * (i % 2)])
        poses.append(look_at(centre + 0.3 * np.array([np.cos(yaw + 1), np.sin(yaw + 1), 0]), target))
    return np.stack(poses)


def box_distance_m(points: np.ndarray, size_m=(3.0, 2.4, 2.2)) -> np.ndarray:
    """Distance of points inside the box to its nearest face."""
    hi = np.asarray(size_m)
    return np.minimum(points, hi - points).min(axis=1)
