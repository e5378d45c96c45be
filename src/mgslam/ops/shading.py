"""Textured, lightmapped shading of ray-cast hits: native op and its numpy twin.

Used by the synthetic scene renderer. Per pixel hit on triangle ``p`` with barycentrics
``(w1, w2)``:

* texel coordinates ``t = c0 + w1 e1 + w2 e2`` from the face's table row;
* level of detail ``log2(max(1, footprint))``, the footprint being the larger of the horizontal and
  vertical texel step (each the smaller of the forward and backward step, only towards pixels on
  the same quad ``p >> 1``; 1 when there is none);
* albedo: bilinear blend (weights in 1/16) of four texels of the nearest mip level, textures
  wrapping around; texels hold R, G, B in the 16-bit lanes of a uint64, so the blend is integer
  arithmetic without carries and a full channel is 255 × 256;
* irradiance: bilinear in the quad's lightmap grid at the quad-local coordinates ``(a, b)``
  (``(w1 + w2, w2)`` on even triangles, ``(w1, w1 + w2)`` on odd ones);
* colour = albedo lanes × irradiance × ``gain``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.ops.native import core


@dataclass(frozen=True)
class ShadingTables:
    """Static per-scene arrays.

    Attributes:
        face_texel: T×6 float32 ``(x0, x1, x2, y0, y1, y2)``: texel x = x0 + w1 x1 + w2 x2, same for y.
        face_material: T int32.
        texels: N uint64 atlas texels (R, G, B in 16-bit lanes 0, 1, 2).
        level_start, level_side, level_scale: M×L first texel (int32), side (int32, power of two) and
            level-0 → level scale (float32) of each material's mip levels.
        last_level: M int32 coarsest level of each material.
        irradiance: G float32 lightmap samples.
        quad_offset, quad_na, quad_nb: Q int32 first sample and grid size (a, b) of each quad.
    """

    face_texel: np.ndarray
    face_material: np.ndarray
    texels: np.ndarray
    level_start: np.ndarray
    level_side: np.ndarray
    level_scale: np.ndarray
    last_level: np.ndarray
    irradiance: np.ndarray
    quad_offset: np.ndarray
    quad_na: np.ndarray
    quad_nb: np.ndarray

    def __post_init__(self) -> None:
        kinds = {
            "face_texel": np.float32, "face_material": np.int32, "texels": np.uint64, "level_start": np.int32,
            "level_side": np.int32, "level_scale": np.float32, "last_level": np.int32,
            "irradiance": np.float32, "quad_offset": np.int32, "quad_na": np.int32, "quad_nb": np.int32,
        }  # fmt: skip
        for name, dtype in kinds.items():
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=dtype))
        if self.face_texel.shape != (len(self.face_material), 6) or len(self.face_material) != 2 * len(
            self.quad_na
        ):
            raise ValueError("ShadingTables: face_texel must be T×6, face_material T, with T = 2 × quads")


def _check_hits(prim: np.ndarray, bary: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    prim = np.ascontiguousarray(prim, dtype=np.int32)
    bary = np.ascontiguousarray(bary, dtype=np.float32)
    if prim.ndim != 2 or bary.shape != (*prim.shape, 2):
        raise ValueError(f"prim must be H×W and bary H×W×2, got {prim.shape} and {bary.shape}")
    return prim, bary


def shade_textured(tables: ShadingTables, prim: np.ndarray, bary: np.ndarray, gain: float) -> np.ndarray:
    """H×W×3 float32 colour of hits ``prim`` (H×W, -1 = miss) at barycentrics ``bary`` (native core)."""
    prim, bary = _check_hits(prim, bary)
    rgb = np.empty((*prim.shape, 3), np.float32)
    scratch = np.empty((*prim.shape, 2), np.float32)
    t = tables
    core().shade_textured(
        t.face_texel, t.face_material, t.texels, t.level_start, t.level_side, t.level_scale, t.last_level,
        t.irradiance, t.quad_offset, t.quad_na, t.quad_nb, prim, bary, float(gain), scratch, rgb,
    )  # fmt: skip
    return rgb


def texel_coordinates_reference(tables: ShadingTables, face: np.ndarray, bary: np.ndarray):
    """Level-0 texel coordinates ``(x, y)`` (two arrays shaped like ``face``)."""
    f = tables.face_texel[face]
    w1, w2 = bary[..., 0], bary[..., 1]
    return f[..., 0] + w1 * f[..., 1] + w2 * f[..., 2], f[..., 3] + w1 * f[..., 4] + w2 * f[..., 5]


def level_of_detail_reference(tx: np.ndarray, ty: np.ndarray, surface: np.ndarray) -> np.ndarray:
    """H×W level of detail from texel coordinates, ignoring steps to other ``surface`` ids."""
    nan = np.float32(np.nan)
    steps = []
    for axis in (0, 1):
        same = np.diff(surface, axis=axis) == 0
        step = np.where(same, np.maximum(np.abs(np.diff(tx, axis=axis)), np.abs(np.diff(ty, axis=axis))), nan)
        both = np.full(surface.shape, nan, np.float32)
        head = (slice(None, -1), slice(None)) if axis == 0 else (slice(None), slice(None, -1))
        tail = (slice(1, None), slice(None)) if axis == 0 else (slice(None), slice(1, None))
        both[head] = step
        both[tail] = np.fmin(both[tail], step)
        steps.append(both)
    footprint = np.nan_to_num(np.fmax(*steps), nan=1.0)
    return np.log2(np.maximum(footprint, 1.0)).astype(np.float32)


def sample_albedo_reference(
    tables: ShadingTables, material: np.ndarray, tx: np.ndarray, ty: np.ndarray, lod: np.ndarray
) -> np.ndarray:
    """N uint64 blended texels (lanes R, G, B up to 255 × 256) at N texel coordinates."""
    n_levels = tables.level_start.shape[1]
    level = np.minimum(np.minimum(np.rint(lod).astype(np.int32), n_levels - 1), tables.last_level[material])
    key = material.astype(np.int32) * n_levels + level
    start, side = tables.level_start.ravel()[key], tables.level_side.ravel()[key]
    scale = tables.level_scale.ravel()[key]
    sx, sy = tx * scale - np.float32(0.5), ty * scale - np.float32(0.5)
    x0f, y0f = np.floor(sx), np.floor(sy)
    wx = np.rint((sx - x0f) * np.float32(16)).astype(np.uint64)
    wy = np.rint((sy - y0f) * np.float32(16)).astype(np.uint64)
    mask = side - 1
    x0, y0 = x0f.astype(np.int32) & mask, y0f.astype(np.int32) & mask
    x1, y1 = (x0 + 1) & mask, (y0 + 1) & mask
    row0, row1 = start + y0 * side, start + y1 * side
    tex, sixteen = tables.texels, np.uint64(16)
    upper = tex[row0 + x0] * (sixteen - wx) + tex[row0 + x1] * wx
    lower = tex[row1 + x0] * (sixteen - wx) + tex[row1 + x1] * wx
    return upper * (sixteen - wy) + lower * wy


def unpack_lanes(blend: np.ndarray) -> np.ndarray:
    """N×3 float32 channel values of N lane-packed uint64 texels."""
    lane = np.uint64(0xFFFF)
    return np.stack([blend & lane, (blend >> np.uint64(16)) & lane, blend >> np.uint64(32)], -1).astype(
        np.float32
    )


def sample_irradiance_reference(tables: ShadingTables, prim: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Bilinear lightmap irradiance (float32, shaped like ``prim``) at hits with barycentrics ``bary``."""
    w1, w2 = bary[..., 0], bary[..., 1]
    odd = (prim & 1).astype(bool)
    a = np.clip(np.where(odd, w1, w1 + w2), 0, 1)
    b = np.clip(np.where(odd, w1 + w2, w2), 0, 1)
    quad = prim >> 1
    n_a, n_b = tables.quad_na[quad], tables.quad_nb[quad]
    fa, fb = a * (n_a - 1).astype(np.float32), b * (n_b - 1).astype(np.float32)
    ia, ib = np.minimum(fa.astype(np.int32), n_a - 2), np.minimum(fb.astype(np.int32), n_b - 2)
    ta, tb = fa - ia.astype(np.float32), fb - ib.astype(np.float32)
    base = tables.quad_offset[quad] + ib * n_a + ia
    grid = tables.irradiance
    low = grid[base] * (1 - ta) + grid[base + 1] * ta
    high = grid[base + n_a] * (1 - ta) + grid[base + n_a + 1] * ta
    return low * (1 - tb) + high * tb


def shade_textured_reference(
    tables: ShadingTables, prim: np.ndarray, bary: np.ndarray, gain: float
) -> np.ndarray:
    """Pure-numpy twin of :func:`shade_textured` (tests only)."""
    prim, bary = _check_hits(prim, bary)
    hit = prim >= 0
    face = np.where(hit, prim, 0)
    tx, ty = texel_coordinates_reference(tables, face, bary)
    lod = level_of_detail_reference(tx, ty, np.where(hit, face >> 1, -1))
    blend = sample_albedo_reference(
        tables, tables.face_material[face].ravel(), tx.ravel(), ty.ravel(), lod.ravel()
    )
    scale = sample_irradiance_reference(tables, face, bary).ravel() * np.float32(gain)
    rgb = unpack_lanes(blend) * scale[:, None]
    return np.where(hit.reshape(-1, 1), rgb, 0.0).astype(np.float32).reshape(*prim.shape, 3)
