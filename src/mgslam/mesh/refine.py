"""SuGaR-style regularised refinement of the flat Gaussians (paper §III-D).

Each Adam step renders one keyframe view of the flat, opaque map with its camera-facing normals as
an extra channel and minimises

    lambda_color * L1(colour) + lambda_depth * L1(depth) + lambda_sdf * L_sdf + lambda_normal * L_normal

against the map's own renders of that view (:mod:`mgslam.mesh.views`): the colour and depth terms
keep the appearance and surface the map was fitted to while the Gaussians flatten; ``L_sdf`` pulls
samples of the visible Gaussians onto the rendered surface; ``L_normal`` aligns the rendered normal
of floor pixels with the up axis (:mod:`mgslam.mesh.losses`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import torch

from mgslam.config.mesh import MeshConfig
from mgslam.mesh.flat import FlatGaussians, facing_normals
from mgslam.mesh.floor import FloorReference
from mgslam.mesh.losses import floor_normal_loss, sdf_loss, sdf_residuals
from mgslam.mesh.views import RenderedView
from mgslam.ops.raster_reference import quat_xyzw_to_rotmat
from mgslam.render import render
from mgslam.types import Camera

logger = logging.getLogger(__name__)

#: Samples whose estimated SDF is larger than this are occluded in the view (or far off its surface).
SDF_BAND_M = 0.1


@dataclass
class RefineStats:
    """What the refinement did: steps, wall time and the mean loss terms of the first and last tenth."""

    iters: int
    wall_s: float
    first: dict[str, float]
    last: dict[str, float]

    def to_dict(self) -> dict:
        return {"iters": self.iters, "wall_s": self.wall_s, "first": self.first, "last": self.last}


def sample_on_gaussians(flat: FlatGaussians, index: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """K×3 points drawn from the (flat) 3D Gaussians of rows ``index`` (differentiable in them)."""
    eps = torch.randn(len(index), 3, generator=generator)
    local = eps * torch.exp(flat.log_scales()[index])
    rotations = quat_xyzw_to_rotmat(flat.quats_xyzw[index])
    return flat.means[index] + (rotations @ local[:, :, None])[..., 0]


def _step_losses(
    flat: FlatGaussians,
    view: RenderedView,
    camera: Camera,
    up: torch.Tensor | None,
    config: MeshConfig,
    generator: torch.Generator,
) -> dict[str, torch.Tensor]:
    centre = view.centre
    normals = facing_normals(flat.normals(), flat.means, centre)
    out = render(flat.render_params(normals), camera, view.world_from_cam)
    has_surface = view.depth_m > 0
    losses = {"color": (out.color - view.color).abs().mean()}
    depth_err = torch.where(
        has_surface, (out.depth - view.depth_m * out.alpha).abs(), torch.zeros_like(out.depth)
    )
    losses["depth"] = depth_err.sum() / has_surface.sum().clamp_min(1)
    if config.lambda_sdf > 0:
        visible = torch.nonzero(out.visible).view(-1)
        if len(visible):
            pick = visible[torch.randint(len(visible), (config.sdf_samples,), generator=generator)]
            points = sample_on_gaussians(flat, pick, generator)
            residual, valid = sdf_residuals(
                points,
                flat.means[pick],
                normals[pick],
                out.expected_depth(),
                view.cam_from_world,
                camera,
                SDF_BAND_M,
            )
            losses["sdf"] = sdf_loss(residual, valid)
    if config.lambda_normal > 0 and up is not None and view.floor is not None and out.features is not None:
        losses["normal"] = floor_normal_loss(out.features, view.floor & (out.alpha > 0.5), up)
    return losses


def refine_flat_gaussians(
    flat: FlatGaussians,
    views: list[RenderedView],
    camera: Camera,
    floor: FloorReference | None,
    config: MeshConfig,
    seed: int = 0,
) -> RefineStats:
    """Runs ``config.refine_iters`` Adam steps on ``flat`` in place, cycling through ``views``."""
    weights = {
        "color": config.lambda_color,
        "depth": config.lambda_depth,
        "sdf": config.lambda_sdf,
        "normal": config.lambda_normal,
    }
    rates = {
        "means": config.lr_position_m,
        "log_scales": config.lr_scale,
        "quats_xyzw": config.lr_rotation,
        "colors": config.lr_color,
    }
    optimizer = torch.optim.Adam(
        [{"params": [tensor], "lr": rates[name]} for name, tensor in flat.optimised().items()], eps=1e-15
    )
    up = None if floor is None else torch.from_numpy(floor.up_in_world).to(torch.float32)
    generator = torch.Generator().manual_seed(seed)
    order = torch.randperm(len(views), generator=generator) if views else torch.zeros(0, dtype=torch.long)
    history: list[dict[str, float]] = []
    start = time.perf_counter()
    for step in range(config.refine_iters if views else 0):
        view = views[int(order[step % len(views)])]
        optimizer.zero_grad(set_to_none=True)
        losses = _step_losses(flat, view, camera, up, config, generator)
        total = sum(weights[name] * value for name, value in losses.items())
        total.backward()
        optimizer.step()
        history.append(
            {name: float(value.detach()) for name, value in losses.items()} | {"total": float(total.detach())}
        )
    wall_s = time.perf_counter() - start
    tenth = max(1, len(history) // 10)

    def mean_of(rows: list[dict[str, float]]) -> dict[str, float]:
        keys = sorted({k for row in rows for k in row})
        return {k: float(np.mean([row[k] for row in rows if k in row])) for k in keys}

    stats = RefineStats(len(history), wall_s, mean_of(history[:tenth]), mean_of(history[-tenth:]))
    logger.info(
        "mesh refinement: %d steps in %.1f s, loss %s -> %s",
        stats.iters,
        wall_s,
        stats.first.get("total"),
        stats.last.get("total"),
    )
    return stats
