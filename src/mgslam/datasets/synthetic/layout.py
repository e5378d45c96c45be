"""Rooms and doors: the architecture of a scene (floors, ceilings, walls with openings, trims).

Rooms are axis-aligned rectangles of the Manhattan frame (z up, floor at z = 0). Two rooms that
share a wall are separated by the wall thickness; a door is an opening through that wall with
jambs, a lintel and a threshold, so every surface that can be seen is in the mesh and nothing
that cannot be seen (wall interiors, outer faces) is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.datasets.synthetic.geometry import MeshBuilder
from mgslam.types import SEMANTIC_CLASSES

FLOOR, CEILING, WALL = SEMANTIC_CLASSES["floor"], SEMANTIC_CLASSES["ceiling"], SEMANTIC_CLASSES["wall"]
#: Wall sides of a room: the axis of the wall normal, the sign of the inward normal.
SIDES = {"W": ("x", 1), "E": ("x", -1), "S": ("y", 1), "N": ("y", -1)}
SKIRTING_M = (0.08, 0.015)  # height, thickness
TRIM_M = (0.06, 0.015)  # door architrave width, thickness


@dataclass(frozen=True)
class Room:
    """An axis-aligned room.

    Attributes:
        lo_m, hi_m: inner corners (x, y) in the Manhattan frame, metres.
        height_m: floor-to-ceiling height.
        floor, ceiling: material indices; walls: material per side, ``{"W": m, ...}``.
    """

    name: str
    lo_m: tuple[float, float]
    hi_m: tuple[float, float]
    height_m: float
    floor: int
    ceiling: int
    walls: dict[str, int]

    def side_span(self, side: str) -> tuple[float, float, float]:
        """``(offset along the normal axis, start, end along the wall)`` of one wall side."""
        axis, sign = SIDES[side]
        n = 0 if axis == "x" else 1
        offset = self.lo_m[n] if sign > 0 else self.hi_m[n]
        return offset, self.lo_m[1 - n], self.hi_m[1 - n]

    def contains(self, xy: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Whether N×2 points lie inside the room shrunk by ``margin_m``."""
        lo, hi = np.asarray(self.lo_m) + margin_m, np.asarray(self.hi_m) - margin_m
        return np.all((xy >= lo) & (xy <= hi), axis=-1)

    @property
    def centre_m(self) -> np.ndarray:
        return 0.5 * (np.asarray(self.lo_m) + np.asarray(self.hi_m))


@dataclass(frozen=True)
class Door:
    """An opening through the wall between rooms ``room_a`` (lower coordinate) and ``room_b``.

    Attributes:
        axis: "x" when the wall is perpendicular to x (rooms side by side along x), else "y".
        centre_m: position of the opening's centre along the wall.
    """

    room_a: int
    room_b: int
    axis: str
    centre_m: float
    width_m: float = 1.0
    height_m: float = 2.05

    def span(self) -> tuple[float, float]:
        return self.centre_m - self.width_m / 2, self.centre_m + self.width_m / 2

    def passage(self, rooms: list[Room]) -> tuple[float, float]:
        """The wall's extent along ``axis``: from room_a's wall face to room_b's."""
        n = 0 if self.axis == "x" else 1
        return rooms[self.room_a].hi_m[n], rooms[self.room_b].lo_m[n]

    def contains(self, rooms: list[Room], xy: np.ndarray) -> np.ndarray:
        """Whether …×2 points lie in the opening's floor rectangle inside the wall."""
        a, b = self.passage(rooms)
        c0, c1 = self.span()
        n = 0 if self.axis == "x" else 1
        return (xy[..., n] >= a) & (xy[..., n] <= b) & (xy[..., 1 - n] >= c0) & (xy[..., 1 - n] <= c1)

    def approach_zone(self, rooms: list[Room], depth_m: float = 1.4, margin_m: float = 0.5):
        """``(lo, hi)`` floor rectangle kept free of furniture on both sides of the opening."""
        a, b = self.passage(rooms)
        c0, c1 = self.span()
        along = (a - depth_m, b + depth_m)
        across = (c0 - margin_m, c1 + margin_m)
        if self.axis == "x":
            return (along[0], across[0]), (along[1], across[1])
        return (across[0], along[0]), (across[1], along[1])

    def centre_xy(self, rooms: list[Room]) -> np.ndarray:
        """Centre of the opening in the wall (x, y)."""
        a, b = self.passage(rooms)
        mid = 0.5 * (a + b)
        return np.array([mid, self.centre_m] if self.axis == "x" else [self.centre_m, mid])


def _add_wall_rect(
    builder: MeshBuilder,
    room: Room,
    side: str,
    along: tuple[float, float],
    z: tuple[float, float],
    room_id: int,
) -> None:
    axis, sign = SIDES[side]
    offset, _, _ = room.side_span(side)
    if axis == "x":  # cyclic order (y, z)
        lo, hi = (along[0], z[0]), (along[1], z[1])
    else:  # cyclic order (z, x)
        lo, hi = (z[0], along[0]), (z[1], along[1])
    builder.add_rect(axis, sign, offset, lo, hi, WALL, room.walls[side], room_id)


def side_box(
    room: Room, side: str, along: tuple[float, float], depth: tuple[float, float], z: tuple[float, float]
):
    """Manhattan ``(lo, hi)`` corners of a box given along a wall, by distance from it and height."""
    axis, sign = SIDES[side]
    offset, _, _ = room.side_span(side)
    d0, d1 = sorted((offset + sign * depth[0], offset + sign * depth[1]))
    if axis == "x":
        return (d0, along[0], z[0]), (d1, along[1], z[1])
    return (along[0], d0, z[0]), (along[1], d1, z[1])


def door_openings(rooms: list[Room], doors: list[Door], room_id: int, side: str) -> list[Door]:
    """The doors that cut the wall ``side`` of room ``room_id``."""
    out = []
    for door in doors:
        if door.room_a == room_id and side == ("E" if door.axis == "x" else "N"):
            out.append(door)
        elif door.room_b == room_id and side == ("W" if door.axis == "x" else "S"):
            out.append(door)
    return sorted(out, key=lambda d: d.centre_m)


def _wall_with_openings(
    builder, room: Room, room_id: int, side: str, openings: list[Door], trim: int
) -> None:
    _, start, end = room.side_span(side)
    cursor = start
    pieces = []
    for door in openings:
        c0, c1 = door.span()
        pieces.append((cursor, c0))
        _add_wall_rect(builder, room, side, (c0, c1), (door.height_m, room.height_m), room_id)
        cursor = c1
    pieces.append((cursor, end))
    height, thick = SKIRTING_M
    for a, b in pieces:
        _add_wall_rect(builder, room, side, (a, b), (0.0, room.height_m), room_id)
        lo, hi = side_box(room, side, (a, b), (0.0, thick), (0.0, height))
        builder.add_box(lo, hi, WALL, trim, room_id)
    width, thick = TRIM_M
    for door in openings:
        c0, c1 = door.span()
        for along, z in (
            ((c0 - width, c0), (0.0, door.height_m + width)),
            ((c1, c1 + width), (0.0, door.height_m + width)),
            ((c0, c1), (door.height_m, door.height_m + width)),
        ):
            lo, hi = side_box(room, side, along, (0.0, thick), z)
            builder.add_box(lo, hi, WALL, trim, room_id)


def _door_passage(builder: MeshBuilder, rooms: list[Room], door: Door) -> None:
    """Jambs, lintel and threshold inside the wall thickness."""
    a, b = door.passage(rooms)
    c0, c1 = door.span()
    room_a = rooms[door.room_a]
    wall_mat = room_a.walls["E" if door.axis == "x" else "N"]
    h = door.height_m
    if door.axis == "x":  # passage along x; jambs are y-faces
        builder.add_rect("y", 1, c0, (0.0, a), (h, b), WALL, wall_mat, door.room_a)
        builder.add_rect("y", -1, c1, (0.0, a), (h, b), WALL, wall_mat, door.room_a)
        builder.add_rect("z", -1, h, (a, c0), (b, c1), WALL, wall_mat, door.room_a)
        builder.add_rect("z", 1, 0.0, (a, c0), (b, c1), FLOOR, room_a.floor, door.room_a)
    else:  # passage along y; jambs are x-faces
        builder.add_rect("x", 1, c0, (a, 0.0), (b, h), WALL, wall_mat, door.room_a)
        builder.add_rect("x", -1, c1, (a, 0.0), (b, h), WALL, wall_mat, door.room_a)
        builder.add_rect("z", -1, h, (c0, a), (c1, b), WALL, wall_mat, door.room_a)
        builder.add_rect("z", 1, 0.0, (c0, a), (c1, b), FLOOR, room_a.floor, door.room_a)


def check_layout(rooms: list[Room], doors: list[Door]) -> None:
    """Raises ValueError when a door does not join two rooms that share a wall."""
    for door in doors:
        n = 0 if door.axis == "x" else 1
        a, b = rooms[door.room_a], rooms[door.room_b]
        if not 0 < b.lo_m[n] - a.hi_m[n] < 0.5:
            raise ValueError(
                f"door {door}: rooms {a.name} and {b.name} do not share a wall along {door.axis}"
            )
        c0, c1 = door.span()
        for room in (a, b):
            if not room.lo_m[1 - n] + 0.1 < c0 < c1 < room.hi_m[1 - n] - 0.1:
                raise ValueError(f"door {door}: opening leaves the wall of room {room.name}")
            if door.height_m >= room.height_m - 0.1:
                raise ValueError(f"door {door}: higher than room {room.name}")


def build_architecture(builder: MeshBuilder, rooms: list[Room], doors: list[Door], trim: int) -> None:
    """Adds floors, ceilings, walls (cut by the doors), skirting, door trims and passages."""
    check_layout(rooms, doors)
    for room_id, room in enumerate(rooms):
        builder.add_rect("z", 1, 0.0, room.lo_m, room.hi_m, FLOOR, room.floor, room_id)
        builder.add_rect("z", -1, room.height_m, room.lo_m, room.hi_m, CEILING, room.ceiling, room_id)
        for side in SIDES:
            _wall_with_openings(
                builder, room, room_id, side, door_openings(rooms, doors, room_id, side), trim
            )
    for door in doors:
        _door_passage(builder, rooms, door)


def ceiling_lights(rooms: list[Room], builder: MeshBuilder, fixture: int, drop_m: float = 0.35) -> np.ndarray:
    """Two light positions per room (R×2×3, Manhattan frame) with a flat fixture above each.

    The lights sit ``drop_m`` below square ceiling panels, spread along the room's long side.
    """
    lights = []
    for room_id, room in enumerate(rooms):
        lo, hi = np.asarray(room.lo_m), np.asarray(room.hi_m)
        size = hi - lo
        long_axis = int(np.argmax(size))
        pair = []
        for frac in (0.3, 0.7):
            xy = lo + 0.5 * size
            xy[long_axis] = lo[long_axis] + frac * size[long_axis]
            half = 0.3
            z0 = room.height_m - 0.03
            builder.add_box(
                (xy[0] - half, xy[1] - half, z0),
                (xy[0] + half, xy[1] + half, room.height_m),
                CEILING,
                fixture,
                room_id,
                omit=(("z", 1),),
            )
            pair.append([xy[0], xy[1], room.height_m - drop_m])
        lights.append(pair)
    return np.asarray(lights, np.float64)
