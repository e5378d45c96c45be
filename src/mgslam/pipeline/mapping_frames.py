"""Frames the Gaussian map needs beyond the tracker's keyframes, anchored to a keyframe.

Adding keyframes to the tracker for the map's sake costs tracking accuracy (on TUM fr1/rpy, a
depth-coverage keyframe trigger in the tracker doubled the ATE: 2.3 -> 4.4 cm). So the tracker keeps
ORB-SLAM's policy, and :class:`MappingFrames` picks extra *mapping frames*: a tracked frame whose
view the last mapped frames saw less than ``min_seen_fraction`` of (:class:`ViewCoverage`). Such a
frame is not bundle-adjusted; it is anchored to the latest tracker keyframe with a fixed relative
pose, so when bundle adjustment moves that keyframe, the frame (and the Gaussians the mapper
anchored to it) move with it.

The end of a sequence needs more: surface first seen by the last frames (after the last mapped
one) but by none of them enough to cross ``min_seen_fraction`` would never be mapped, and the last
seconds of a scan would render with holes. So the tracked frames since the last mapped frame are
remembered (a coarse depth grid, their pose relative to the latest keyframe, their line segments),
and :meth:`MappingFrames.closing_frames` picks, greedily, those that still show more than a small
share of new surface once the sequence has ended.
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


@dataclass
class PendingFrame:
    """A tracked frame since the last mapped one: a candidate for :meth:`MappingFrames.closing_frames`.

    Attributes:
        index: the frame's position in its sequence (to read its images again).
        timestamp: seconds.
        grid: its coarse depth grid (:meth:`ViewCoverage.grid`).
        anchor_from_cam: 4×4 pose relative to the latest keyframe when it was tracked.
        line_segments_px: its N×4 fused line segments (full-resolution pixels), or ``None``.
    """

    index: int
    timestamp: float
    grid: np.ndarray
    anchor_from_cam: np.ndarray
    line_segments_px: np.ndarray | None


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
        self._pending: list[PendingFrame] = []

    def add_keyframe(self, kf_id: int, depth_m: np.ndarray, world_from_cam: np.ndarray) -> None:
        """A tracker keyframe was made (and is mapped): it anchors the next mapping frames."""
        self._keyframe_poses[kf_id] = np.array(world_from_cam, np.float64)
        self._latest_kf = kf_id
        self._coverage.add_keyframe(depth_m, world_from_cam)
        self._pending = []

    def propose(
        self,
        frame_index: int,
        timestamp: float,
        depth_m: np.ndarray,
        world_from_cam: np.ndarray,
        line_segments_px: np.ndarray | None = None,
    ) -> MappingFrame | None:
        """A new mapping frame for a tracked non-keyframe that shows new surface, else None (the
        frame is then remembered for :meth:`closing_frames`)."""
        if self._latest_kf is None:
            return None
        grid = self._coverage.grid(depth_m)
        new_surface = (self.min_seen_fraction > 0
                       and self._coverage.seen_fraction(grid, world_from_cam) < self.min_seen_fraction)
        if not new_surface:
            anchor_from_cam = invert(self._keyframe_poses[self._latest_kf]) @ world_from_cam
            self._pending.append(PendingFrame(int(frame_index), float(timestamp), grid, anchor_from_cam,
                                              line_segments_px))
            return None
        return self._new_frame(timestamp, grid, np.array(world_from_cam, np.float64))

    def _new_frame(self, timestamp: float, grid: np.ndarray, world_from_cam: np.ndarray) -> MappingFrame:
        """Makes, records and remembers (in the coverage) a mapping frame anchored to the latest keyframe."""
        anchor_pose = self._keyframe_poses[self._latest_kf]
        frame = MappingFrame(
            id=MAPPING_FRAME_ID_BASE + len(self.frames),
            timestamp=float(timestamp),
            anchor_kf=self._latest_kf,
            anchor_from_cam=invert(anchor_pose) @ world_from_cam,
            world_from_cam=world_from_cam,
        )
        self.frames.append(frame)
        self._coverage.add_keyframe(grid, world_from_cam)
        self._pending = []
        return frame

    def closing_frames(
        self, min_seen_fraction: float, max_frames: int
    ) -> list[tuple[PendingFrame, MappingFrame]]:
        """Mapping frames for the end of the sequence, from the frames tracked since the last mapped one.

        Greedy: while fewer than ``max_frames`` were picked, the remembered frame whose view the
        recent mapped frames (the ones picked here included) saw least becomes a mapping frame if
        that share is below ``min_seen_fraction``. Its pose is its anchor keyframe's current pose
        times the relative pose it was tracked at (bundle adjustment may have moved the keyframe).

        Returns:
            ``(pending frame, mapping frame)`` pairs in the order picked (read the images by
            ``pending.index``); empty when ``min_seen_fraction`` is 0 or nothing is new enough.
        """
        candidates = list(self._pending)
        picked: list[tuple[PendingFrame, MappingFrame]] = []
        if min_seen_fraction <= 0 or self._latest_kf is None:
            return picked
        anchor_pose = self._keyframe_poses[self._latest_kf]
        self._coverage = self._coverage.widened(len(self._coverage) + max_frames)  # keep what was seen
        while candidates and len(picked) < max_frames:
            poses = [anchor_pose @ c.anchor_from_cam for c in candidates]
            seen = [self._coverage.seen_fraction(c.grid, p) for c, p in zip(candidates, poses, strict=True)]
            best = int(np.argmin(seen))
            if seen[best] >= min_seen_fraction:
                break
            pending = candidates.pop(best)
            picked.append((pending, self._new_frame(pending.timestamp, pending.grid, poses[best])))
        return picked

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
