"""Flat decor: posters a few millimetres in front of the walls and rugs just above the floor.

Posters are labelled ``wall`` and rugs ``floor``: they lie within 5 mm of those planes.
"""

from __future__ import annotations

import numpy as np

from mgslam.datasets.synthetic.furniture import Footprint
from mgslam.datasets.synthetic.geometry import MeshBuilder
from mgslam.datasets.synthetic.layout import FLOOR, SIDES, TRIM_M, WALL, Door, Room, door_openings

POSTER_OFFSET_M = 0.004
RUG_HEIGHT_M = 0.004


def _blocked_on_side(
    room: Room, side: str, footprints: list[Footprint], z_bottom: float
) -> list[tuple[float, float]]:
    """Intervals along a wall covered by furniture that reaches above ``z_bottom``."""
    axis, sign = SIDES[side]
    n = 0 if axis == "x" else 1
    offset, _, _ = room.side_span(side)
    out = []
    for fp in footprints:
        near = fp.lo_m[n] if sign > 0 else fp.hi_m[n]
        if fp.height_m > z_bottom and abs(near - offset) < 0.1:
            out.append((fp.lo_m[1 - n], fp.hi_m[1 - n]))
    return out


def hang_posters(
    builder: MeshBuilder,
    rooms: list[Room],
    doors: list[Door],
    room_id: int,
    footprints: list[Footprint],
    poster_materials: list[int],
    rng: np.random.Generator,
    sides: tuple[str, ...] = tuple(SIDES),
) -> int:
    """Hangs one poster per material on the given wall sides where there is room; returns how many."""
    room = rooms[room_id]
    taken: dict[str, list[tuple[float, float]]] = {s: [] for s in sides}
    hung = 0
    for material in poster_materials:
        for _attempt in range(40):
            side = str(rng.choice(sides))
            width = rng.uniform(0.45, 0.9)
            height = width * rng.choice([0.7, 1.0, 1.4])
            z0 = rng.uniform(1.0, 1.5)
            _, start, end = room.side_span(side)
            if end - start < width + 0.3:
                continue
            s0 = rng.uniform(start + 0.15, end - 0.15 - width)
            blocked = [
                (a - TRIM_M[0], b + TRIM_M[0])
                for a, b in (d.span() for d in door_openings(rooms, doors, room_id, side))
            ]
            blocked += _blocked_on_side(room, side, footprints, z0) + taken[side]
            if any(s0 < b + 0.1 and a - 0.1 < s0 + width for a, b in blocked):
                continue
            axis, sign = SIDES[side]
            offset, _, _ = room.side_span(side)
            lo, hi = (
                ((s0, z0), (s0 + width, z0 + height))
                if axis == "x"
                else ((z0, s0), (z0 + height, s0 + width))
            )
            builder.add_rect(
                axis, sign, offset + sign * POSTER_OFFSET_M, lo, hi, WALL, material, room_id, unit_uv=True
            )
            taken[side].append((s0, s0 + width))
            hung += 1
            break
    return hung


def lay_rug(
    builder: MeshBuilder, room_id: int, centre_xy: np.ndarray, size_xy: tuple[float, float], material: int
) -> None:
    """A rug quad ``RUG_HEIGHT_M`` above the floor."""
    lo = (centre_xy[0] - size_xy[0] / 2, centre_xy[1] - size_xy[1] / 2)
    hi = (centre_xy[0] + size_xy[0] / 2, centre_xy[1] + size_xy[1] / 2)
    builder.add_rect("z", 1, RUG_HEIGHT_M, lo, hi, FLOOR, material, room_id, unit_uv=True)
