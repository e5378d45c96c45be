"""The rectangle over which floor and ceiling are completed (paper Algorithm 1, last line).

The paper's boundary is the min / max of the calibrated line endpoints on the two horizontal
axes. Lines rarely reach the far walls (a segment ends where the tracker lost it, often metres
before the corner) and segments seen through a door end beyond them, so a side where a wall was
found is bounded by that wall's plane, whatever the lines say; the line endpoints bound only the
sides without a wall. Nothing is added beyond a wall, and a room seen only as walls at its far end
is completed up to them.
"""

from __future__ import annotations

import numpy as np

from mgslam.io.structure_file import StructurePlane


def room_boundary(
    endpoints_m: np.ndarray, planes: list[StructurePlane], inside_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)``: 2-vectors, the completion rectangle on Manhattan x, y (metres).

    Args:
        endpoints_m: K×3 line endpoints in the Manhattan frame (K >= 1).
        planes: the room's planes; a ``wall`` plane on axis 0 or 1 bounds the side of ``inside_m``
            it is on.
        inside_m: a point inside the room (Manhattan x, y; e.g. the mean camera centre).
    """
    lo, hi = endpoints_m[:, :2].min(axis=0), endpoints_m[:, :2].max(axis=0)
    for wall in (p for p in planes if p.kind == "wall" and p.axis in (0, 1)):
        if wall.offset_m < inside_m[wall.axis]:
            lo[wall.axis] = wall.offset_m
        else:
            hi[wall.axis] = wall.offset_m
    return lo, hi
