"""The map rendered at the keyframe views: the targets of the refinement and the TSDF's input.

Each view holds the map's colour, its expected surface depth (``depth / alpha`` where alpha >= 0.5,
else 0; farther than ``max_depth_m`` counts as no surface) and, when a floor reference exists, the
floor pixels: those whose rendered semantic feature decodes to floor when the map is labelled,
else those whose surface lies within ``floor_band_m`` of the floor plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from mgslam.io.ply_gaussians import GaussianArrays
from mgslam.mapping.semantics import decode_semantics
from mgslam.mesh.floor import FloorReference
from mgslam.render import params_from_arrays, render
from mgslam.types import SEMANTIC_CLASSES, Camera


@dataclass
class RenderedView:
    """One keyframe view of the map (H×W images at the mesh resolution).

    Attributes:
        world_from_cam: 4×4 float64 pose.
        color: H×W×3 float32 RGB in [0, 1].
        depth_m: H×W float32 expected surface depth, 0 = no surface.
        floor: H×W bool floor pixels, or None without a floor reference.
    """

    world_from_cam: np.ndarray
    color: torch.Tensor
    depth_m: torch.Tensor
    floor: torch.Tensor | None

    @property
    def cam_from_world(self) -> torch.Tensor:
        return torch.from_numpy(np.linalg.inv(self.world_from_cam)).to(torch.float32)

    @property
    def centre(self) -> torch.Tensor:
        return torch.from_numpy(self.world_from_cam[:3, 3]).to(torch.float32)


def surface_points(depth_m: np.ndarray, camera: Camera, world_from_cam: np.ndarray) -> np.ndarray:
    """H×W×3 world points of an H×W z-depth image (float64; rows of no surface are meaningless)."""
    rays = camera.pixel_rays().astype(np.float64) * depth_m[..., None]
    return rays @ world_from_cam[:3, :3].T + world_from_cam[:3, 3]


def render_views(
    arrays: GaussianArrays,
    camera: Camera,
    world_from_cam: np.ndarray,
    floor: FloorReference | None,
    *,
    floor_band_m: float,
    max_depth_m: float,
    background: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> list[RenderedView]:
    """Renders the map at every pose of ``world_from_cam`` (V×4×4) through ``camera``."""
    params = params_from_arrays(arrays, semantics=True)
    views = []
    with torch.no_grad():
        for pose in world_from_cam:
            out = render(params, camera, pose, background=background)
            depth = out.expected_depth()
            depth = torch.where(depth <= max_depth_m, depth, torch.zeros_like(depth))
            mask = None
            if floor is not None:
                if floor.labelled and out.features is not None:
                    labels = decode_semantics(out.features[..., :3] / out.alpha.clamp_min(1e-6)[..., None])
                    mask = torch.from_numpy(labels == SEMANTIC_CLASSES["floor"])
                else:
                    heights = floor.distance_m(surface_points(depth.numpy(), camera, pose).reshape(-1, 3))
                    mask = torch.from_numpy(np.abs(heights).reshape(depth.shape) < floor_band_m)
                mask &= depth > 0
            views.append(RenderedView(np.asarray(pose, np.float64), out.color.clamp(0, 1), depth, mask))
    return views
