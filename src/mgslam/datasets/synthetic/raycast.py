"""Rendering by ray casting (open3d.t.geometry.RaycastingScene): depth, labels, shaded colour.

One ray per pixel centre. The hit's barycentric coordinates interpolate the face's texture
coordinates; albedo comes from the mip-mapped atlas; the Lambertian irradiance (orientation-
dependent ambient light plus two shadowed point lights per room) is baked once into a lightmap
and looked up at the same barycentrics.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import open3d as o3d

from mgslam.datasets.synthetic.atlas import TextureAtlas
from mgslam.datasets.synthetic.lighting import Lightmap, quad_coords
from mgslam.datasets.synthetic.scene import Scene
from mgslam.types import Camera

EXPOSURE = 1.05


@dataclass(frozen=True)
class View:
    """One rendered view.

    Attributes:
        rgb: H×W×3 uint8.
        depth_m: H×W float32 z-depth (0 where nothing was hit).
        semantics: H×W uint8 class ids (0 where nothing was hit).
        material: H×W int32 material index (-1 where nothing was hit).
    """

    rgb: np.ndarray
    depth_m: np.ndarray
    semantics: np.ndarray
    material: np.ndarray


class Renderer:
    """Renders a :class:`Scene` through a pinhole :class:`Camera`.

    Args:
        shadows: cast shadow rays when baking the lighting.
        threads: ray-casting threads (0 = all cores).
        blur_sigma_px: Gaussian blur of the colour image, as a real lens softens edges (0 = none).
    """

    def __init__(
        self, scene: Scene, camera: Camera, shadows: bool = True, threads: int = 0, blur_sigma_px: float = 0.0
    ) -> None:
        mesh = scene.mesh
        self._raycaster = o3d.t.geometry.RaycastingScene()
        self._raycaster.add_triangles(
            o3d.core.Tensor(mesh.vertices_m.astype(np.float32)),
            o3d.core.Tensor(mesh.triangles.astype(np.uint32)),
        )
        # Build the ray-casting structure now: worker threads then only read it.
        self._raycaster.cast_rays(o3d.core.Tensor(np.array([[0, 0, 1, 0, 0, 1]], np.float32)))
        self.camera = camera
        self.threads = threads
        self.blur_sigma_px = blur_sigma_px
        self.atlas = TextureAtlas(scene.materials)
        self.lightmap = Lightmap(mesh, scene.lights_m, self._raycaster if shadows else None, threads=threads)
        self._labels = mesh.labels
        self._materials = mesh.materials
        corners = mesh.corner_uvs * self.atlas.texel_scale(mesh.materials)[:, None, :]
        # Texel coordinates as c0 + w1 (c1 - c0) + w2 (c2 - c0): six 1-D per-face tables (fast gathers).
        edges = (corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        self._texel_tables = [np.ascontiguousarray(e[:, c], np.float32) for c in (0, 1) for e in edges]
        v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float32)
        self._dirs_cam = np.stack(
            [(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones_like(u)], axis=-1
        )

    def cast(self, manhattan_from_cam: np.ndarray) -> dict[str, np.ndarray]:
        """Raw ray-cast results for one pose: ``origin``, ``dirs`` (H×W×3, unit z in the camera),
        ``t`` (H×W z-depth, 0 = miss), ``prim`` (H×W int64, -1 = miss) and ``bary`` (H×W×2)."""
        rotation = manhattan_from_cam[:3, :3].astype(np.float32)
        origin = manhattan_from_cam[:3, 3].astype(np.float32)
        dirs = self._dirs_cam @ rotation.T
        rays = np.concatenate([np.broadcast_to(origin, dirs.shape), dirs], axis=-1)
        hits = self._raycaster.cast_rays(
            o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays)), nthreads=self.threads
        )
        t = hits["t_hit"].numpy()
        miss = ~np.isfinite(t)
        prim = hits["primitive_ids"].numpy().astype(np.int64)
        prim[miss] = -1
        return {
            "origin": origin,
            "dirs": dirs,
            "t": np.where(miss, 0, t).astype(np.float32),
            "prim": prim,
            "bary": hits["primitive_uvs"].numpy(),
        }

    def render(self, manhattan_from_cam: np.ndarray) -> View:
        """Renders colour, depth, labels and materials for a ``manhattan_from_cam`` pose."""
        hits = self.cast(manhattan_from_cam)
        prim, t, bary = hits["prim"], hits["t"], hits["bary"]
        hit = prim >= 0
        face = np.where(hit, prim, 0)
        w1, w2 = bary[..., 0], bary[..., 1]
        x0, x1, x2, y0, y1, y2 = (table[face] for table in self._texel_tables)
        texel = np.stack([x0 + w1 * x1 + w2 * x2, y0 + w1 * y1 + w2 * y2], axis=-1)
        quad = face >> 1
        lod = self.atlas.lod(texel, np.where(hit, quad, -1))
        material = self._materials[face]
        n = t.size
        red, green, blue = self.atlas.sample(material.reshape(n), texel.reshape(n, 2), lod.reshape(n))
        irradiance = self.lightmap.sample(quad.reshape(n), quad_coords(face, bary).reshape(n, 2))
        gain = np.where(hit.reshape(n), irradiance * np.float32(EXPOSURE / 256.0), 0.0).astype(np.float32)
        rgb = np.stack([red * gain, green * gain, blue * gain], axis=-1).reshape(*t.shape, 3)
        if self.blur_sigma_px > 0:
            rgb = cv2.GaussianBlur(rgb, (0, 0), self.blur_sigma_px)
        return View(
            rgb=np.clip(rgb + 0.5, 0, 255).astype(np.uint8),
            depth_m=t,
            semantics=np.where(hit, self._labels[face], 0).astype(np.uint8),
            material=np.where(hit, material, -1).astype(np.int32),
        )
