"""Closed-form test scenes for the feature tests: textured planar rectangles, ray-cast exactly.

Each rectangle is ``origin + s·axis_u + t·axis_v`` for s in [0, size_u], t in [0, size_v] (world,
metres), with a base grey level and painted dark/bright rectangles in its (s, t) coordinates.
Rendering casts one ray per pixel centre, so depth is exact (float64 → float32) and every
surface point is known in closed form.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from mgslam.types import Camera

CAMERA = Camera(fx=500.0, fy=500.0, cx=319.5, cy=239.5, width=640, height=480)


@dataclass
class Rect:
    origin: tuple[float, float, float]
    axis_u: tuple[float, float, float]
    axis_v: tuple[float, float, float]
    size_u: float
    size_v: float
    grey: float
    # Painted patches: (s0, t0, s1, t1, grey) in the rectangle's metric coordinates.
    paint: list[tuple[float, float, float, float, float]] = field(default_factory=list)
    checker_m: float = 0.0  # > 0: a checkerboard of this cell size modulates the grey (texture)

    def normal(self) -> np.ndarray:
        n = np.cross(self.axis_u, self.axis_v)
        return n / np.linalg.norm(n)


def office_scene() -> list[Rect]:
    """A room corner (back wall, floor, left wall) with posters, a box and floor tiles."""
    posters = [(0.3, 0.4, 1.3, 1.1, 40.0), (1.8, 0.3, 2.6, 1.6, 210.0), (3.0, 0.8, 3.6, 1.4, 60.0)]
    return [
        # back wall z = 4, x in [-2, 2], y in [-1.5, 1.2] (y down)
        Rect((-2.0, -1.5, 4.0), (1, 0, 0), (0, 1, 0), 4.0, 2.7, 150.0, posters),
        # floor y = 1.2, z in [0.5, 4]
        Rect((-2.0, 1.2, 0.5), (1, 0, 0), (0, 0, 1), 4.0, 3.5, 110.0, [], checker_m=0.5),
        # left wall x = -2, right wall x = 2, ceiling y = -1.5
        Rect((-2.0, -1.5, 0.5), (0, 0, 1), (0, 1, 0), 3.5, 2.7, 185.0, [(1.0, 0.5, 2.5, 1.0, 90.0)]),
        Rect((2.0, -1.5, 0.5), (0, 0, 1), (0, 1, 0), 3.5, 2.7, 125.0, [(0.8, 0.9, 2.2, 1.5, 200.0)]),
        Rect((-2.0, -1.5, 0.5), (1, 0, 0), (0, 0, 1), 4.0, 3.5, 230.0, [(1.5, 1.0, 2.5, 2.0, 175.0)]),
        # a box front face z = 2.5 (occludes the wall: depth discontinuities at its edges)
        Rect((0.4, 0.2, 2.5), (1, 0, 0), (0, 1, 0), 0.9, 1.0, 70.0, [(0.2, 0.2, 0.7, 0.5, 230.0)]),
        # the box's left side x = 0.4, z from 2.5 to 3.2
        Rect((0.4, 0.2, 2.5), (0, 0, 1), (0, 1, 0), 0.7, 1.0, 95.0),
    ]


def _rays(camera: Camera) -> np.ndarray:
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    return np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones_like(u)], axis=-1)


def hit(
    rect: Rect, origin: np.ndarray, dirs: np.ndarray, margin_m: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ray parameter (inf = miss) and plane coordinates (s, t) of rays ``origin + λ·dirs`` (…×3).

    ``margin_m`` grows the rectangle on every side (for ground truth at sub-pixel boundaries).
    """
    n = rect.normal()
    o = np.asarray(rect.origin, np.float64)
    denom = dirs @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = ((o - origin) @ n) / denom
    p = origin + lam[..., None] * dirs
    s = (p - o) @ np.asarray(rect.axis_u, np.float64)
    t = (p - o) @ np.asarray(rect.axis_v, np.float64)
    m = margin_m
    inside = (lam > 1e-6) & (s >= -m) & (s <= rect.size_u + m) & (t >= -m) & (t <= rect.size_v + m)
    inside &= np.isfinite(lam)
    return np.where(inside, lam, np.inf), s, t


def render(
    scene: list[Rect], world_from_cam: np.ndarray, camera: Camera = CAMERA
) -> tuple[np.ndarray, np.ndarray]:
    """(rgb H×W×3 uint8, depth H×W float32 metres) of the scene seen from ``world_from_cam``."""
    rays_cam = _rays(camera)
    r = world_from_cam[:3, :3]
    origin = world_from_cam[:3, 3]
    dirs = rays_cam @ r.T
    best = np.full(rays_cam.shape[:2], np.inf)
    grey = np.zeros(rays_cam.shape[:2])
    for rect in scene:
        lam, s, t = hit(rect, origin, dirs)
        closer = lam < best
        value = np.full(lam.shape, rect.grey)
        if rect.checker_m > 0:
            cell = (np.floor(s / rect.checker_m) + np.floor(t / rect.checker_m)) % 2
            value = value + np.where(cell > 0, 35.0, -35.0)
        for s0, t0, s1, t1, g in rect.paint:
            value = np.where((s >= s0) & (s <= s1) & (t >= t0) & (t <= t1), g, value)
        best = np.where(closer, lam, best)
        grey = np.where(closer, value, grey)
    depth = np.where(np.isfinite(best), best, 0.0)  # λ is z in the camera since rays have z = 1
    img = np.clip(grey, 0, 255).astype(np.uint8)
    img = cv2.GaussianBlur(img, (3, 3), 0.6)  # a little optical blur, as a real lens
    return np.repeat(img[..., None], 3, axis=2), depth.astype(np.float32)


def surface_depths(
    scene: list[Rect],
    world_from_cam: np.ndarray,
    pixels: np.ndarray,
    camera: Camera = CAMERA,
    margin_m: float = 0.03,
) -> np.ndarray:
    """Depths (K×R, inf = miss) at which the rays through K pixels meet each of the R rectangles."""
    rays = np.stack(
        [
            (pixels[:, 0] - camera.cx) / camera.fx,
            (pixels[:, 1] - camera.cy) / camera.fy,
            np.ones(len(pixels)),
        ],
        axis=1,
    )
    dirs = rays @ world_from_cam[:3, :3].T
    return np.stack([hit(rect, world_from_cam[:3, 3], dirs, margin_m)[0] for rect in scene], axis=1)


def look_pose(yaw_deg: float = 0.0, position=(0.0, 0.0, 0.0)) -> np.ndarray:
    """world_from_cam: camera at ``position`` turned by ``yaw_deg`` about the (downward) y axis."""
    a = np.radians(yaw_deg)
    t = np.eye(4)
    t[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
    t[:3, 3] = position
    return t
