"""Which surfaces the trajectory observed, to choose held-out views that a map can explain.

A held-out view is meant to test how well the map renders a new viewpoint of what the camera
saw, not what it never saw (the unseen floor under the table is structure completion's job).
:class:`ObservedSurface` voxelises the surface points the trajectory's depth sensor measured
(every ``PIXEL_STEP_AT_640``-th pixel at 640 px width, scaled with the width, of every few
frames, within the sensor's depth range); ``coverage`` is the share of a candidate view's surface
points that fall in an observed voxel.
"""

from __future__ import annotations

import numpy as np

from mgslam.datasets.synthetic.raycast import Renderer

VOXEL_M = 0.04
PIXEL_STEP_AT_640 = 4  # every 4th pixel of a 640-wide image: ~2.3 cm apart at 3 m, under VOXEL_M
_OFFSET = 1 << 20  # voxel indices are shifted to be non-negative before packing into one int64


def _voxel_keys(points_m: np.ndarray) -> np.ndarray:
    """One int64 key per N×3 point (its VOXEL_M voxel, Manhattan frame)."""
    idx = np.floor(points_m / VOXEL_M).astype(np.int64) + _OFFSET
    return (idx[:, 0] << 42) | (idx[:, 1] << 21) | idx[:, 2]


class ObservedSurface:
    """The voxels of the surface seen by a set of camera poses.

    Args:
        renderer: ray caster of the scene.
        manhattan_from_cam: N×4×4 poses of the trajectory (Manhattan frame, metres).
        min_depth_m, max_depth_m: the sensor's valid z-depth range; nearer or farther points
            were never measured, so they do not count as observed.
        every: use every ``every``-th pose.
    """

    def __init__(
        self,
        renderer: Renderer,
        manhattan_from_cam: np.ndarray,
        min_depth_m: float,
        max_depth_m: float,
        every: int = 3,
    ) -> None:
        self._renderer = renderer
        self._range_m = (min_depth_m, max_depth_m)
        self._step = max(1, round(PIXEL_STEP_AT_640 * renderer.camera.width / 640))
        keys = [self._surface_keys(pose, in_range=True) for pose in manhattan_from_cam[::every]]
        self._keys = np.unique(np.concatenate(keys)) if keys else np.zeros(0, np.int64)

    def _surface_keys(self, manhattan_from_cam: np.ndarray, in_range: bool) -> np.ndarray:
        hits = self._renderer.cast(manhattan_from_cam)
        t = hits["t"][:: self._step, :: self._step]
        dirs = hits["dirs"][:: self._step, :: self._step]
        lo, hi = self._range_m
        valid = (t >= lo) & (t <= hi) if in_range else t > 0
        points = hits["origin"] + dirs[valid] * t[valid][:, None]
        return _voxel_keys(points)

    def coverage(self, manhattan_from_cam: np.ndarray) -> float:
        """Share (0..1) of the surface a view sees (any depth) that lies in an observed voxel."""
        keys = self._surface_keys(manhattan_from_cam, in_range=False)
        if keys.size == 0:
            return 0.0
        return float(np.mean(np.isin(keys, self._keys)))
