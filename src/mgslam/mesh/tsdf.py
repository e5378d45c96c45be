"""The baseline other Gaussian SLAMs use: TSDF fusion of the map's rendered depth and colour.

Open3D's tensor ``VoxelBlockGrid`` integrates every rendered view (expected depth, colour) at its
keyframe pose and marching cubes extract the zero level set. (The legacy ``ScalableTSDFVolume`` of
open3d 0.20 was seen to integrate nothing on this machine.)
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from mgslam.mesh.views import RenderedView
from mgslam.types import Camera

_BLOCK_RESOLUTION = 8
_BLOCK_COUNT = 40_000


def tsdf_mesh(
    views: list[RenderedView], camera: Camera, voxel_m: float, trunc_voxels: float, max_depth_m: float
) -> o3d.geometry.TriangleMesh:
    """Fuses the views into a TSDF and extracts a coloured triangle mesh (legacy Open3D mesh).

    Args:
        views: rendered views (expected depth 0 = no surface) at the resolution of ``camera``.
        camera: their intrinsics.
        voxel_m: voxel size; ``trunc_voxels``: truncation distance in voxels.
        max_depth_m: depth farther than this is not integrated.
    """
    device = o3d.core.Device("CPU:0")
    grid = o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight", "color"),
        attr_dtypes=(o3d.core.float32, o3d.core.float32, o3d.core.float32),
        attr_channels=((1,), (1,), (3,)),
        voxel_size=voxel_m,
        block_resolution=_BLOCK_RESOLUTION,
        block_count=_BLOCK_COUNT,
        device=device,
    )
    intrinsic = o3d.core.Tensor(camera.K, o3d.core.float64)
    for view in views:
        depth_np = np.ascontiguousarray(view.depth_m.numpy(), dtype=np.float32)
        if not np.any(depth_np > 0):
            continue
        depth = o3d.t.geometry.Image(o3d.core.Tensor(depth_np))
        color = o3d.t.geometry.Image(o3d.core.Tensor(np.ascontiguousarray(view.color.numpy(), np.float32)))
        extrinsic = o3d.core.Tensor(np.linalg.inv(view.world_from_cam), o3d.core.float64)
        blocks = grid.compute_unique_block_coordinates(
            depth,
            intrinsic,
            extrinsic,
            depth_scale=1.0,
            depth_max=float(max_depth_m),
            trunc_voxel_multiplier=float(trunc_voxels),
        )
        grid.integrate(
            blocks, depth, color, intrinsic, intrinsic, extrinsic,
            depth_scale=1.0, depth_max=float(max_depth_m), trunc_voxel_multiplier=float(trunc_voxels),
        )  # fmt: skip
    mesh = grid.extract_triangle_mesh(weight_threshold=1.0).to_legacy()
    mesh.compute_vertex_normals()
    return mesh
