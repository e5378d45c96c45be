"""The scene presets: room (default), textureless, partial, loop, multiroom, two_rooms_same_layout,
and the harder textureless variants ``bare`` and ``bare_fast``.

Each preset is a function of a random generator and the texture size that returns a
:class:`~mgslam.datasets.synthetic.scene.Scene`. The seed varies sizes, materials, colours,
furniture, decor and the Manhattan rotation; the preset fixes the kind of scene.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mgslam.datasets.synthetic import textures as tex
from mgslam.datasets.synthetic.decor import hang_posters, lay_rug
from mgslam.datasets.synthetic.furniture import (
    Footprint,
    FurnitureMaterials,
    door_zones,
    free_table,
    furnish_room,
)
from mgslam.datasets.synthetic.layout import Door, Room, build_architecture, ceiling_lights
from mgslam.datasets.synthetic.lighting import LightingStyle
from mgslam.datasets.synthetic.scene import DoorStop, RoomStop, Scene, SceneAssembler, Tour, random_rotation

WALL_THICKNESS_M = 0.12
PAINTS = np.array(
    [
        [0.90, 0.89, 0.85],
        [0.82, 0.84, 0.86],
        [0.86, 0.80, 0.70],
        [0.72, 0.80, 0.86],
        [0.76, 0.82, 0.72],
        [0.88, 0.78, 0.74],
        [0.66, 0.68, 0.70],
    ]
)


def _paint(asm: SceneAssembler, rng: np.random.Generator, size: int, name: str = "paint") -> int:
    return asm.material(tex.plain(rng, size, PAINTS[rng.integers(len(PAINTS))], name))


def _furniture_materials(
    asm: SceneAssembler, rng: np.random.Generator, size: int, plain: bool
) -> FurnitureMaterials:
    """Textured furniture (wood, fabric, books, cartons) or, for ``plain``, painted surfaces only."""
    small = size // 2

    def flat(colour, name):
        return asm.material(tex.plain(rng, small, np.asarray(colour), name))

    painted = flat(PAINTS[rng.integers(len(PAINTS))] * 0.95, "painted furniture")
    metal = flat([0.55, 0.56, 0.58], "metal")
    if plain:
        body = flat([0.78, 0.74, 0.68], "plain furniture")
        return FurnitureMaterials(body, painted, body, (painted,), metal, body, metal)
    return FurnitureMaterials(
        wood=asm.material(tex.wood_laminate(rng, size)),
        painted=painted,
        fabric=asm.material(tex.fabric(rng, small)),
        books=tuple(asm.material(tex.books(rng, small)) for _ in range(3)),
        screen=asm.material(tex.screen(rng, small)),
        cardboard=asm.material(tex.cardboard(rng, small)),
        metal=metal,
    )


def _table_spot(room: Room, avoid: list[Footprint], size_xy, rng: np.random.Generator, near: np.ndarray):
    """A free spot for a free-standing table close to ``near``, 0.6 m clear of ``avoid``."""
    for _ in range(200):
        centre = near + rng.uniform(-0.6, 0.6, 2)
        probe = Footprint(
            "table", tuple(centre - np.asarray(size_xy) / 2), tuple(centre + np.asarray(size_xy) / 2), 0.0
        )
        inside = room.contains(np.stack([probe.lo_m, probe.hi_m]), margin_m=0.8).all()
        if inside and not any(probe.overlaps(fp, 0.6) for fp in avoid):
            return centre
    return None


def _living_room(asm, rooms, doors, room_id, rng, size, mats, n_pieces, posters, table=True, rug=True):
    """Furniture, posters, a rug and a coffee table in one room; returns the footprints."""
    footprints = furnish_room(asm.builder, rooms, doors, room_id, rng, mats, n_pieces)
    room = rooms[room_id]
    centre = room.centre_m + rng.uniform(-0.3, 0.3, 2)
    if rug:
        rug_size = (rng.uniform(1.5, 2.2), rng.uniform(1.1, 1.6))
        lay_rug(asm.builder, room_id, centre, rug_size, asm.material(tex.rug(rng, size // 2)))
    if table:
        table_size = (rng.uniform(0.8, 1.1), rng.uniform(0.5, 0.7))
        spot = _table_spot(room, footprints + door_zones(rooms, doors), table_size, rng, centre)
        if spot is not None:
            footprints.append(
                free_table(asm.builder, room, room_id, spot, table_size, mats, rng.uniform(0.42, 0.5))
            )
    if posters:
        materials = [asm.material(tex.poster(rng, size // 2, i)) for i in range(posters)]
        plain_sides = tuple(s for s, m in room.walls.items() if not asm.materials[m].textured)
        hang_posters(
            asm.builder, rooms, doors, room_id, footprints, materials, rng, plain_sides or tuple(room.walls)
        )
    return footprints


def _finish(
    asm,
    preset,
    rooms,
    doors,
    footprints,
    rng,
    tour,
    default_frames,
    size,
    trim_colour=None,
    window_light=False,
    lighting=None,
    lens_blur_px=0.0,
) -> Scene:
    trim_colour = np.array([0.93, 0.93, 0.91]) if trim_colour is None else trim_colour
    trim = asm.material(tex.plain(rng, size // 4, trim_colour, "trim"))
    build_architecture(asm.builder, rooms, doors, trim)
    fixture = asm.material(tex.plain(rng, size // 4, np.array([0.98, 0.98, 0.97]), "light panel"))
    lights = ceiling_lights(rooms, asm.builder, fixture)
    if window_light:  # a third light per room: daylight through a window in one wall
        lights = np.concatenate([lights, _window_lights(rooms, rng)], axis=1)
    return asm.finish(
        lighting=lighting or LightingStyle(),
        lens_blur_px=lens_blur_px,
        preset=preset,
        rooms=rooms,
        doors=doors,
        footprints=footprints,
        lights_m=lights,
        world_from_manhattan=random_rotation(rng),
        tour=tour,
        default_frames=default_frames,
    )


def _window_lights(rooms: list[Room], rng: np.random.Generator) -> np.ndarray:
    """R×1×3 lights 0.3 m inside the middle of a random wall of each room, 1.6 m up."""
    out = []
    for room in rooms:
        lo, hi = np.asarray(room.lo_m), np.asarray(room.hi_m)
        xy = 0.5 * (lo + hi)
        axis, end = int(rng.integers(2)), int(rng.integers(2))
        xy[axis] = lo[axis] + 0.3 if end == 0 else hi[axis] - 0.3
        out.append([[xy[0], xy[1], 1.6]])
    return np.asarray(out, np.float64)


def _walls(main: int, accent: int | None = None, accent_side: str = "S") -> dict[str, int]:
    walls = {side: main for side in "WESN"}
    if accent is not None:
        walls[accent_side] = accent
    return walls


def _room_and_study(asm, rng, size, plain: bool, width_range=(4.6, 5.8), depth_range=(3.8, 4.6)):
    """A main room with a study behind a door in its east wall."""
    w, d, h = rng.uniform(*width_range), rng.uniform(*depth_range), rng.uniform(2.6, 2.85)
    paint = _paint(asm, rng, size)
    if plain:
        floor = asm.material(tex.plain(rng, size, np.array([0.62, 0.62, 0.60]), "linoleum"))
        ceiling = asm.material(tex.plain(rng, size, np.array([0.92, 0.92, 0.90]), "ceiling paint"))
        accent = _paint(asm, rng, size, "accent paint")
        study_floor, study_ceiling = floor, ceiling
    else:
        floor = asm.material(tex.wood_floor(rng, size))
        ceiling = asm.material(tex.plain(rng, size, np.array([0.92, 0.92, 0.90]), "ceiling paint"))
        accent = asm.material(tex.brick(rng, size))
        study_floor = asm.material(tex.tiles(rng, size) if rng.uniform() < 0.5 else tex.carpet(rng, size))
        study_ceiling = asm.material(tex.ceiling_panels(rng, size))
    main = Room(
        "main", (0.0, 0.0), (w, d), h, floor, ceiling, _walls(paint, accent, str(rng.choice(["S", "N"])))
    )
    sw, sd = rng.uniform(2.2, 2.8), rng.uniform(2.6, 3.2)
    y0 = rng.uniform(-0.5, d - sd + 0.5)
    x0 = w + WALL_THICKNESS_M
    study = Room(
        "study", (x0, y0), (x0 + sw, y0 + sd), h, study_floor, study_ceiling, _walls(_paint(asm, rng, size))
    )
    lo, hi = max(0.0, y0) + 0.7, min(d, y0 + sd) - 0.7
    door = Door(0, 1, "x", rng.uniform(lo, hi))
    return [main, study], [door]


def room(rng: np.random.Generator, size: int) -> Scene:
    """A furnished living room (wood floor, brick accent wall, posters, rug) with a study next door."""
    asm = SceneAssembler()
    rooms, doors = _room_and_study(asm, rng, size, plain=False)
    mats = _furniture_materials(asm, rng, size, plain=False)
    footprints = _living_room(asm, rooms, doors, 0, rng, size, mats, n_pieces=6, posters=3)
    footprints += furnish_room(asm.builder, rooms, doors, 1, rng, mats, 2, kinds=("shelf", "desk"))
    tour = Tour((RoomStop(0, 6),))
    return _finish(asm, "room", rooms, doors, footprints, rng, tour, 300, size)


def textureless(rng: np.random.Generator, size: int) -> Scene:
    """The same kind of room with plain paint, plain floor and plain furniture: edges and lines only."""
    asm = SceneAssembler()
    rooms, doors = _room_and_study(asm, rng, size, plain=True)
    mats = _furniture_materials(asm, rng, size, plain=True)
    footprints = furnish_room(asm.builder, rooms, doors, 0, rng, mats, 4, kinds=("cabinet", "cartons"))
    table_size = (1.0, 0.6)
    spot = _table_spot(rooms[0], footprints + door_zones(rooms, doors), table_size, rng, rooms[0].centre_m)
    if spot is not None:
        footprints.append(free_table(asm.builder, rooms[0], 0, spot, table_size, mats))
    tour = Tour((RoomStop(0, 6),))
    return _finish(asm, "textureless", rooms, doors, footprints, rng, tour, 300, size)


def partial(rng: np.random.Generator, size: int) -> Scene:
    """A long room scanned from its middle at eye height, pitched 5-12 deg down: the camera sees every
    wall (and the lines along them) but not the floor around itself nor most of it behind furniture."""
    asm = SceneAssembler()
    rooms, doors = _room_and_study(
        asm, rng, size, plain=False, width_range=(6.8, 7.6), depth_range=(4.4, 5.0)
    )
    mats = _furniture_materials(asm, rng, size, plain=False)
    footprints = _living_room(asm, rooms, doors, 0, rng, size, mats, n_pieces=8, posters=4)
    main = rooms[0]
    lo, hi = np.asarray(main.lo_m), np.asarray(main.hi_m)
    region = (tuple(lo + [0.25, 0.2] * (hi - lo)), tuple(lo + [0.75, 0.8] * (hi - lo)))
    tour = Tour((RoomStop(0, 6, region_m=region),), pitch_deg=(-12.0, -5.0), height_m=(1.5, 1.7))
    return _finish(asm, "partial", rooms, doors, footprints, rng, tour, 300, size)


def loop(rng: np.random.Generator, size: int) -> Scene:
    """Two rooms joined by two doors; the path leaves through one, returns through the other to its start."""
    asm = SceneAssembler()
    d, h = rng.uniform(4.2, 5.0), rng.uniform(2.6, 2.85)
    wa, wb = rng.uniform(4.2, 5.0), rng.uniform(3.8, 4.6)
    a = Room(
        "west",
        (0.0, 0.0),
        (wa, d),
        h,
        asm.material(tex.wood_floor(rng, size)),
        asm.material(tex.plain(rng, size, np.array([0.92, 0.92, 0.9]), "ceiling paint")),
        _walls(_paint(asm, rng, size), asm.material(tex.brick(rng, size)), "W"),
    )
    b = Room(
        "east",
        (wa + WALL_THICKNESS_M, 0.0),
        (wa + WALL_THICKNESS_M + wb, d),
        h,
        asm.material(tex.tiles(rng, size)),
        asm.material(tex.ceiling_panels(rng, size)),
        _walls(_paint(asm, rng, size)),
    )
    rooms = [a, b]
    doors = [Door(0, 1, "x", rng.uniform(0.9, 0.3 * d)), Door(0, 1, "x", rng.uniform(0.7 * d, d - 0.9))]
    mats = _furniture_materials(asm, rng, size, plain=False)
    footprints = _living_room(asm, rooms, doors, 0, rng, size, mats, n_pieces=5, posters=2)
    footprints += _living_room(asm, rooms, doors, 1, rng, size, mats, n_pieces=4, posters=2, rug=False)
    south = ((0.0, 0.0), (wa, 0.5 * d))
    north = ((0.0, 0.5 * d), (wa, d))
    tour = Tour(
        (
            RoomStop(0, 2, region_m=south),
            DoorStop(0),
            RoomStop(1, 3),
            DoorStop(1, forward=False),
            RoomStop(0, 2, region_m=north),
        ),
        closed=True,
    )
    return _finish(asm, "loop", rooms, doors, footprints, rng, tour, 600, size)


def two_rooms_same_layout(rng: np.random.Generator, size: int) -> Scene:
    """Two rooms of the same size and furniture plan side by side (pieces placed by the same random
    draws), each with its own paint, floor and furniture textures; the path crosses from the first to
    the second and never returns: a place recogniser must not take the second for the first."""
    asm = SceneAssembler()
    w, d, h = rng.uniform(4.0, 4.6), rng.uniform(3.8, 4.4), rng.uniform(2.6, 2.85)
    rooms = [
        Room(
            name,
            (x0, 0.0),
            (x0 + w, d),
            h,
            asm.material(floor(rng, size)),
            asm.material(tex.plain(rng, size, np.array([0.92, 0.92, 0.9]), "ceiling paint")),
            _walls(_paint(asm, rng, size)),
        )
        for name, x0, floor in (("first", 0.0, tex.wood_floor), ("second", w + WALL_THICKNESS_M, tex.tiles))
    ]
    # One door in the middle of the shared wall keeps the two rooms' free zones alike.
    doors = [Door(0, 1, "x", 0.5 * d)]
    plan = int(rng.integers(2**31))
    footprints: list[Footprint] = []
    for room_id in (0, 1):
        mats = _furniture_materials(asm, rng, size, plain=False)
        footprints += furnish_room(asm.builder, rooms, doors, room_id, np.random.default_rng(plan), mats, 5)
    tour = Tour((RoomStop(0, 2), DoorStop(0), RoomStop(1, 2)))
    return _finish(asm, "two_rooms_same_layout", rooms, doors, footprints, rng, tour, 450, size)


def multiroom(rng: np.random.Generator, size: int) -> Scene:
    """A living room with a kitchen to the east and a bedroom to the north."""
    asm = SceneAssembler()
    h = rng.uniform(2.6, 2.85)
    wa, da = rng.uniform(4.6, 5.4), rng.uniform(4.0, 4.6)
    ceiling = asm.material(tex.plain(rng, size, np.array([0.92, 0.92, 0.9]), "ceiling paint"))
    living = Room(
        "living",
        (0.0, 0.0),
        (wa, da),
        h,
        asm.material(tex.wood_floor(rng, size)),
        ceiling,
        _walls(_paint(asm, rng, size), asm.material(tex.brick(rng, size)), "W"),
    )
    kx = wa + WALL_THICKNESS_M
    kitchen = Room(
        "kitchen",
        (kx, 0.3),
        (kx + rng.uniform(3.0, 3.6), da - 0.2),
        h,
        asm.material(tex.tiles(rng, size)),
        asm.material(tex.ceiling_panels(rng, size)),
        _walls(_paint(asm, rng, size), asm.material(tex.tiles(rng, size, tile_m=0.15)), "E"),
    )
    by = da + WALL_THICKNESS_M
    bedroom = Room(
        "bedroom",
        (0.4, by),
        (rng.uniform(3.8, 4.4), by + rng.uniform(3.0, 3.6)),
        h,
        asm.material(tex.carpet(rng, size)),
        ceiling,
        _walls(_paint(asm, rng, size)),
    )
    rooms = [living, kitchen, bedroom]
    doors = [Door(0, 1, "x", rng.uniform(1.3, da - 1.3)), Door(0, 2, "y", rng.uniform(1.4, 2.8))]
    mats = _furniture_materials(asm, rng, size, plain=False)
    footprints = _living_room(asm, rooms, doors, 0, rng, size, mats, n_pieces=5, posters=2)
    footprints += furnish_room(asm.builder, rooms, doors, 1, rng, mats, 4, kinds=("cabinet", "cartons"))
    footprints += _living_room(asm, rooms, doors, 2, rng, size, mats, n_pieces=3, posters=2, table=False)
    tour = Tour(
        (
            RoomStop(0, 2),
            DoorStop(0),
            RoomStop(1, 3),
            DoorStop(0, forward=False),
            RoomStop(0, 1),
            DoorStop(1),
            RoomStop(2, 3),
        )
    )
    return _finish(asm, "multiroom", rooms, doors, footprints, rng, tour, 900, size)


def _bare(rng: np.random.Generator, size: int, preset: str, frames: int) -> Scene:
    """A bigger plain room (and study) in low-contrast paint, seen from close up while turning fast.

    Walls in one paint with a barely different accent wall, a pale floor with faint 30-60 cm
    tiles, furniture painted nearly the wall colour, darker skirting and door trims; soft light
    (little ambient, two ceiling lamps and a window light that fall off over ~1.6 m); a lens
    blur; the camera looks at the nearest piece of furniture or room corner from about a metre,
    turns fast between views and shakes with hand tremor.
    """
    asm = SceneAssembler()
    base = PAINTS[rng.integers(len(PAINTS))]

    def paint(scale: float, name: str, small: bool = False) -> int:
        colour = np.clip(base * scale + rng.uniform(-0.015, 0.015, 3), 0, 1)
        return asm.material(tex.plain(rng, size // 2 if small else size, colour, name))

    w, d, h = rng.uniform(5.2, 6.4), rng.uniform(4.4, 5.2), rng.uniform(2.6, 2.9)
    floor_colour = np.clip(np.array([0.80, 0.78, 0.74]) + rng.uniform(-0.04, 0.04, 3), 0, 1)
    floor = asm.material(
        tex.tiles(rng, size, floor_colour, tile_m=rng.uniform(0.3, 0.6), grout_contrast=0.06)
    )
    ceiling = asm.material(tex.plain(rng, size, np.array([0.92, 0.92, 0.90]), "ceiling paint"))
    walls = paint(1.0, "paint")
    main = Room(
        "main", (0.0, 0.0), (w, d), h, floor, ceiling, _walls(walls, paint(0.93, "accent paint"), "N")
    )
    sw, sd = rng.uniform(2.2, 2.8), rng.uniform(2.6, 3.2)
    y0 = rng.uniform(-0.5, d - sd + 0.5)
    x0 = w + WALL_THICKNESS_M
    study = Room("study", (x0, y0), (x0 + sw, y0 + sd), h, floor, ceiling, _walls(paint(0.97, "paint")))
    lo, hi = max(0.0, y0) + 0.7, min(d, y0 + sd) - 0.7
    rooms, doors = [main, study], [Door(0, 1, "x", rng.uniform(lo, hi))]
    body = paint(0.95, "plain furniture", small=True)
    top = paint(0.9, "painted furniture", small=True)
    metal = asm.material(tex.plain(rng, size // 2, np.array([0.6, 0.6, 0.6]), "metal"))
    mats = FurnitureMaterials(body, top, body, (top,), metal, body, metal)
    footprints = furnish_room(asm.builder, rooms, doors, 0, rng, mats, 4, kinds=("cabinet", "cartons"))
    table_size = (rng.uniform(0.9, 1.2), rng.uniform(0.55, 0.75))
    spot = _table_spot(main, footprints + door_zones(rooms, doors), table_size, rng, main.centre_m)
    if spot is not None:
        footprints.append(free_table(asm.builder, main, 0, spot, table_size, mats))
    tour = Tour(
        (RoomStop(0, 6),),
        pitch_deg=(-40.0, -10.0),
        height_m=(1.2, 1.55),
        rotation_m_per_rad=0.6,
        tremor_deg=0.35,
        look="close",
    )
    return _finish(
        asm,
        preset,
        rooms,
        doors,
        footprints,
        rng,
        tour,
        frames,
        size,
        trim_colour=np.clip(base * 0.55, 0, 1),
        lighting=LightingStyle(ambient=0.16, fill=0.08, power=0.75, falloff_m=1.6),
        lens_blur_px=0.9,
        window_light=True,
    )


def bare(rng: np.random.Generator, size: int) -> Scene:
    """The harder textureless room (see :func:`_bare`), 300 frames."""
    return _bare(rng, size, "bare", 300)


def bare_fast(rng: np.random.Generator, size: int) -> Scene:
    """:func:`bare` walked and turned 1.25 times faster: the same tour in 240 frames."""
    return _bare(rng, size, "bare_fast", 240)


PRESETS: dict[str, Callable[[np.random.Generator, int], Scene]] = {
    "room": room,
    "textureless": textureless,
    "partial": partial,
    "loop": loop,
    "multiroom": multiroom,
    "two_rooms_same_layout": two_rooms_same_layout,
    "bare": bare,
    "bare_fast": bare_fast,
}
