"""Noise-free depth of a data set's scene mesh, to score a map's geometry against the true surface.

Synthetic data sets carry the full scene mesh (``scene/mesh.ply``, world frame). Their trajectory
frames hold Kinect-like noisy depth, so a depth L1 against the capture includes the sensor's noise
(about a centimetre at 3 m); against the mesh ray-cast at the frame's ground-truth pose it measures
the map alone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import open3d as o3d

from mgslam.datasets.base import Sequence
from mgslam.errors import DatasetError
from mgslam.types import Camera


class SurfaceDepth:
    """Ray casts a triangle mesh (world frame, metres) into z-depth images.

    Raises:
        DatasetError: the file is not a readable triangle mesh.
    """

    def __init__(self, mesh_path: str | Path) -> None:
        mesh = o3d.io.read_triangle_mesh(str(mesh_path))
        if len(mesh.triangles) == 0:
            raise DatasetError(f"{mesh_path}: no triangles (not a readable mesh PLY)")
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))

    @classmethod
    def of(cls, sequence: Sequence) -> SurfaceDepth | None:
        """The scene mesh of a sequence that has one (``scene_mesh_path``), else None."""
        path = getattr(sequence, "scene_mesh_path", None)
        return None if path is None else cls(path)

    def depth(self, camera: Camera, world_from_cam: np.ndarray) -> np.ndarray:
        """H×W float32 z-depth (metres, 0 = no surface) seen through ``camera`` at a 4×4 pose."""
        dirs_cam = camera.pixel_rays()
        rotation = np.asarray(world_from_cam[:3, :3], np.float32)
        origin = np.asarray(world_from_cam[:3, 3], np.float32)
        dirs = dirs_cam @ rotation.T
        rays = np.concatenate([np.broadcast_to(origin, dirs.shape), dirs], axis=-1)
        t = self._scene.cast_rays(o3d.core.Tensor(np.ascontiguousarray(rays)))["t_hit"].numpy()
        return np.where(np.isfinite(t), t, 0.0).astype(np.float32)  # unit-z rays: t is z-depth
