"""A finished synthetic scene: mesh, materials, rooms, furniture, lights, Manhattan rotation, tour."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mgslam.datasets.synthetic.furniture import Footprint
from mgslam.datasets.synthetic.geometry import MeshBuilder, SceneMesh
from mgslam.datasets.synthetic.layout import Door, Room
from mgslam.datasets.synthetic.lighting import LightingStyle
from mgslam.datasets.synthetic.textures import Material
from mgslam.geometry import quat_xyzw_to_matrix


@dataclass(frozen=True)
class RoomStop:
    """Part of a tour: ``n`` waypoints in a room (or a sub-rectangle of it), looking at the walls.

    Attributes:
        region_m: optional ``((x0, y0), (x1, y1))`` the waypoints stay in.
        yaw_deg: optional ``(lo, hi)`` range of viewing directions (Manhattan yaw, 0 = +x, ccw).
    """

    room: int
    n: int
    region_m: tuple[tuple[float, float], tuple[float, float]] | None = None
    yaw_deg: tuple[float, float] | None = None


@dataclass(frozen=True)
class DoorStop:
    """Part of a tour: walk through a door, from room_a to room_b when ``forward``."""

    door: int
    forward: bool = True


@dataclass(frozen=True)
class Tour:
    """How the hand-held camera moves through the scene.

    Attributes:
        stops: rooms and doors in the order visited.
        closed: the path returns to its start (a loop).
        pitch_deg: range of the downward look angle (negative = down) at room waypoints.
        height_m: range of camera heights above the floor.
        rotation_m_per_rad: turning on the spot takes as long as walking this far per radian
            (smaller = faster turns).
        tremor_deg: RMS of the hand tremor (0.8–8 Hz) added to the look angles, degrees.
        look: ``"across"`` (room waypoints look across the room at the walls) or ``"close"``
            (each looks at a nearby piece of furniture or a room corner from about a metre, so
            only a few plain objects and the room's junction lines are in view).
    """

    stops: tuple[RoomStop | DoorStop, ...]
    closed: bool = False
    pitch_deg: tuple[float, float] = (-32.0, 12.0)
    height_m: tuple[float, float] = (1.25, 1.6)
    rotation_m_per_rad: float = 0.6
    tremor_deg: float = 0.0
    look: str = "across"


@dataclass(frozen=True)
class Scene:
    """Everything the renderer, the path planner and the writer need.

    Attributes:
        mesh: the triangle soup in the Manhattan frame (z up, floor z = 0).
        lights_m: R×2×3 point lights per room (Manhattan frame).
        world_from_manhattan: 3×3 rotation; world points are ``world_from_manhattan @ x_in_manhattan``.
        default_frames: trajectory length when the config does not set one.
        lighting: ambient level and light strength / fall-off of the baked lighting.
        lens_blur_px: extra optical blur of this preset's camera (Gaussian sigma, pixels), combined
            with the config's ``blur_sigma_px``.
    """

    preset: str
    mesh: SceneMesh
    materials: list[Material]
    rooms: list[Room]
    doors: list[Door]
    footprints: list[Footprint]
    lights_m: np.ndarray
    world_from_manhattan: np.ndarray
    tour: Tour
    default_frames: int
    lighting: LightingStyle = field(default_factory=LightingStyle)
    lens_blur_px: float = 0.0

    @property
    def floor_area_m2(self) -> float:
        rooms = sum((r.hi_m[0] - r.lo_m[0]) * (r.hi_m[1] - r.lo_m[1]) for r in self.rooms)
        doors = sum(d.width_m * abs(np.subtract(*d.passage(self.rooms))) for d in self.doors)
        return float(rooms + doors)

    @property
    def extent_m(self) -> tuple[np.ndarray, np.ndarray]:
        """Manhattan-frame bounding box ``(lo, hi)`` of the mesh."""
        return self.mesh.vertices_m.min(axis=0), self.mesh.vertices_m.max(axis=0)


class SceneAssembler:
    """Collects geometry and materials while a preset builds its scene."""

    def __init__(self) -> None:
        self.builder = MeshBuilder()
        self.materials: list[Material] = []

    def material(self, material: Material) -> int:
        self.materials.append(material)
        return len(self.materials) - 1

    def finish(self, **fields) -> Scene:
        return Scene(mesh=self.builder.build(), materials=self.materials, **fields)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random 3×3 rotation (from a normalised Gaussian quaternion)."""
    return quat_xyzw_to_matrix(rng.standard_normal(4))
