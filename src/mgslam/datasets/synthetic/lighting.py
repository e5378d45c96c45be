"""Baked Lambertian lighting: irradiance on a grid over every quad of the mesh, computed once.

Diffuse lighting does not depend on the viewpoint, so it is evaluated once per scene on a grid of
``cell_m`` spacing over each quad (ambient by orientation, plus two point lights per room with
distance falloff and shadows from occlusion rays) and looked up bilinearly per pixel. Grid
samples under furniture or inside corners come out shadowed, which darkens contacts slightly,
as ambient occlusion does.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from mgslam.datasets.synthetic.geometry import SceneMesh

LIGHT_POWER = 0.5
LIGHT_FALLOFF_M = 3.0
AMBIENT = 0.26
FILL = 0.16
FILL_DIRECTION = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
SHADOW_BIAS_M = 2e-3


def quad_coords(prim: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Position ``(a, b)`` in 0..1 inside the quad of triangles ``prim`` from their barycentrics.

    Quad q consists of triangles 2q = (c0, c1, c2) and 2q+1 = (c0, c2, c3); a runs c0 → c1, b runs
    c0 → c3. Returns …×2 float32.
    """
    w1, w2 = bary[..., 0], bary[..., 1]
    odd = (prim & 1).astype(bool)
    a = np.where(odd, w1, w1 + w2)
    b = np.where(odd, w1 + w2, w2)
    return np.stack([a, b], axis=-1).astype(np.float32)


class Lightmap:
    """Irradiance grids of all quads in one flat array.

    Args:
        mesh: the scene mesh (quads = consecutive triangle pairs).
        lights_m: R×K×3 light positions per room.
        raycaster: a RaycastingScene holding ``mesh`` for the shadow rays, or ``None`` for no shadows.
        cell_m: grid spacing.
    """

    def __init__(
        self, mesh: SceneMesh, lights_m: np.ndarray, raycaster, cell_m: float = 0.025, threads: int = 0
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
        self.irradiance = self._irradiance(points, normals, rooms, lights_m, raycaster, threads).astype(
            np.float32
        )
        self._n_a32, self._n_b32 = self.n_a.astype(np.int32), self.n_b.astype(np.int32)
        self._offset32 = self.offset.astype(np.int32)
        self._cells_a, self._cells_b = (self.n_a - 1).astype(np.float32), (self.n_b - 1).astype(np.float32)

    @staticmethod
    def _irradiance(points, normals, rooms, lights_m, raycaster, threads) -> np.ndarray:
        shade = AMBIENT + FILL * (0.5 + 0.5 * normals @ FILL_DIRECTION)
        for k in range(lights_m.shape[1]):
            to_light = lights_m[rooms, k] - points
            dist = np.linalg.norm(to_light, axis=1)
            cosine = np.maximum(np.einsum("ij,ij->i", normals, to_light) / np.maximum(dist, 1e-9), 0.0)
            contrib = LIGHT_POWER * cosine / (1.0 + (dist / LIGHT_FALLOFF_M) ** 2)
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

    def sample(self, quad: np.ndarray, ab: np.ndarray) -> np.ndarray:
        """Bilinear irradiance (N float32) at quad-local coordinates ``ab`` (N×2) of quads ``quad``."""
        fa = np.clip(ab[:, 0], 0, 1) * self._cells_a[quad]
        fb = np.clip(ab[:, 1], 0, 1) * self._cells_b[quad]
        n_a = self._n_a32[quad]
        ia = np.minimum(fa.astype(np.int32), n_a - 2)
        ib = np.minimum(fb.astype(np.int32), self._n_b32[quad] - 2)
        ta, tb = fa - ia.astype(np.float32), fb - ib.astype(np.float32)
        base = self._offset32[quad] + ib * n_a + ia
        grid = self.irradiance
        low = grid[base] * (1 - ta) + grid[base + 1] * ta
        high = grid[base + n_a] * (1 - ta) + grid[base + n_a + 1] * ta
        return low * (1 - tb) + high * tb
