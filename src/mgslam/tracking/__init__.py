"""L4: point + line RGB-D tracking with keyframes and local mapping (paper §III-A).

``Tracker(camera, config).track(frame) -> TrackResult``; keyframes, map points and lines, pose
updates after bundle adjustment (``pop_pose_updates``) and ``close()`` joining the mapping thread.
"""

from mgslam.tracking.tracker import STATE_INIT, STATE_LOST, STATE_OK, KeyframeInfo, Tracker, TrackResult

__all__ = ["STATE_INIT", "STATE_LOST", "STATE_OK", "KeyframeInfo", "TrackResult", "Tracker"]
