"""Pictures of a mesh for the report: a software ray-cast through a pinhole camera (headless-safe).

Open3D's offscreen renderer needs a display or EGL; ``RaycastingScene`` needs neither. Each pixel
shows its face's mean vertex colour shaded by the cosine between the face normal and the ray
(two-sided), on a white background.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from mgslam.io.ply_mesh import TriangleMeshArrays
from mgslam.types import Camera

AMBIENT = 0.35


def shaded_view(mesh: TriangleMeshArrays, camera: Camera, world_from_cam: np.ndarray) -> np.ndarray:
    """H×W×3 uint8 picture of ``mesh`` (world frame) seen through ``camera`` at a 4×4 pose."""
    image = np.full((camera.height, camera.width, 3), 255, np.uint8)
    if mesh.n_triangles == 0:
        return image
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.ascontiguousarray(mesh.vertices, np.float32)),
        o3d.core.Tensor(np.ascontiguousarray(mesh.triangles, np.uint32)),
    )
    dirs = camera.pixel_rays() @ np.asarray(world_from_cam[:3, :3], np.float32).T
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    origin = np.broadcast_to(np.asarray(world_from_cam[:3, 3], np.float32), dirs.shape)
    hits = scene.cast_rays(o3d.core.Tensor(np.ascontiguousarray(np.concatenate([origin, dirs], -1))))
    face = hits["primitive_ids"].numpy().astype(np.int64)
    hit = np.isfinite(hits["t_hit"].numpy())
    normals = hits["primitive_normals"].numpy()
    colours = mesh.colors[mesh.triangles].astype(np.float32).mean(axis=1)
    shade = AMBIENT + (1 - AMBIENT) * np.abs((normals * dirs).sum(-1))
    image[hit] = np.clip(colours[face[hit]] * shade[hit][:, None], 0, 255).astype(np.uint8)
    return image
