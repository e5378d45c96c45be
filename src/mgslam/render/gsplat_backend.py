"""The CUDA backend of :func:`mgslam.render.render`: the same outputs through gsplat (>= 1.4).

Only imported when gsplat and a CUDA device are present. Our pixel centres sit at integer
coordinates, gsplat's at +0.5, so the principal point is shifted by half a pixel on the way in and
``means2d`` by half a pixel on the way out (its gradient is unchanged). Quaternions go in as wxyz.
"""

from __future__ import annotations

import torch

from mgslam.ops.raster_reference import EPS2D_PX2, TILE_PX, tile_grid
from mgslam.render.gaussians import GaussianParams, RenderOutput
from mgslam.types import Camera


def render_gsplat(
    gaussians: GaussianParams,
    camera: Camera,
    cam_from_world: torch.Tensor,
    background_rgb: torch.Tensor,
    near_m: float,
) -> RenderOutput:
    """Renders one view with gsplat's projection and tile rasteriser (see ``render`` for the outputs)."""
    import gsplat

    device = gaussians.means.device
    w, h = camera.width, camera.height
    K = torch.tensor(
        [[camera.fx, 0.0, camera.cx + 0.5], [0.0, camera.fy, camera.cy + 0.5], [0.0, 0.0, 1.0]],
        dtype=torch.float32,
        device=device,
    )
    radii, means2d_proj, depths, conics, _ = gsplat.fully_fused_projection(
        gaussians.means,
        None,
        gaussians.quats_xyzw[:, [3, 0, 1, 2]],
        torch.exp(gaussians.log_scales),
        cam_from_world.to(torch.float32)[None],
        K[None],
        w,
        h,
        eps2d=EPS2D_PX2,
        near_plane=near_m,
    )
    radii_px = radii[0] if radii.dim() == 2 else radii[0].amax(-1)
    means2d = means2d_proj[0] - 0.5
    if means2d.requires_grad:
        means2d.retain_grad()
    n_feat = 0 if gaussians.features is None else int(gaussians.features.shape[1])
    parts = [gaussians.colors] + ([gaussians.features] if n_feat else []) + [depths[0][:, None]]
    channels = torch.cat(parts, dim=1)
    bg = torch.zeros(channels.shape[1], dtype=torch.float32, device=device)
    bg[:3] = background_rgb
    tiles_x, tiles_y = tile_grid(w, h)
    means2d_gs = (means2d + 0.5)[None]
    _, isect_ids, flatten_ids = gsplat.isect_tiles(means2d_gs, radii, depths, TILE_PX, tiles_x, tiles_y)
    offsets = gsplat.isect_offset_encode(isect_ids, 1, tiles_x, tiles_y)
    opacities = torch.sigmoid(gaussians.opacity_logits)
    image, alpha = gsplat.rasterize_to_pixels(
        means2d_gs,
        conics,
        channels[None],
        opacities[None],
        w,
        h,
        TILE_PX,
        offsets,
        flatten_ids,
        backgrounds=bg[None],
    )
    with torch.no_grad():
        _, pixel_ids, _ = gsplat.rasterize_to_indices_in_range(
            0,
            2**31 - 1,
            torch.ones(1, h, w, device=device),
            means2d_gs.detach(),
            conics.detach(),
            opacities[None].detach(),
            w,
            h,
            TILE_PX,
            offsets,
            flatten_ids,
        )
        n_contrib = torch.bincount(pixel_ids.long(), minlength=w * h).reshape(h, w).to(torch.int32)
    image = image[0]
    return RenderOutput(
        color=image[..., :3],
        features=image[..., 3 : 3 + n_feat] if n_feat else None,
        depth=image[..., -1],
        alpha=alpha[0, ..., 0],
        radii_px=radii_px.to(torch.int32),
        visible=radii_px > 0,
        n_contrib=n_contrib,
        means2d=means2d,
    )
