"""Baked Lambertian lighting: irradiance on a grid over every quad of the mesh, computed once.

Diffuse lighting does not depend on the viewpoint, so it is evaluated once per scene on a grid of
``cell_m`` spacing over each quad (ambient by orientation, plus the point lights of each room with
distance falloff (:class:`LightingStyle`) and shadows from occlusion rays) and looked up bilinearly per pixel
(:mod:`mgslam.ops.shading`; quad q is triangles 2q and 2q+1, its grid runs along a = c0 → c1
and b = c0 → c3, row-major in b). Grid samples under furniture or inside corners come out
shadowed, which darkens contacts slightly, as ambient occlusion does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from mgslam.datasets.synthetic.geometry import SceneMesh


@dataclass(frozen=True)
class LightingStyle:
    """How a scene is lit: an ambient term, a directional fill and point lights with fall-off.

    Attributes:
        ambient: irradiance everywhere; fill: extra irradiance of surfaces facing the fill direction.
        power: irradiance of each point light at zero distance (Lambertian cosine applied).
        falloff_m: distance at which a light's irradiance has halved (``1 / (1 + (d / falloff)²)``).
    """

    ambient: float = 0.26
    fill: float = 0.16
    power: float = 0.5
    falloff_m: float = 3.0


FILL_DIRECTION = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
SHADOW_BIAS_M = 2e-3


class Lightmap:
    """Irradiance grids of all quads in one flat array.

    Args:
        mesh: the scene mesh (quads = consecutive triangle pairs).
        lights_m: R×K×3 light positions per room.
        raycaster: a RaycastingScene holding ``mesh`` for the shadow rays, or ``None`` for no shadows.
        cell_m: grid spacing.
    """

    def __init__(
        self,
        mesh: SceneMesh,
        lights_m: np.ndarray,
        raycaster,
        cell_m: float = 0.025,
        threads: int = 0,
        style: LightingStyle | None = None,
    ):
        corners = mesh.vertices_m.reshape(-1, 4, 3)
        edge_a, edge_b = corners[:, 1] - corners[:, 0], corners[:, 3] - corners[:, 0]
        self.n_a = np.maximum(2, np.ceil(np.linalg.norm(edge_a, axis=1) / cell_m).astype(np.int64) + 1)
        self.n_b = np.maximum(2, np.ceil(np.linalg.norm(edge_b, axis=1) / cell_m).astype(np.int64) + 1)
        sizes = self.n_a * self.n_b
        self.offset = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        quad = np.repeat(np.arange(len(corners)), sizes)
        local = np.arange(sizes.sum()) - self.offset[quad]
        ia, ib = local % self.n_a[quad], local // self.n_a[quad]
        a = (ia / (self.n_a[quad] - 1))[:, None]
        b = (ib / (self.n_b[quad] - 1))[:, None]
        points = corners[quad, 0] + a * edge_a[quad] + b * edge_b[quad]
        normals = mesh.face_normals[2 * quad]
        rooms = mesh.rooms[2 * quad]
        self.irradiance = self._irradiance(
            points, normals, rooms, lights_m, raycaster, threads, style or LightingStyle()
        ).astype(np.float32)

    @staticmethod
    def _irradiance(points, normals, rooms, lights_m, raycaster, threads, style) -> np.ndarray:
        shade = style.ambient + style.fill * (0.5 + 0.5 * normals @ FILL_DIRECTION)
        for k in range(lights_m.shape[1]):
            to_light = lights_m[rooms, k] - points
            dist = np.linalg.norm(to_light, axis=1)
            cosine = np.maximum(np.einsum("ij,ij->i", normals, to_light) / np.maximum(dist, 1e-9), 0.0)
            contrib = style.power * cosine / (1.0 + (dist / style.falloff_m) ** 2)
            lit = np.flatnonzero(cosine > 0)
            if raycaster is None:
                shade = shade + contrib
                continue
            rays = np.concatenate([points[lit] + SHADOW_BIAS_M * normals[lit], to_light[lit]], axis=1)
            occluded = raycaster.test_occlusions(
                o3d.core.Tensor(rays.astype(np.float32)), tnear=0.0, tfar=0.999, nthreads=threads
            ).numpy()
            contrib[lit[occluded]] = 0.0
            shade = shade + contrib
        return shade
