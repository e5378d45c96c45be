"""The tracker's per-frame trajectory history, typed.

Tracked frames are stored relative to their reference keyframe (ORB-SLAM), so that the
trajectory follows the keyframes' bundle adjustment; lost frames keep their absolute estimate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.geometry import invert
from mgslam.tracking.map import Keyframe


@dataclass(frozen=True)
class HistoryEntry:
    """One frame: its timestamp (s), state, and pose.

    Attributes:
        reference: the reference keyframe of a tracked frame, None for a lost one.
        cam_from_reference: 4×4 pose relative to ``reference`` (cam_from_world when reference is None).
    """

    timestamp: float
    state: str
    reference: Keyframe | None
    cam_from_reference: np.ndarray

    def cam_from_world(self) -> np.ndarray:
        """The absolute pose with the reference keyframe's current (bundle-adjusted) pose."""
        if self.reference is None:
            return self.cam_from_reference
        return self.cam_from_reference @ self.reference.cam_from_world


class TrajectoryHistory:
    """Every frame the tracker saw, in order."""

    def __init__(self) -> None:
        self.entries: list[HistoryEntry] = []

    def __len__(self) -> int:
        return len(self.entries)

    def add_tracked(
        self, timestamp: float, state: str, reference: Keyframe, cam_from_world: np.ndarray
    ) -> None:
        """A tracked frame (its pose is stored relative to ``reference``'s pose now)."""
        self.entries.append(
            HistoryEntry(timestamp, state, reference, cam_from_world @ reference.world_from_cam)
        )

    def add_lost(self, timestamp: float, state: str, cam_from_world: np.ndarray) -> None:
        self.entries.append(HistoryEntry(timestamp, state, None, cam_from_world.copy()))

    def trajectory(self) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """``(timestamps N, world_from_cam N×4×4, states N)`` (take the map lock around it)."""
        ts = np.array([e.timestamp for e in self.entries], np.float64)
        poses = [invert(e.cam_from_world()) for e in self.entries]
        return ts, np.asarray(poses).reshape(-1, 4, 4), [e.state for e in self.entries]
