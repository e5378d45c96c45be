"""Furniture made of boxes: shelves with books, cabinets, desks with a screen, sofas, carton stacks
and free-standing tables; and their placement along the walls of a room.

Every piece is labelled ``object`` and reports its footprint, which hides the floor below it and
which the camera path keeps clear of.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mgslam.datasets.synthetic.geometry import MeshBuilder
from mgslam.datasets.synthetic.layout import SIDES, Door, Room, side_box
from mgslam.types import SEMANTIC_CLASSES

OBJECT = SEMANTIC_CLASSES["object"]
WALL_GAP_M = 0.02  # furniture stands this far from the wall, clear of the skirting


@dataclass(frozen=True)
class FurnitureMaterials:
    """Material indices the furniture uses."""

    wood: int
    painted: int
    fabric: int
    books: tuple[int, ...]
    screen: int
    cardboard: int
    metal: int


@dataclass(frozen=True)
class Footprint:
    """The floor rectangle (Manhattan x, y) a piece covers and its height, metres."""

    kind: str
    lo_m: tuple[float, float]
    hi_m: tuple[float, float]
    height_m: float

    def overlaps(self, other: Footprint, gap_m: float) -> bool:
        return all(
            self.lo_m[i] < other.hi_m[i] + gap_m and other.lo_m[i] < self.hi_m[i] + gap_m for i in range(2)
        )


@dataclass(frozen=True)
class _Slot:
    """Where a wall piece goes: room, side, the interval along the wall."""

    room: Room
    room_id: int
    side: str
    along: tuple[float, float]

    def box(self, builder: MeshBuilder, along, depth, z, material: int, front_material: int | None = None):
        lo, hi = side_box(self.room, self.side, along, (WALL_GAP_M + depth[0], WALL_GAP_M + depth[1]), z)
        builder.add_box(
            lo, hi, OBJECT, material, self.room_id, front_material=front_material, front=SIDES[self.side]
        )


def _shelf(
    builder: MeshBuilder, slot: _Slot, depth: float, rng: np.random.Generator, mats: FurnitureMaterials
):
    s0, s1 = slot.along
    height, t = rng.uniform(1.6, 2.0), 0.02
    body = mats.wood if rng.uniform() < 0.6 else mats.painted
    slot.box(builder, (s0, s0 + t), (0, depth), (0, height), body)
    slot.box(builder, (s1 - t, s1), (0, depth), (0, height), body)
    slot.box(builder, (s0 + t, s1 - t), (0, 0.012), (0, height), body)
    slot.box(builder, (s0 + t, s1 - t), (0, depth), (height - t, height), body)
    boards = np.linspace(0.08, height - t, int(rng.integers(4, 6)))
    for z0, z1 in itertools.pairwise(boards):
        slot.box(builder, (s0 + t, s1 - t), (0, depth), (z0 - t, z0), body)
        if rng.uniform() < 0.85:
            book_h = min(z1 - z0 - 0.03, rng.uniform(0.2, 0.3))
            slot.box(
                builder,
                (s0 + t + 0.01, s1 - t - rng.uniform(0.01, 0.2)),
                (0.02, depth - 0.03),
                (z0, z0 + book_h),
                mats.painted,
                front_material=int(rng.choice(mats.books)),
            )
    return height


def _cabinet(
    builder: MeshBuilder, slot: _Slot, depth: float, rng: np.random.Generator, mats: FurnitureMaterials
):
    s0, s1 = slot.along
    depth, height = depth - 0.015, rng.uniform(0.7, 0.9)
    body = mats.painted if rng.uniform() < 0.5 else mats.wood
    slot.box(builder, (s0, s1), (0, depth), (0.06, height - 0.03), body)
    slot.box(builder, (s0 + 0.03, s1 - 0.03), (0, depth - 0.03), (0, 0.06), mats.metal)
    slot.box(builder, (s0 - 0.01, s1 + 0.01), (0, depth + 0.015), (height - 0.03, height), mats.wood)
    n_doors = max(1, round((s1 - s0) / 0.5))
    edges = np.linspace(s0 + 0.01, s1 - 0.01, n_doors + 1)
    for a, b in itertools.pairwise(edges):
        slot.box(builder, (a + 0.003, b - 0.003), (depth, depth + 0.012), (0.08, height - 0.05), body)
    return height


def _desk(
    builder: MeshBuilder, slot: _Slot, depth: float, rng: np.random.Generator, mats: FurnitureMaterials
):
    s0, s1 = slot.along
    height = 0.74
    _table_parts(builder, slot, (s0, s1), (0.0, depth), height, mats)
    mid = 0.5 * (s0 + s1) + rng.uniform(-0.15, 0.15)
    slot.box(builder, (mid - 0.1, mid + 0.1), (0.12, 0.3), (height, height + 0.015), mats.metal)
    slot.box(builder, (mid - 0.025, mid + 0.025), (0.14, 0.17), (height, height + 0.12), mats.metal)
    slot.box(
        builder,
        (mid - 0.3, mid + 0.3),
        (0.17, 0.2),
        (height + 0.1, height + 0.45),
        mats.metal,
        front_material=mats.screen,
    )
    return height + 0.45


def _sofa(
    builder: MeshBuilder, slot: _Slot, depth: float, rng: np.random.Generator, mats: FurnitureMaterials
):
    s0, s1 = slot.along
    slot.box(builder, (s0, s1), (0, 0.2), (0, 0.85), mats.fabric)
    slot.box(builder, (s0, s0 + 0.18), (0.2, depth), (0, 0.6), mats.fabric)
    slot.box(builder, (s1 - 0.18, s1), (0.2, depth), (0, 0.6), mats.fabric)
    slot.box(builder, (s0 + 0.18, s1 - 0.18), (0.2, depth - 0.02), (0.1, 0.45), mats.fabric)
    return 0.85


def _cartons(
    builder: MeshBuilder, slot: _Slot, depth: float, rng: np.random.Generator, mats: FurnitureMaterials
):
    s0, s1 = slot.along
    z = 0.0
    for _ in range(int(rng.integers(1, 4))):
        h = rng.uniform(0.25, 0.5)
        inset = rng.uniform(0.0, 0.05, 2)
        slot.box(
            builder, (s0 + inset[0], s1 - inset[1]), (inset[1], depth - inset[0]), (z, z + h), mats.cardboard
        )
        z += h
    return z


def _table_parts(builder: MeshBuilder, slot: _Slot, along, depth, height: float, mats: FurnitureMaterials):
    """A top with four legs; used against a wall (desk) and free-standing."""
    s0, s1 = along
    d0, d1 = depth
    leg = 0.05
    slot.box(builder, (s0, s1), (d0, d1), (height - 0.04, height), mats.wood)
    for a in (s0 + 0.03, s1 - 0.03 - leg):
        for b in (d0 + 0.03, d1 - 0.03 - leg):
            slot.box(builder, (a, a + leg), (b, b + leg), (0, height - 0.04), mats.metal)


@dataclass(frozen=True)
class _Piece:
    """A kind of furniture: how to build it (returns its height), its size ranges and frequency."""

    build: Callable[[MeshBuilder, _Slot, float, np.random.Generator, FurnitureMaterials], float]
    width_m: tuple[float, float]
    depth_m: tuple[float, float]
    weight: float


PIECES: dict[str, _Piece] = {
    "shelf": _Piece(_shelf, (0.6, 1.2), (0.30, 0.36), 3.0),
    "cabinet": _Piece(_cabinet, (0.8, 1.6), (0.42, 0.52), 2.0),
    "desk": _Piece(_desk, (1.1, 1.5), (0.6, 0.7), 1.5),
    "sofa": _Piece(_sofa, (1.6, 2.2), (0.8, 0.9), 1.0),
    "cartons": _Piece(_cartons, (0.35, 0.6), (0.35, 0.55), 1.5),
}


def furnish_room(
    builder: MeshBuilder,
    rooms: list[Room],
    doors: list[Door],
    room_id: int,
    rng: np.random.Generator,
    mats: FurnitureMaterials,
    n_pieces: int,
    kinds: tuple[str, ...] = tuple(PIECES),
) -> list[Footprint]:
    """Places up to ``n_pieces`` pieces against the walls of one room, away from its doors."""
    room = rooms[room_id]
    placed: list[Footprint] = []
    keep_free = door_zones(rooms, doors)
    weights = np.array([PIECES[k].weight for k in kinds])
    for _ in range(n_pieces):
        kind = str(rng.choice(kinds, p=weights / weights.sum()))
        piece = PIECES[kind]
        for _attempt in range(30):
            side = str(rng.choice(list(SIDES)))
            _, start, end = room.side_span(side)
            width, depth = rng.uniform(*piece.width_m), rng.uniform(*piece.depth_m)
            if end - start < width + 0.1:
                continue
            s0 = rng.uniform(start + 0.05, end - 0.05 - width)
            probe = _footprint(kind, room, side, (s0, s0 + width), WALL_GAP_M + depth, 0.0)
            if any(probe.overlaps(other, 0.05) for other in placed) or any(
                probe.overlaps(zone, 0.0) for zone in keep_free
            ):
                continue
            height = piece.build(builder, _Slot(room, room_id, side, (s0, s0 + width)), depth, rng, mats)
            placed.append(_footprint(kind, room, side, (s0, s0 + width), WALL_GAP_M + depth, height))
            break
    return placed


def door_zones(rooms: list[Room], doors: list[Door]) -> list[Footprint]:
    """The floor in front of and behind every door, which furniture leaves free for walking."""
    return [Footprint("door zone", *door.approach_zone(rooms), 0.0) for door in doors]


def _footprint(kind: str, room: Room, side: str, along, depth_m: float, height_m: float) -> Footprint:
    lo, hi = side_box(room, side, along, (0.0, depth_m), (0.0, height_m))
    return Footprint(kind, (lo[0], lo[1]), (hi[0], hi[1]), height_m)


def free_table(
    builder: MeshBuilder,
    room: Room,
    room_id: int,
    centre_xy: np.ndarray,
    size_xy: tuple[float, float],
    mats: FurnitureMaterials,
    height_m: float = 0.75,
) -> Footprint:
    """A free-standing table centred at ``centre_xy`` (Manhattan x, y)."""
    slot = _Slot(room, room_id, "S", (0.0, 0.0))
    y_wall = room.lo_m[1] + WALL_GAP_M
    x0, x1 = centre_xy[0] - size_xy[0] / 2, centre_xy[0] + size_xy[0] / 2
    d0 = centre_xy[1] - size_xy[1] / 2 - y_wall
    _table_parts(builder, slot, (x0, x1), (d0, d0 + size_xy[1]), height_m, mats)
    return Footprint(
        "table", (x0, centre_xy[1] - size_xy[1] / 2), (x1, centre_xy[1] + size_xy[1] / 2), height_m
    )
