"""Held-out top-down views of the floor the trajectory never saw (structure completion's test views).

Each view hangs ``TOPDOWN_HEIGHT_M`` above the floor of the first room, looking straight down, at
least ``PATH_CLEARANCE_M`` from furniture footprints; a candidate is kept when the trajectory's
depth observed less than ``TOPDOWN_MAX_COVERAGE`` of what it sees (see :mod:`.coverage`).
"""

from __future__ import annotations

import numpy as np

from mgslam.datasets.synthetic.camera_path import PATH_CLEARANCE_M, FreeSpace, look_rotation
from mgslam.datasets.synthetic.coverage import ObservedSurface
from mgslam.datasets.synthetic.scene import Scene

TOPDOWN_HEIGHT_M = 1.5
TOPDOWN_MAX_COVERAGE = 0.5
ROOM_MARGIN_M = 0.7


def topdown_poses(
    scene: Scene, free: FreeSpace, observed: ObservedSurface, rng: np.random.Generator, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``n`` ``manhattan_from_cam`` poses (K×4×4) looking down at unseen floor, and the share
    of each view the trajectory observed (K)."""
    room = scene.rooms[0]
    lo, hi = np.asarray(room.lo_m) + ROOM_MARGIN_M, np.asarray(room.hi_m) - ROOM_MARGIN_M
    poses, coverage = [], []
    for _attempt in range(40 * max(n, 1)):
        if len(poses) == n:
            break
        xy = rng.uniform(lo, hi)
        if free.clearance(xy[None])[0] < PATH_CLEARANCE_M:
            continue
        pose = np.eye(4)
        pose[:3, :3] = look_rotation(
            np.array([rng.uniform(0, 2 * np.pi)]), np.array([-np.pi / 2]), np.zeros(1)
        )[0]
        pose[:3, 3] = [xy[0], xy[1], TOPDOWN_HEIGHT_M]
        share = observed.coverage(pose)
        if share <= TOPDOWN_MAX_COVERAGE:
            poses.append(pose)
            coverage.append(share)
    return np.asarray(poses).reshape(-1, 4, 4), np.asarray(coverage, np.float64)
