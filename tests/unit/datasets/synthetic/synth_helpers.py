"""Geometry helpers for checking synthetic data sets against their ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mgslam.geometry import invert, transform_points
from mgslam.ops.pointcloud import backproject_depth
from mgslam.types import Camera, Frame


def world_points(frame: Frame, camera: Camera, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """World points (N×3) of the valid depth pixels of ``frame`` and their flat pixel indices."""
    points, _, _ = backproject_depth(frame.depth, camera.fx, camera.fy, camera.cx, camera.cy)
    valid = frame.depth > 0
    if stride > 1:
        keep = np.zeros_like(valid)
        keep[::stride, ::stride] = True
        valid &= keep
    flat = np.flatnonzero(valid)
    return transform_points(frame.world_from_cam, points.reshape(-1, 3)[flat].astype(np.float64)), flat


def depth_residuals_m(source: Frame, target: Frame, camera: Camera) -> np.ndarray:
    """|z| residuals of ``source``'s depth moved into ``target`` against ``target``'s depth.

    The target depth is interpolated bilinearly in inverse depth (exact on planes) and only where
    its four neighbours are valid and on one surface (no depth edge between them).
    """
    points, _ = world_points(source, camera)
    in_target = transform_points(invert(target.world_from_cam), points)
    z = in_target[:, 2]
    front = z > 0.1
    u = camera.fx * in_target[front, 0] / z[front] + camera.cx
    v = camera.fy * in_target[front, 1] / z[front] + camera.cy
    z = z[front]
    h, w = target.depth.shape
    inside = (u >= 0) & (v >= 0) & (u < w - 1) & (v < h - 1)
    u, v, z = u[inside], v[inside], z[inside]
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    du, dv = u - u0, v - v0
    d = target.depth
    corners = np.stack([d[v0, u0], d[v0, u0 + 1], d[v0 + 1, u0], d[v0 + 1, u0 + 1]])
    ok = np.all(corners > 0, axis=0) & (
        corners.max(axis=0) - corners.min(axis=0) < 0.02 * corners.min(axis=0)
    )
    inv = 1.0 / np.where(corners > 0, corners, 1.0)
    weights = np.stack([(1 - du) * (1 - dv), du * (1 - dv), (1 - du) * dv, du * dv])
    predicted = 1.0 / np.sum(weights * inv, axis=0)
    return np.abs(predicted[ok] - z[ok])


def manhattan(path: Path) -> dict:
    return json.loads((path / "scene" / "manhattan.json").read_text())
