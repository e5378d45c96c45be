"""The rectangle over which floor and ceiling are completed (paper Algorithm 1, last line).

The paper's boundary is the min / max of the calibrated line endpoints on the two horizontal
axes. Here it is intersected with the walls where walls were found, so nothing is added outside
the room (segments seen through a door end beyond the wall), and an edge that stops short of a wall
by less than ``wall_snap_m`` is extended to it (segments end a little before the corners).
"""

from __future__ import annotations

import numpy as np

from mgslam.io.structure_file import StructurePlane


def room_boundary(
    endpoints_m: np.ndarray, planes: list[StructurePlane], wall_snap_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)``: 2-vectors, the completion rectangle on Manhattan x, y (metres).

    Args:
        endpoints_m: K×3 line endpoints in the Manhattan frame (K >= 1).
        planes: the room's planes; ``wall`` planes on axes 0 and 1 bound the rectangle.
        wall_snap_m: see the module docstring.
    """
    lo, hi = endpoints_m[:, :2].min(axis=0), endpoints_m[:, :2].max(axis=0)
    for wall in (p for p in planes if p.kind == "wall" and p.axis in (0, 1)):
        a, w = wall.axis, wall.offset_m
        centre = 0.5 * (lo[a] + hi[a])
        if w < centre and lo[a] < w + wall_snap_m:
            lo[a] = w
        elif w >= centre and hi[a] > w - wall_snap_m:
            hi[a] = w
    return lo, hi
