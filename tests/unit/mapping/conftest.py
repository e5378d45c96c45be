"""Mapping test fixtures: a tiny analytic RGB-D scene (a textured wall at z = 2 m, sliding camera)."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.types import Camera, Frame


class WallScene:
    """Exact RGB-D frames of a wall with a smooth colour pattern, seen by a camera looking along +z."""

    camera = Camera(fx=60.0, fy=60.0, cx=31.5, cy=23.5, width=64, height=48)
    wall_z_m = 2.0

    @staticmethod
    def pose(x_m: float, y_m: float = 0.0) -> np.ndarray:
        """``world_from_cam`` of a camera at ``(x, y, 0)``."""
        pose = np.eye(4)
        pose[:2, 3] = (x_m, y_m)
        return pose

    def frame(self, index: int, world_from_cam: np.ndarray) -> Frame:
        cam = self.camera
        v, u = np.mgrid[0 : cam.height, 0 : cam.width].astype(np.float64)
        z = self.wall_z_m - world_from_cam[2, 3]
        x = (u - cam.cx) / cam.fx * z + world_from_cam[0, 3]
        y = (v - cam.cy) / cam.fy * z + world_from_cam[1, 3]
        rgb = np.stack([0.5 + 0.3 * np.sin(4 * x), 0.5 + 0.3 * np.cos(3 * y),
                        0.5 + 0.2 * np.sin(2 * (x + y))], axis=-1)
        depth = np.full((cam.height, cam.width), z, np.float32)
        return Frame(index=index, timestamp=index / 30, rgb=np.round(rgb * 255).astype(np.uint8), depth=depth,
                     world_from_cam=world_from_cam, semantics=np.full(depth.shape, 3, np.uint8))


@pytest.fixture
def wall() -> WallScene:
    return WallScene()
