"""Messages from the tracking thread to the mapping worker (DESIGN.md "Data flow")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.types import Frame


@dataclass(frozen=True)
class NewKeyframe:
    """A keyframe to map.

    Attributes:
        kf_id: the tracker's keyframe id.
        frame: the keyframe's measurement (rgb, depth, optional semantics).
        world_from_cam: 4×4 pose estimated by tracking, metres.
        line_segments_px: L×4 float32 fused line segments ``(x0, y0, x1, y1)`` in pixels, or None.
    """

    kf_id: int
    frame: Frame
    world_from_cam: np.ndarray
    line_segments_px: np.ndarray | None = None


@dataclass(frozen=True)
class PosesUpdated:
    """Keyframe poses changed by local bundle adjustment or by a loop correction (the essential graph's
    optimised poses): ``{kf_id: world_from_cam}``; the Gaussians anchored to each move rigidly with it."""

    world_from_cam_by_kf: dict[int, np.ndarray]


@dataclass(frozen=True)
class Stop:
    """No more messages: the mapping worker finishes and exits."""
