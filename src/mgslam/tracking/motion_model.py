"""Constant-velocity motion model of the tracker (ORB-SLAM): predicts a frame's pose."""

from __future__ import annotations

import numpy as np

from mgslam.geometry import exp_se3, invert, log_se3

#: The motion model is not used across more than this many frames since the last tracked one.
MAX_MOTION_GAP = 5


class MotionModel:
    """Velocity ``cam_from_world(k + 1) @ inv(cam_from_world(k))`` per frame of the tracked frames.

    Args:
        max_gap: frames since the last tracked one beyond which the velocity is not used.
    """

    def __init__(self, max_gap: int = MAX_MOTION_GAP) -> None:
        self.max_gap = max_gap
        self.velocity: np.ndarray | None = None

    def reset(self) -> None:
        """Forgets the velocity (after a relocalisation: the jump is no motion)."""
        self.velocity = None

    def usable(self, last_index: int, index: int) -> bool:
        """A velocity is known and frame ``index`` is 1..max_gap frames after ``last_index``."""
        return self.velocity is not None and 1 <= index - last_index <= self.max_gap

    def predict(self, last_index: int, last_cam_from_world: np.ndarray, index: int) -> np.ndarray:
        """cam_from_world of frame ``index``: the velocity applied ``gap`` times to the last pose,
        or the last pose itself when the velocity is not usable."""
        if not self.usable(last_index, index):
            return last_cam_from_world.copy()
        gap = index - last_index
        step = self.velocity if gap == 1 else exp_se3(gap * log_se3(self.velocity))
        return step @ last_cam_from_world

    def update(
        self, last_index: int, last_cam_from_world: np.ndarray, index: int, cam_from_world: np.ndarray
    ) -> None:
        """Sets the velocity from the last tracked frame to a newly tracked one (per frame)."""
        gap = index - last_index
        if gap < 1 or gap > self.max_gap:
            self.velocity = None
            return
        delta = cam_from_world @ invert(last_cam_from_world)
        self.velocity = delta if gap == 1 else exp_se3(log_se3(delta) / gap)
