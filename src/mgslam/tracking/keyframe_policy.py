"""When a tracked frame becomes a keyframe: ORB-SLAM2's RGB-D policy, plus depth overlap.

Points and lines count alike. ORB-SLAM2 asks for a keyframe when the frame tracks clearly fewer
landmarks than its reference keyframe (or too few close points) and either a second has passed,
local mapping is idle, or tracking is weak; with the depth term, a frame whose depth overlaps the
nearest keyframes' too little is due as well (where few features exist, the depth carries the
pose and needs fresh keyframes).
"""

from __future__ import annotations

from dataclasses import dataclass

from mgslam.config.tracking import TrackingConfig

#: A frame tracking this few inliers or fewer never triggers the feature rule (ORB-SLAM2's 15).
MIN_KEYFRAME_INLIERS = 15
#: Local mapping with this many keyframes queued takes no new one.
MAX_QUEUED_KEYFRAMES = 3


@dataclass(frozen=True)
class KeyframeEvidence:
    """What the decision looks at for one tracked frame.

    Attributes:
        frames_since_keyframe, frames_since_relocalisation: frame counts.
        n_keyframes: keyframes in the map.
        n_inliers: point + line inliers of the frame's final pose optimisation.
        reference_tracked: landmarks of the reference keyframe observed by enough keyframes.
        tracked_close, untracked_close: close points (ORB-SLAM2 RGB-D) with / without a landmark.
        depth_overlap_low: the frame's depth aligned with the nearest keyframes' too little.
        mapper_idle, mapper_queued: local mapping's state.
    """

    frames_since_keyframe: int
    frames_since_relocalisation: int
    n_keyframes: int
    n_inliers: int
    reference_tracked: int
    tracked_close: int
    untracked_close: int
    depth_overlap_low: bool
    mapper_idle: bool
    mapper_queued: int


def need_keyframe(e: KeyframeEvidence, c: TrackingConfig) -> bool:
    """True when the frame should become a keyframe (see the module docstring)."""
    if e.frames_since_keyframe < c.kf_min_frames:
        return False
    if e.frames_since_relocalisation < c.kf_max_frames and e.n_keyframes > c.kf_max_frames:
        return False
    too_few_close = e.tracked_close < c.kf_close_tracked and e.untracked_close > c.kf_close_untracked
    ratio = 0.4 if e.n_keyframes < 2 else c.kf_ref_ratio
    interval_reached = e.frames_since_keyframe >= c.kf_max_frames
    tracking_weak = e.n_inliers < 0.25 * e.reference_tracked or too_few_close
    fewer_than_reference = (
        e.n_inliers < ratio * e.reference_tracked or too_few_close
    ) and e.n_inliers > MIN_KEYFRAME_INLIERS
    feature_due = fewer_than_reference and (interval_reached or e.mapper_idle or tracking_weak)
    if not (feature_due or e.depth_overlap_low):
        return False
    return e.mapper_idle or e.mapper_queued < MAX_QUEUED_KEYFRAMES
