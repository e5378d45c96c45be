"""Native Gaussian rasteriser (csrc/raster) as two differentiable torch ops.

``project_gaussians`` and ``rasterize_gaussians`` have exactly the signatures and outputs of their
pure-PyTorch twins :func:`~mgslam.ops.raster_reference.project_reference` and
:func:`~mgslam.ops.raster_reference.rasterize_reference`; each wraps a private
``torch.autograd.Function`` whose backward is the native chain rule. Float32 CPU tensors only.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from mgslam.ops.native import core
from mgslam.ops.raster_reference import tile_grid


def _f32(t: torch.Tensor) -> torch.Tensor:
    return t.detach().to(torch.float32).contiguous()


def _intrinsics(fx: float, fy: float, cx: float, cy: float, width: int, height: int) -> tuple:
    return float(fx), float(fy), float(cx), float(cy), int(width), int(height)


class _Project(torch.autograd.Function):
    @staticmethod
    def forward(ctx, means, log_scales, quats_xyzw, cam_from_world, intrinsics, near_m):
        n = means.shape[0]
        means2d = torch.empty(n, 2)
        conics = torch.empty(n, 3)
        depths = torch.empty(n)
        radii = torch.empty(n, dtype=torch.int32)
        args = (_f32(means), _f32(log_scales), _f32(quats_xyzw), _f32(cam_from_world))
        core().raster_project_forward(*args, *intrinsics, float(near_m), means2d, conics, depths, radii)
        ctx.save_for_backward(*args, radii)
        ctx.intrinsics = intrinsics
        ctx.mark_non_differentiable(radii)
        return means2d, conics, depths, radii

    @staticmethod
    def backward(ctx, grad_means2d, grad_conics, grad_depths, _grad_radii):
        means, log_scales, quats, view, radii = ctx.saved_tensors
        n = means.shape[0]
        grad_means, grad_log_scales = torch.empty(n, 3), torch.empty(n, 3)
        grad_quats, grad_view = torch.empty(n, 4), torch.empty(4, 4)
        core().raster_project_backward(
            means, log_scales, quats, view, *ctx.intrinsics, radii,
            _f32(grad_means2d), _f32(grad_conics), _f32(grad_depths),
            grad_means, grad_log_scales, grad_quats, grad_view,
        )  # fmt: skip
        return grad_means, grad_log_scales, grad_quats, grad_view, None, None


def project_gaussians(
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
    """Native twin of :func:`~mgslam.ops.raster_reference.project_reference` (same arguments, outputs)."""
    intrinsics = _intrinsics(fx, fy, cx, cy, width, height)
    return _Project.apply(means, log_scales, quats_xyzw, cam_from_world, intrinsics, near_m)


@dataclass
class TileBins:
    """Per-tile Gaussian lists of one view (the native binning output, kept for the backward pass).

    Attributes:
        row_extent: N half heights (px) of each Gaussian's alpha >= 1/255 ellipse.
        pair_base: N + 1 offsets of each Gaussian's (tile, Gaussian) pairs, Gaussian-major.
        tile_offsets: n_tiles + 1 offsets into ``tile_gaussians``.
        tile_gaussians: P Gaussian ids, each tile's run sorted by depth.
        pair_slots: P Gaussian-major pair index of each list entry.
    """

    row_extent: torch.Tensor
    pair_base: torch.Tensor
    tile_offsets: torch.Tensor
    tile_gaussians: torch.Tensor
    pair_slots: torch.Tensor

    @property
    def n_pairs(self) -> int:
        return int(self.tile_gaussians.shape[0])


def bin_gaussians(
    means2d: torch.Tensor, conics: torch.Tensor, opacities: torch.Tensor, depths: torch.Tensor,
    radii: torch.Tensor, width: int, height: int,
) -> TileBins:  # fmt: skip
    """Sorts the visible Gaussians by depth into the 16×16 tiles they can reach (native, no grad)."""
    n = means2d.shape[0]
    m2d, con, op = _f32(means2d), _f32(conics), _f32(opacities)
    rects = torch.empty(n, 4, dtype=torch.int32)
    row_extent = torch.empty(n)
    pair_base = torch.empty(n + 1, dtype=torch.int64)
    radii = radii.to(torch.int32).contiguous()
    n_pairs = core().raster_bin_count(m2d, con, op, radii, width, height, rects, row_extent, pair_base)
    nx, ny = tile_grid(width, height)
    tile_offsets = torch.empty(nx * ny + 1, dtype=torch.int64)
    tile_gaussians = torch.empty(n_pairs, dtype=torch.int32)
    pair_slots = torch.empty(n_pairs, dtype=torch.int32)
    core().raster_bin_fill(
        _f32(depths), rects, pair_base, width, height, tile_offsets, tile_gaussians, pair_slots
    )
    return TileBins(row_extent, pair_base, tile_offsets, tile_gaussians, pair_slots)


def rasterize_forward_native(
    means2d: torch.Tensor, conics: torch.Tensor, opacities: torch.Tensor, channels: torch.Tensor,
    background: torch.Tensor, bins: TileBins, width: int, height: int,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, int]:  # fmt: skip
    """One native forward pass (no autograd).

    Returns:
        ``(image H×W×C, transmittance H×W, n_contrib H×W, last H×W, fragments)``; ``last`` is each
        pixel's last contributing list position (-1 if none), ``fragments`` the number of
        Gaussian-pixel evaluations.
    """
    n_ch = channels.shape[1]
    image = torch.empty(height, width, n_ch)
    transmittance = torch.empty(height, width)
    n_contrib = torch.empty(height, width, dtype=torch.int32)
    last = torch.empty(height, width, dtype=torch.int32)
    frags = core().raster_forward(
        _f32(means2d), _f32(conics), _f32(opacities), _f32(channels), _f32(background), bins.row_extent,
        width, height, bins.tile_offsets, bins.tile_gaussians, bins.pair_slots, bins.pair_base,
        image, transmittance, n_contrib, last,
    )  # fmt: skip
    return image, transmittance, n_contrib, last, int(frags)


def rasterize_backward_native(
    saved: tuple[torch.Tensor, ...], bins: TileBins, width: int, height: int,
    grad_image: torch.Tensor, grad_transmittance: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, int]:  # fmt: skip
    """One native backward pass; ``saved`` is ``(means2d, conics, opacities, channels, background,
    transmittance, last)`` of the forward. Returns the four gradients and the fragment count."""
    means2d, conics, opacities, channels, background, transmittance, last = saved
    n, n_ch = channels.shape
    g_means2d, g_conics = torch.empty(n, 2), torch.empty(n, 3)
    g_opacities, g_channels = torch.empty(n), torch.empty(n, n_ch)
    frags = core().raster_backward(
        means2d, conics, opacities, channels, background, bins.row_extent, width, height,
        bins.tile_offsets, bins.tile_gaussians, bins.pair_slots, bins.pair_base, transmittance, last,
        _f32(grad_image), _f32(grad_transmittance), g_means2d, g_conics, g_opacities, g_channels,
    )  # fmt: skip
    return g_means2d, g_conics, g_opacities, g_channels, int(frags)


def tile_fragments(
    means2d: torch.Tensor, conics: torch.Tensor, opacities: torch.Tensor, channels: torch.Tensor,
    depths: torch.Tensor, radii: torch.Tensor, width: int, height: int,
) -> tuple[int, int]:  # fmt: skip
    """Work of the tile kernels on projected Gaussians: the Gaussian-pixel evaluations of one native
    forward and one backward pass (black background, unit image and transmittance gradients), for
    benchmarks and tests. Lane width and the AVX2 row cut make them depend on the SIMD path."""
    with torch.no_grad():
        background = torch.zeros(channels.shape[1])
        bins = bin_gaussians(means2d, conics, opacities, depths, radii, width, height)
        image, trans, _, last, forward = rasterize_forward_native(
            means2d, conics, opacities, channels, background, bins, width, height
        )
        saved = (means2d, conics, opacities, channels, background, trans, last)
        *_, backward = rasterize_backward_native(
            saved, bins, width, height, torch.ones_like(image), torch.ones_like(trans)
        )
    return forward, backward


class _Rasterize(torch.autograd.Function):
    @staticmethod
    def forward(ctx, means2d, conics, opacities, channels, depths, radii, background, width, height):
        m2d, con, op, ch, bg = _f32(means2d), _f32(conics), _f32(opacities), _f32(channels), _f32(background)
        bins = bin_gaussians(m2d, con, op, depths, radii, width, height)
        image, transmittance, n_contrib, last, _ = rasterize_forward_native(
            m2d, con, op, ch, bg, bins, width, height
        )
        ctx.save_for_backward(m2d, con, op, ch, bg, transmittance, last)
        ctx.bins, ctx.size = bins, (width, height)
        ctx.mark_non_differentiable(n_contrib)
        return image, transmittance, n_contrib

    @staticmethod
    def backward(ctx, grad_image, grad_transmittance, _grad_n_contrib):
        grads = rasterize_backward_native(
            ctx.saved_tensors, ctx.bins, *ctx.size, grad_image, grad_transmittance
        )
        g_means2d, g_conics, g_opacities, g_channels, _ = grads
        return g_means2d, g_conics, g_opacities, g_channels, None, None, None, None, None


def rasterize_gaussians(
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
    """Native twin of :func:`~mgslam.ops.raster_reference.rasterize_reference` (same arguments, outputs)."""
    return _Rasterize.apply(
        means2d, conics, opacities, channels, depths, radii, background, int(width), int(height)
    )


def simd_path() -> str:
    """The SIMD path the native tile kernels take on this CPU (``avx512`` or ``avx2``)."""
    return str(core().raster_simd_path())


def force_simd_path(path: str) -> None:
    """Forces ``avx2`` or ``avx512`` tile kernels (``""`` = automatic); for benchmarks.

    Raises:
        ValueError: an unknown path, or ``avx512`` on a CPU without AVX-512 (it would die of SIGILL).
    """
    core().raster_force_simd_path(path)
