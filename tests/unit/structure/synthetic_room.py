"""A Gaussian map of a box room with known structure, for the structure-completion tests.

Manhattan frame: floor z = 0, ceiling z = HEIGHT_M, walls x = 0, x = WIDTH_M, y = 0, y = DEPTH_M;
the world frame is the Manhattan frame rotated by ``R_world_from_manhattan``. The floor has a square
hole ``HOLE_LO_M .. HOLE_HI_M`` (x and y); its colour is a checkerboard of 0.7 m squares.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation

from mgslam.geometry import matrix_to_quat_xyzw
from mgslam.io.line_landmarks import LineLandmarks
from mgslam.io.ply_gaussians import GaussianArrays, rgb_to_sh_dc
from mgslam.mapping.semantics import SEMANTIC_CODES

WIDTH_M, DEPTH_M, HEIGHT_M = 5.0, 4.0, 2.6
HOLE_LO_M, HOLE_HI_M = np.array([2.0, 1.5]), np.array([3.0, 2.5])
SPACING_M = 0.03


def checker(xy: np.ndarray) -> np.ndarray:
    """N×3 floor colours: 0.7 m checkerboard of two browns (its edges cross the hole)."""
    odd = (np.floor(xy[:, 0] / 0.7) + np.floor(xy[:, 1] / 0.7)) % 2 == 1
    return np.where(odd[:, None], [0.6, 0.4, 0.2], [0.3, 0.2, 0.1])


def _plane(u: np.ndarray, v: np.ndarray, fixed_axis: int, offset: float, normal_rot: np.ndarray):
    uu, vv = np.meshgrid(u, v, indexing="ij")
    coords = [None, None, None]
    free = [a for a in range(3) if a != fixed_axis]
    coords[free[0]], coords[free[1]] = uu.ravel(), vv.ravel()
    coords[fixed_axis] = np.full(uu.size, offset)
    return np.stack(coords, axis=1), np.tile(normal_rot, (uu.size, 1, 1))


def _rot_for_normal(axis: int) -> np.ndarray:
    """Rotation whose third column (the thin axis) is Manhattan axis ``axis``."""
    if axis == 2:
        return np.eye(3)
    return Rotation.from_euler("y" if axis == 0 else "x", 90, degrees=True).as_matrix()


def room_map(
    R_world_from_manhattan: np.ndarray, *, labels: bool = True, hole: bool = True, seed: int = 0
) -> GaussianArrays:
    """The room's Gaussians (world frame): flat 2 cm discs on every surface, 1 mm thick."""
    rng = np.random.default_rng(seed)
    s = SPACING_M
    parts = []
    floor_u, floor_v = np.arange(s / 2, WIDTH_M, s), np.arange(s / 2, DEPTH_M, s)
    for kind, axis, offset, (u, v) in (
        ("floor", 2, 0.0, (floor_u, floor_v)),
        ("ceiling", 2, HEIGHT_M, (floor_u, floor_v)),
        ("wall", 0, 0.0, (floor_v, np.arange(s / 2, HEIGHT_M, s))),
        ("wall", 0, WIDTH_M, (floor_v, np.arange(s / 2, HEIGHT_M, s))),
        ("wall", 1, 0.0, (floor_u, np.arange(s / 2, HEIGHT_M, s))),
        ("wall", 1, DEPTH_M, (floor_u, np.arange(s / 2, HEIGHT_M, s))),
    ):
        points, rots = _plane(u, v, axis, offset, _rot_for_normal(axis))
        if kind == "floor" and hole:
            inside = np.all((points[:, :2] > HOLE_LO_M) & (points[:, :2] < HOLE_HI_M), axis=1)
            points, rots = points[~inside], rots[~inside]
        colours = checker(points[:, :2]) if kind == "floor" else np.full((len(points), 3), 0.8)
        parts.append((points, rots, colours, kind))
    # A few stray Gaussians under the floor (DBSCAN must drop them).
    strays = np.column_stack([rng.uniform(0, WIDTH_M, 12), rng.uniform(0, DEPTH_M, 12), np.full(12, -0.03)])
    parts.append((strays, np.tile(np.eye(3), (12, 1, 1)), np.full((12, 3), 1.0), "floor"))
    means = np.concatenate([p[0] for p in parts])
    rots = np.concatenate([p[1] for p in parts])
    rgb = np.concatenate([p[2] for p in parts])
    kinds = np.concatenate([[p[3]] * len(p[0]) for p in parts])
    R = np.asarray(R_world_from_manhattan)
    n = len(means)
    semantics = (
        np.array([SEMANTIC_CODES[k] for k in kinds], np.float32) if labels else np.zeros((n, 3), np.float32)
    )
    return GaussianArrays(
        means=(means @ R.T).astype(np.float32),
        log_scales=np.tile(np.log([0.02, 0.02, 0.001]), (n, 1)).astype(np.float32),
        quats_xyzw=matrix_to_quat_xyzw(R @ rots).astype(np.float32),
        opacity_logits=np.full(n, 3.0, np.float32),
        sh_dc=rgb_to_sh_dc(rgb).astype(np.float32),
        semantics=semantics,
        anchor_kf=np.zeros(n, np.int32),
    )


def subset(gaussians: GaussianArrays, keep: np.ndarray) -> GaussianArrays:
    """The Gaussians of ``gaussians`` where ``keep`` (N bool) is True."""
    fields = {f.name: getattr(gaussians, f.name) for f in dataclasses.fields(gaussians)}
    return GaussianArrays(**{name: None if value is None else value[keep] for name, value in fields.items()})


def room_lines(R_world_from_manhattan: np.ndarray, noise_deg: float = 0.3, seed: int = 0) -> LineLandmarks:
    """The room's 12 edges cut into 0.5 m segments, with small direction noise, plus 10 % clutter."""
    rng = np.random.default_rng(seed)
    corners = np.array([[x, y, z] for x in (0, WIDTH_M) for y in (0, DEPTH_M) for z in (0, HEIGHT_M)])
    segments = []
    for i in range(8):
        for j in range(i + 1, 8):
            diff = corners[j] - corners[i]
            if np.count_nonzero(diff) != 1:
                continue
            length = np.linalg.norm(diff)
            for t in np.arange(0, length - 0.25, 0.5):
                p = corners[i] + diff / length * t
                q = corners[i] + diff / length * min(t + 0.5, length)
                segments.append([p, q])
    segments = np.array(segments)
    mid = segments.mean(axis=1)
    half = (segments[:, 1] - segments[:, 0]) / 2
    tilt = Rotation.from_rotvec(rng.normal(0, np.deg2rad(noise_deg), (len(half), 3))).as_matrix()
    half = np.einsum("nij,nj->ni", tilt, half)
    segments = np.stack([mid - half, mid + half], axis=1)
    n_clutter = len(segments) // 10
    start = rng.uniform([0, 0, 0], [WIDTH_M, DEPTH_M, HEIGHT_M], (n_clutter, 3))
    clutter = np.stack([start, start + rng.normal(0, 0.2, (n_clutter, 3))], axis=1)
    every = np.concatenate([segments, clutter]) @ np.asarray(R_world_from_manhattan).T
    return LineLandmarks(every, np.full(len(every), 3, np.int64))


def room_cameras(R_world_from_manhattan: np.ndarray, n: int = 20) -> np.ndarray:
    """N×4×4 world_from_cam poses at 1.5 m, looking horizontally around the room (y axis down)."""
    poses = np.tile(np.eye(4), (n, 1, 1))
    for i, yaw in enumerate(np.linspace(0, 2 * np.pi, n, endpoint=False)):
        forward = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        down = np.array([0.0, 0.0, -1.0])
        right = np.cross(down, forward)
        poses[i, :3, :3] = np.asarray(R_world_from_manhattan) @ np.stack([right, down, forward], axis=1)
        poses[i, :3, 3] = np.asarray(R_world_from_manhattan) @ np.array([1.5 + 0.1 * i, 2.0, 1.5])
    return poses
