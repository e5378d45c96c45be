"""How much of the current view the latest mapped frames saw, from depth: which frames the map needs.

The tracker's (ORB-SLAM) keyframe policy counts tracked features, so a camera panning along a
plain wall (few features, all still tracked) makes no keyframe while the Gaussian map never sees
the wall. :class:`ViewCoverage` keeps a coarse depth grid of the last few mapped frames; a
frame's grid points (back-projected with its depth and pose) count as *seen* when one of those
frames sees them: in its image, in front of it and within a relative depth tolerance of its own
depth there (not occluded, not beyond its valid depth).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from mgslam.geometry import invert
from mgslam.types import Camera

GRID_COLUMNS = 40


class ViewCoverage:
    """Coarse depth grids (about ``GRID_COLUMNS`` wide) of the last ``n_keyframes`` keyframes.

    Args:
        camera: intrinsics of the frames.
        n_keyframes: how many recent keyframes count as having seen a point.
        depth_tolerance_rel: a point is seen by a keyframe when its depth there is within this
            fraction of the keyframe's own depth at that pixel.
    """

    def __init__(self, camera: Camera, n_keyframes: int = 3, depth_tolerance_rel: float = 0.05) -> None:
        self.camera = camera
        self.depth_tolerance_rel = depth_tolerance_rel
        self._step = max(1, camera.width // GRID_COLUMNS)
        self._rays = camera.pixel_rays(self._step).astype(np.float64)
        self._keyframes: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=n_keyframes)

    def __len__(self) -> int:
        """How many keyframes are remembered."""
        return len(self._keyframes)

    def widened(self, n_keyframes: int) -> ViewCoverage:
        """A copy that remembers the same keyframes and up to ``n_keyframes`` in all."""
        copy = ViewCoverage(self.camera, n_keyframes, self.depth_tolerance_rel)
        copy._keyframes.extend(self._keyframes)
        return copy

    def grid(self, depth_m: np.ndarray) -> np.ndarray:
        """The coarse depth grid (a float64 copy of every ``step``-th pixel) that stands for an
        H×W depth image (metres, 0 = invalid) in :meth:`add_keyframe` and :meth:`seen_fraction`."""
        depth = np.asarray(depth_m, np.float64)
        if depth.shape == self._rays.shape[:2]:
            return depth.copy()  # already a grid
        if depth.shape != (self.camera.height, self.camera.width):
            raise ValueError(f"depth is {depth.shape[1]}x{depth.shape[0]}, the camera is "
                             f"{self.camera.width}x{self.camera.height}")
        return depth[:: self._step, :: self._step].copy()

    def add_keyframe(self, depth_m: np.ndarray, world_from_cam: np.ndarray) -> None:
        """Remembers a keyframe: its H×W depth (metres, 0 = invalid) or its :meth:`grid`, and 4×4 pose."""
        self._keyframes.append((self.grid(depth_m), invert(world_from_cam)))

    def seen_fraction(self, depth_m: np.ndarray, world_from_cam: np.ndarray) -> float:
        """Share (0..1) of a frame's valid grid points that a remembered keyframe sees.

        Args:
            depth_m: H×W depth of the frame (metres, 0 = invalid), or its :meth:`grid`.
            world_from_cam: 4×4 estimated pose of the frame.

        Returns:
            1.0 when nothing is remembered yet or the frame has no valid depth.
        """
        grid = self.grid(depth_m)
        valid = grid > 0
        if not self._keyframes or not valid.any():
            return 1.0
        z = grid[valid]
        in_cam = self._rays[valid] * z[:, None]
        in_world = in_cam @ world_from_cam[:3, :3].T + world_from_cam[:3, 3]
        seen = np.zeros(len(z), bool)
        c = self.camera
        for kf_grid, kf_from_world in self._keyframes:
            p = in_world @ kf_from_world[:3, :3].T + kf_from_world[:3, 3]
            zk = p[:, 2]
            front = zk > 1e-6
            u = c.fx * p[:, 0] / np.where(front, zk, 1.0) + c.cx
            v = c.fy * p[:, 1] / np.where(front, zk, 1.0) + c.cy
            col = np.rint(u / self._step).astype(np.int64)
            row = np.rint(v / self._step).astype(np.int64)
            inside = front & (col >= 0) & (col < kf_grid.shape[1]) & (row >= 0) & (row < kf_grid.shape[0])
            kf_depth = np.zeros(len(z))
            kf_depth[inside] = kf_grid[row[inside], col[inside]]
            seen |= inside & (kf_depth > 0) & (np.abs(zk - kf_depth) <= self.depth_tolerance_rel * kf_depth)
        return float(seen.mean())
