"""Pure-PyTorch twin of the native Gaussian rasteriser (tests and benchmark baseline only).

The two stages mirror the native op exactly, so each can be checked on its own:

* :func:`project_reference`: 3D Gaussians to screen-space means, conics, depths and radii
  (EWA splatting, 3DGS conventions).
* :func:`rasterize_reference`: front-to-back alpha blending of arbitrary per-Gaussian channels over
  16×16 tiles.

Gradients come from autograd; every function works in float32 or float64. Shared constants and
the tile-rectangle rule live here too, so the native wrapper and this twin cannot drift apart.
"""

from __future__ import annotations

import torch

#: Side of a square screen tile, pixels.
TILE_PX = 16
#: Low-pass dilation added to the diagonal of every 2D covariance, pixels² (3DGS).
EPS2D_PX2 = 0.3
#: A Gaussian's screen radius is this many standard deviations of its major axis.
SIGMA_EXTENT = 3.0
#: Fragments with a smaller alpha are skipped.
ALPHA_MIN = 1.0 / 255.0
#: Alpha is clamped to this value.
ALPHA_MAX = 0.99
#: A pixel stops before the Gaussian that would bring its transmittance below this.
T_MIN = 1e-4


def tile_grid(width: int, height: int) -> tuple[int, int]:
    """Number of tiles ``(nx, ny)`` covering a ``width``×``height`` image."""
    return (width + TILE_PX - 1) // TILE_PX, (height + TILE_PX - 1) // TILE_PX


def tile_rects(means2d: torch.Tensor, radii: torch.Tensor, width: int, height: int) -> torch.Tensor:
    """Tile rectangles ``[x0, y0, x1, y1)`` (N×4 int64) covered by each Gaussian's screen square.

    A Gaussian of radius ``r`` centred at ``(u, v)`` covers tiles ``floor((u - r) / 16)`` to
    ``floor((u + r) / 16)`` inclusive in x (likewise in y), clipped to the grid; ``radii == 0`` gives
    an empty rectangle.
    """
    nx, ny = tile_grid(width, height)
    m = means2d.detach().to(torch.float32)
    r = radii.to(torch.float32)
    inv = 1.0 / TILE_PX
    x0 = torch.floor((m[:, 0] - r) * inv).clamp(0, nx)
    x1 = (torch.floor((m[:, 0] + r) * inv) + 1).clamp(0, nx)
    y0 = torch.floor((m[:, 1] - r) * inv).clamp(0, ny)
    y1 = (torch.floor((m[:, 1] + r) * inv) + 1).clamp(0, ny)
    rect = torch.stack([x0, y0, x1, y1], dim=1).to(torch.int64)
    rect[radii <= 0] = 0
    return rect


def quat_xyzw_to_rotmat(quats_xyzw: torch.Tensor) -> torch.Tensor:
    """N×3×3 rotation matrices of N×4 quaternions (xyzw, normalised here)."""
    q = quats_xyzw / torch.linalg.vector_norm(quats_xyzw, dim=-1, keepdim=True)
    x, y, z, w = q.unbind(-1)
    return torch.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        dim=-1,
    ).reshape(*q.shape[:-1], 3, 3)


def project_reference(
    means: torch.Tensor,
    log_scales: torch.Tensor,
    quats_xyzw: torch.Tensor,
    cam_from_world: torch.Tensor,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    width: int,
    height: int,
    near_m: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Projects 3D Gaussians to the screen (EWA splatting with the 0.3 px² dilation).

    Args:
        means: N×3 centres in the world frame, metres.
        log_scales: N×3 natural logs of the standard deviations along the local axes, metres.
        quats_xyzw: N×4 rotations (xyzw, unnormalised).
        cam_from_world: 4×4 rigid transform (same dtype as ``means``).
        fx, fy, cx, cy: pinhole intrinsics, pixels (pixel centres at integer coordinates).
        width, height: image size, pixels.
        near_m: Gaussians whose centre has camera depth below this are culled.

    Returns:
        ``(means2d, conics, depths, radii)``: N×2 pixel coordinates, N×3 inverse 2D covariances
        ``(A, B, C)`` with ``d^T S^-1 d = A dx² + 2 B dx dy + C dy²``, N camera depths (m) and N int32
        radii in pixels (0 = culled; culled rows of the other outputs are 0).
    """
    R, t = cam_from_world[:3, :3], cam_from_world[:3, 3]
    p = means @ R.T + t
    x, y, z = p.unbind(-1)
    in_front = z >= near_m
    zs = torch.where(in_front, z, torch.ones_like(z))
    tan_x, tan_y = 0.5 * width / fx, 0.5 * height / fy
    ux = torch.clamp(x / zs, -((cx + 0.5) / fx + 0.3 * tan_x), (width - 0.5 - cx) / fx + 0.3 * tan_x)
    uy = torch.clamp(y / zs, -((cy + 0.5) / fy + 0.3 * tan_y), (height - 0.5 - cy) / fy + 0.3 * tan_y)
    zero = torch.zeros_like(z)
    J = torch.stack([fx / zs, zero, -fx * ux / zs, zero, fy / zs, -fy * uy / zs], -1).reshape(-1, 2, 3)
    M = quat_xyzw_to_rotmat(quats_xyzw) * torch.exp(log_scales)[:, None, :]
    JW = J @ R
    T = JW @ M
    cov = T @ T.transpose(1, 2)
    a = cov[:, 0, 0] + EPS2D_PX2
    b = cov[:, 0, 1]
    c = cov[:, 1, 1] + EPS2D_PX2
    det = a * c - b * b
    ok = in_front & (det > 0)
    det_s = torch.where(ok, det, torch.ones_like(det))
    conics = torch.stack([c / det_s, -b / det_s, a / det_s], -1)
    mid = 0.5 * (a + c)
    lam = mid + torch.sqrt(torch.clamp(mid * mid - det, min=0.1))
    radius = torch.ceil(SIGMA_EXTENT * torch.sqrt(lam.detach()))
    means2d = torch.stack([fx * x / zs + cx, fy * y / zs + cy], -1)
    radii = torch.where(ok, radius, torch.zeros_like(radius)).to(torch.int32)
    rect = tile_rects(means2d, radii, width, height)
    visible = ok & (rect[:, 2] > rect[:, 0]) & (rect[:, 3] > rect[:, 1])
    radii = torch.where(visible, radii, torch.zeros_like(radii))
    vis = visible[:, None]
    means2d = torch.where(vis, means2d, torch.zeros_like(means2d))
    conics = torch.where(vis, conics, torch.zeros_like(conics))
    depths = torch.where(visible, z, torch.zeros_like(z))
    return means2d, conics, depths, radii


def rasterize_reference(
    means2d: torch.Tensor,
    conics: torch.Tensor,
    opacities: torch.Tensor,
    channels: torch.Tensor,
    depths: torch.Tensor,
    radii: torch.Tensor,
    background: torch.Tensor,
    width: int,
    height: int,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Alpha-blends per-Gaussian channels front to back over 16×16 tiles.

    Each tile blends the Gaussians whose tile rectangle (:func:`tile_rects`) contains it, in
    increasing depth (ties by index). Per pixel: ``alpha = min(0.99, o exp(-d^T S^-1 d / 2))``,
    fragments with alpha < 1/255 are skipped, and the pixel stops before the Gaussian that would
    bring its transmittance below 1e-4.

    Args:
        means2d: N×2 pixel coordinates; conics: N×3 ``(A, B, C)``; opacities: N in [0, 1].
        channels: N×C values to blend; depths: N sort keys; radii: N int (0 = skip).
        background: C values blended with weight equal to the final transmittance.
        width, height: image size, pixels.

    Returns:
        ``(image, transmittance, n_contrib)``: H×W×C, H×W final transmittance, H×W int32 count of
        contributing Gaussians.
    """
    n_ch = channels.shape[1]
    dtype = channels.dtype
    nx, ny = tile_grid(width, height)
    rect = tile_rects(means2d, radii, width, height)
    order = torch.argsort(depths.detach(), stable=True)
    order = order[radii[order] > 0]
    r_sorted = rect[order]
    pieces, trans_pieces, count_pieces, pixel_ids = [], [], [], []
    for ty in range(ny):
        for tx in range(nx):
            xs = torch.arange(tx * TILE_PX, min((tx + 1) * TILE_PX, width), dtype=dtype)
            ys = torch.arange(ty * TILE_PX, min((ty + 1) * TILE_PX, height), dtype=dtype)
            py, px = torch.meshgrid(ys, xs, indexing="ij")
            px, py = px.reshape(-1), py.reshape(-1)
            pixel_ids.append((py * width + px).to(torch.int64))
            hit = (
                (r_sorted[:, 0] <= tx)
                & (tx < r_sorted[:, 2])
                & (r_sorted[:, 1] <= ty)
                & (ty < r_sorted[:, 3])
            )
            ids = order[hit]
            if ids.numel() == 0:
                pieces.append(background.expand(px.numel(), n_ch))
                trans_pieces.append(torch.ones(px.numel(), dtype=dtype))
                count_pieces.append(torch.zeros(px.numel(), dtype=torch.int32))
                continue
            dx = means2d[ids, 0:1] - px[None, :]
            dy = means2d[ids, 1:2] - py[None, :]
            A, B, C = conics[ids, 0:1], conics[ids, 1:2], conics[ids, 2:3]
            power = -0.5 * (A * dx * dx + C * dy * dy) - B * dx * dy
            alpha = torch.clamp(opacities[ids, None] * torch.exp(power), max=ALPHA_MAX)
            valid = alpha >= ALPHA_MIN
            t_run = torch.cumprod(1 - torch.where(valid, alpha, torch.zeros_like(alpha)).detach(), dim=0)
            used = valid & (t_run >= T_MIN)
            a_used = torch.where(used, alpha, torch.zeros_like(alpha))
            t_after = torch.cumprod(1 - a_used, dim=0)
            t_before = torch.cat([torch.ones_like(t_after[:1]), t_after[:-1]], dim=0)
            weights = a_used * t_before
            t_final = t_after[-1]
            pieces.append(weights.T @ channels[ids] + t_final[:, None] * background)
            trans_pieces.append(t_final)
            count_pieces.append(used.sum(0).to(torch.int32))
    inverse = torch.empty(width * height, dtype=torch.int64)
    inverse[torch.cat(pixel_ids)] = torch.arange(width * height)
    image = torch.cat(pieces)[inverse].reshape(height, width, n_ch)
    transmittance = torch.cat(trans_pieces)[inverse].reshape(height, width)
    n_contrib = torch.cat(count_pieces)[inverse].reshape(height, width)
    return image, transmittance, n_contrib
