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
from mgslam.datasets.synthetic.lighting import Lightmap
from mgslam.datasets.synthetic.scene import Scene
from mgslam.ops.shading import ShadingTables, shade_textured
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
        blur_sigma_px: Gaussian blur of the colour image, as a real lens softens edges (0 = none);
            combined with the scene's ``lens_blur_px`` (the sigmas add in quadrature).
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
        # Build the ray-casting structure once, now (later casts, from any thread, only read it).
        self._raycaster.cast_rays(o3d.core.Tensor(np.array([[0, 0, 1, 0, 0, 1]], np.float32)))
        self.camera = camera
        self.threads = threads
        self.blur_sigma_px = float(np.hypot(blur_sigma_px, scene.lens_blur_px))
        atlas = TextureAtlas(scene.materials)
        lightmap = Lightmap(
            mesh, scene.lights_m, self._raycaster if shadows else None, threads=threads, style=scene.lighting
        )
        corners = mesh.corner_uvs * atlas.texel_scale(mesh.materials)[:, None, :]
        edges = (corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        self.tables = ShadingTables(
            face_texel=np.stack([e[:, c] for c in (0, 1) for e in edges], axis=1),
            face_material=mesh.materials,
            texels=atlas.texels,
            level_start=atlas.level_start,
            level_side=atlas.level_side,
            level_scale=atlas.level_scale,
            last_level=atlas.last_level,
            irradiance=lightmap.irradiance,
            quad_offset=lightmap.offset,
            quad_na=lightmap.n_a,
            quad_nb=lightmap.n_b,
        )
        self._labels = mesh.labels
        self._materials = mesh.materials
        self._dirs_cam = camera.pixel_rays()

    def cast(self, manhattan_from_cam: np.ndarray) -> dict[str, np.ndarray]:
        """Raw ray-cast results for one pose: ``origin``, ``dirs`` (H×W×3, unit z in the camera),
        ``t`` (H×W z-depth, 0 = miss), ``prim`` (H×W int32, -1 = miss) and ``bary`` (H×W×2)."""
        rotation = manhattan_from_cam[:3, :3].astype(np.float32)
        origin = manhattan_from_cam[:3, 3].astype(np.float32)
        dirs = self._dirs_cam @ rotation.T
        rays = np.concatenate([np.broadcast_to(origin, dirs.shape), dirs], axis=-1)
        hits = self._raycaster.cast_rays(
            o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays)), nthreads=self.threads
        )
        t = hits["t_hit"].numpy()
        miss = ~np.isfinite(t)
        prim = hits["primitive_ids"].numpy().astype(np.int32)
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
        rgb = shade_textured(self.tables, prim, bary, EXPOSURE / 256.0)
        if self.blur_sigma_px > 0:
            rgb = cv2.GaussianBlur(rgb, (0, 0), self.blur_sigma_px)
        material = self._materials[face]
        return View(
            rgb=np.clip(rgb + 0.5, 0, 255).astype(np.uint8),
            depth_m=t,
            semantics=np.where(hit, self._labels[face], 0).astype(np.uint8),
            material=np.where(hit, material, -1).astype(np.int32),
        )
