"""Frames the Gaussian map needs beyond the tracker's keyframes, anchored to a keyframe.

Adding keyframes to the tracker for the map's sake costs tracking accuracy (on TUM fr1/rpy, a
depth-coverage keyframe trigger in the tracker doubled the ATE: 2.3 -> 4.4 cm). So the tracker keeps
ORB-SLAM's policy, and :class:`MappingFrames` picks extra *mapping frames*: a tracked frame whose
view the last mapped frames saw less than ``min_seen_fraction`` of (:class:`ViewCoverage`). Such a
frame is not bundle-adjusted; it is anchored to the latest tracker keyframe with a fixed relative
pose, so when bundle adjustment moves that keyframe, the frame (and the Gaussians the mapper
anchored to it) move with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.geometry import invert
from mgslam.pipeline.view_coverage import ViewCoverage
from mgslam.types import Camera

#: Mapping-frame ids start here, far above any tracker keyframe id.
MAPPING_FRAME_ID_BASE = 1_000_000


@dataclass
class MappingFrame:
    """A mapping frame: its id, timestamp (s), anchor keyframe and pose relative to it (4×4)."""

    id: int
    timestamp: float
    anchor_kf: int
    anchor_from_cam: np.ndarray
    world_from_cam: np.ndarray


class MappingFrames:
    """Chooses mapping frames and keeps their poses in step with their anchor keyframes.

    Args:
        camera: intrinsics of the frames.
        min_seen_fraction: a frame is mapped when the last mapped frames saw less of its view.
    """

    def __init__(self, camera: Camera, min_seen_fraction: float) -> None:
        self.min_seen_fraction = min_seen_fraction
        self._coverage = ViewCoverage(camera)
        self._keyframe_poses: dict[int, np.ndarray] = {}
        self._latest_kf: int | None = None
        self.frames: list[MappingFrame] = []

    def add_keyframe(self, kf_id: int, depth_m: np.ndarray, world_from_cam: np.ndarray) -> None:
        """A tracker keyframe was made (and is mapped): it anchors the next mapping frames."""
        self._keyframe_poses[kf_id] = np.array(world_from_cam, np.float64)
        self._latest_kf = kf_id
        self._coverage.add_keyframe(depth_m, world_from_cam)

    def propose(
        self, timestamp: float, depth_m: np.ndarray, world_from_cam: np.ndarray
    ) -> MappingFrame | None:
        """A new mapping frame for a tracked non-keyframe that shows new surface, else None."""
        if self.min_seen_fraction <= 0 or self._latest_kf is None:
            return None
        if self._coverage.seen_fraction(depth_m, world_from_cam) >= self.min_seen_fraction:
            return None
        anchor_pose = self._keyframe_poses[self._latest_kf]
        frame = MappingFrame(
            id=MAPPING_FRAME_ID_BASE + len(self.frames),
            timestamp=float(timestamp),
            anchor_kf=self._latest_kf,
            anchor_from_cam=invert(anchor_pose) @ world_from_cam,
            world_from_cam=np.array(world_from_cam, np.float64),
        )
        self.frames.append(frame)
        self._coverage.add_keyframe(depth_m, world_from_cam)
        return frame

    def update_keyframes(self, world_from_cam_by_kf: dict[int, np.ndarray]) -> dict[int, np.ndarray]:
        """Takes the keyframes' new poses; returns ``{mapping frame id: new world_from_cam}`` of the
        mapping frames anchored to them."""
        for kf_id, pose in world_from_cam_by_kf.items():
            if kf_id in self._keyframe_poses:
                self._keyframe_poses[kf_id] = np.array(pose, np.float64)
        moved = {}
        for frame in self.frames:
            if frame.anchor_kf in world_from_cam_by_kf:
                frame.world_from_cam = self._keyframe_poses[frame.anchor_kf] @ frame.anchor_from_cam
                moved[frame.id] = frame.world_from_cam.copy()
        return moved
