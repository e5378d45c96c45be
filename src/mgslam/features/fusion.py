"""Line segment fusion (MG-SLAM §III-A): merge the fragments EDLines leaves along one edge.

Two segments merge when all of these hold (the paper's three criteria):

1. their directions differ by less than ``max_angle_deg`` (1 degree);
2. their nearest endpoints are closer than ``max_gap_px`` (10 px) and, projected on the common
   direction, they do not overlap (by more than ``max_overlap_px``);
3. every endpoint of each lies within ``max_perp_px`` of the other's (infinite) line.

The merged segment is refitted: its direction is the principal axis of the union of the two
segments treated as uniformly dense pixel sets (closed-form length-weighted PCA: a segment from p
to q has mean (p+q)/2 and scatter (q-p)(q-p)ᵀ/12), its endpoints the extreme projections of the
pieces' endpoints on that axis. Merging runs in rounds of greedy pairwise merges (closest gap
first, each segment in at most one merge per round) until nothing merges, so a line broken into
k pieces is rebuilt in about log2(k) rounds (``max_rounds`` caps them). Descriptors are computed
after fusion. The work runs in the native core (:func:`mgslam.ops.fusion.fuse_segments`, GIL
released, so the point thread is not held up while the line thread fuses).
"""

from __future__ import annotations

import numpy as np

from mgslam.config.features import LineFusionConfig
from mgslam.ops import fusion


def fuse_segments(segs: np.ndarray, config: LineFusionConfig) -> np.ndarray:
    """Fuses K×4 segments (x0, y0, x1, y1; one image's pixels) → K'×4 float32, K' <= K."""
    segs = np.asarray(segs, np.float32).reshape(-1, 4)
    if not config.enabled or segs.shape[0] < 2:
        return segs.copy()
    return fusion.fuse_segments(
        segs,
        max_angle_deg=config.max_angle_deg,
        max_gap_px=config.max_gap_px,
        max_perp_px=config.max_perp_px,
        max_overlap_px=config.max_overlap_px,
        max_rounds=config.max_rounds,
    )
