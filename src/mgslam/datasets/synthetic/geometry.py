"""Triangle soup of a synthetic scene, built from textured quads and boxes in the Manhattan frame.

The Manhattan frame has z up and the floor at z = 0; walls are parallel to its x and y axes.
Every face carries a semantic label (:data:`mgslam.types.SEMANTIC_CLASSES`), a material index, the
room it belongs to (which lights shade it) and per-corner texture coordinates: metres in the face
plane for tiled materials, 0..1 across the face for single images (posters, rugs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class SceneMesh:
    """The finished triangle soup.

    Attributes:
        vertices_m: V×3 float64 vertex positions in the Manhattan frame (metres).
        triangles: T×3 int32 vertex indices, counter-clockwise seen from the free space.
        labels: T uint8 semantic class ids.
        materials: T int32 material indices.
        rooms: T int32 index of the room whose lights shade the face.
        corner_uvs: T×3×2 float32 texture coordinates of the three corners.

    Every face comes from a quad: triangles 2q = (c0, c1, c2) and 2q+1 = (c0, c2, c3) form quad q,
    whose corners are vertices 4q..4q+3.
    """

    vertices_m: np.ndarray
    triangles: np.ndarray
    labels: np.ndarray
    materials: np.ndarray
    rooms: np.ndarray
    corner_uvs: np.ndarray

    @property
    def face_normals(self) -> np.ndarray:
        """T×3 unit normals from the winding (pointing into the free space)."""
        v = self.vertices_m[self.triangles]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        return n / np.linalg.norm(n, axis=1, keepdims=True)


class MeshBuilder:
    """Accumulates quads; :meth:`build` returns the :class:`SceneMesh`."""

    def __init__(self) -> None:
        self._corners: list[np.ndarray] = []
        self._uvs: list[np.ndarray] = []
        self._attrs: list[tuple[int, int, int]] = []

    def add_quad(self, corners_m: np.ndarray, uvs: np.ndarray, label: int, material: int, room: int) -> None:
        """Adds a planar quad (4×3 corners, counter-clockwise seen from the front; 4×2 uvs)."""
        self._corners.append(np.asarray(corners_m, np.float64).reshape(4, 3))
        self._uvs.append(np.asarray(uvs, np.float32).reshape(4, 2))
        self._attrs.append((label, material, room))

    def add_rect(
        self,
        normal_axis: str,
        sign: int,
        offset_m: float,
        lo: tuple[float, float],
        hi: tuple[float, float],
        label: int,
        material: int,
        room: int,
        unit_uv: bool = False,
    ) -> None:
        """Adds an axis-aligned rectangle on the plane ``coord[normal_axis] = offset_m``.

        Args:
            normal_axis: "x", "y" or "z"; ``sign`` (+1/-1) gives the direction of the front normal.
            lo, hi: bounds along the two other axes in cyclic order (x: (y, z); y: (z, x); z: (x, y)).
            unit_uv: texture coordinates 0..1 across the rectangle instead of metres. Vertical
                faces map u horizontally and v downwards so images appear upright.
        """
        n = _AXES[normal_axis]
        a, b = (n + 1) % 3, (n + 2) % 3
        box = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
        if sign < 0:
            box = box[::-1]
        corners = np.zeros((4, 3))
        corners[:, n] = offset_m
        for i, (ca, cb) in enumerate(box):
            corners[i, a], corners[i, b] = ca, cb
        self.add_quad(corners, self._rect_uvs(corners, n, sign, unit_uv), label, material, room)

    @staticmethod
    def _rect_uvs(corners: np.ndarray, n: int, sign: int, unit_uv: bool) -> np.ndarray:
        if n == 2:  # horizontal face: u = x, v = y
            u, v = corners[:, 0], corners[:, 1]
        else:  # vertical face: u runs to the right seen from the front, v downwards
            horizontal = 1 - n  # the other horizontal axis (x <-> y)
            right_sign = sign if n == 0 else -sign
            u = right_sign * corners[:, horizontal]
            v = -corners[:, 2]
        uv = np.stack([u, v], axis=1)
        if unit_uv:
            span = uv.max(axis=0) - uv.min(axis=0)
            uv = (uv - uv.min(axis=0)) / np.where(span > 0, span, 1)
        return uv

    def add_box(
        self,
        lo_m: tuple[float, float, float],
        hi_m: tuple[float, float, float],
        label: int,
        material: int,
        room: int,
        omit: tuple[tuple[str, int], ...] = (("z", -1),),
        front_material: int | None = None,
        front: tuple[str, int] | None = None,
    ) -> None:
        """Adds the faces of an axis-aligned box with outward normals.

        Args:
            omit: faces ``(axis, sign)`` left out because they are never seen (by default the
                bottom, for things standing on the floor).
            front, front_material: the face ``(axis, sign)`` that gets ``front_material`` with 0..1
                texture coordinates (book spines, a screen), the others get ``material``.
        """
        lo, hi = np.asarray(lo_m, float), np.asarray(hi_m, float)
        for axis, n in _AXES.items():
            a, b = (n + 1) % 3, (n + 2) % 3
            for sign in (-1, 1):
                if (axis, sign) in omit:
                    continue
                is_front = front == (axis, sign) and front_material is not None
                self.add_rect(
                    axis,
                    sign,
                    hi[n] if sign > 0 else lo[n],
                    (lo[a], lo[b]),
                    (hi[a], hi[b]),
                    label,
                    front_material if is_front else material,
                    room,
                    unit_uv=is_front,
                )

    def build(self) -> SceneMesh:
        corners = np.stack(self._corners)  # Q×4×3
        uvs = np.stack(self._uvs)  # Q×4×2
        attrs = np.asarray(self._attrs, dtype=np.int64)  # Q×3
        q = len(corners)
        base = 4 * np.arange(q)[:, None]
        triangles = np.concatenate([base + np.array([0, 1, 2]), base + np.array([0, 2, 3])], axis=1).reshape(
            -1, 3
        )
        corner_uvs = np.concatenate([uvs[:, [0, 1, 2]], uvs[:, [0, 2, 3]]], axis=1).reshape(-1, 3, 2)
        per_face = np.repeat(attrs, 2, axis=0)
        return SceneMesh(
            vertices_m=corners.reshape(-1, 3),
            triangles=triangles.astype(np.int32),
            labels=per_face[:, 0].astype(np.uint8),
            materials=per_face[:, 1].astype(np.int32),
            rooms=per_face[:, 2].astype(np.int32),
            corner_uvs=corner_uvs.astype(np.float32),
        )
