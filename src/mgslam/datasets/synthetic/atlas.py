"""All material images of a scene in one flat mip-mapped texel array, sampled bilinearly.

The level of detail comes from screen-space derivatives of the texture coordinates, as a GPU
does, so distant or grazing surfaces are filtered instead of aliasing into spurious corners.
Every texture wraps around; single images (posters, rugs) have uniform borders, so the half texel
that wraps at their edges does not show.
"""

from __future__ import annotations

import cv2
import numpy as np

from mgslam.datasets.synthetic.textures import Material


def _mip_chain(image: np.ndarray) -> list[np.ndarray]:
    """Levels from S×S down to 4×4 by exact 2×2 box averages (keeps tiling textures periodic)."""
    levels = [image.astype(np.float32)]
    while levels[-1].shape[0] > 4:
        half = levels[-1].shape[0] // 2
        levels.append(cv2.resize(levels[-1], (half, half), interpolation=cv2.INTER_AREA))
    return levels


def _pack(rgb: np.ndarray) -> np.ndarray:
    """N×3 values 0..255 → N uint64 with R, G, B in the 16-bit lanes 0, 1, 2 (little endian)."""
    lanes = np.zeros((len(rgb), 4), np.uint16)
    lanes[:, :3] = np.clip(rgb + 0.5, 0, 255)
    return lanes.view("<u8").ravel()


class TextureAtlas:
    """Mip chains of every material, concatenated.

    Each texel is one uint64 holding R, G, B in 16-bit lanes, so a bilinear blend with integer
    weights summing to 256 (1/16-texel precision) is four gathers and multiply-adds of whole
    texels, without carries between the lanes.

    Args:
        materials: the scene's materials; each image must be square with a power-of-two side.
    """

    def __init__(self, materials: list[Material]) -> None:
        chains, bases, sizes, tiles = [], [], [], []
        offset = 0
        for material in materials:
            side = material.image.shape[0]
            if material.image.shape != (side, side, 3) or side & (side - 1):
                raise ValueError(f"material {material.name!r}: image must be S×S×3 with S a power of two")
            chain = _mip_chain(material.image)
            flat = np.clip(np.concatenate([level.reshape(-1, 3) for level in chain]) + 0.5, 0, 255).astype(
                np.uint64
            )
            chains.append(flat[:, 0] | (flat[:, 1] << np.uint64(16)) | (flat[:, 2] << np.uint64(32)))
            bases.append(offset)
            sizes.append(side)
            tiles.append(material.tile_m if material.tile_m is not None else (1.0, 1.0))
            offset += len(flat)
        self.texels = np.concatenate(chains)
        self.base = np.asarray(bases, np.int64)
        self.size = np.asarray(sizes, np.int64)
        max_level = np.log2(self.size).astype(np.int64) - 2
        # Per (material, level) tables: first texel, side and level-0 → level scale.
        self._n_levels = int(max_level.max()) + 1
        levels = np.arange(self._n_levels)
        side = np.maximum(self.size[:, None] >> levels[None, :], 1)
        self._start = (
            (self.base[:, None] + (self.size[:, None] ** 2 - side**2) * 4 // 3).astype(np.int32).ravel()
        )
        self._side = side.astype(np.int32).ravel()
        self._scale = (side / self.size[:, None]).astype(np.float32).ravel()
        self._last_key = (np.arange(len(materials)) * self._n_levels + max_level).astype(np.int32)
        self.tile_m = np.asarray(tiles, np.float32)

    def texel_scale(self, material: np.ndarray) -> np.ndarray:
        """Level-0 texels per texture-coordinate unit along (u, v) for each material (…×2 float32)."""
        return self.size[material, None].astype(np.float32) / self.tile_m[material]

    @staticmethod
    def lod(texel_xy: np.ndarray, surface: np.ndarray) -> np.ndarray:
        """Level of detail (H×W float32) from an H×W×2 image of level-0 texel coordinates.

        The footprint of a pixel is the larger of its texel steps to the right and downwards,
        each the smaller of the forward and backward step; steps to a pixel of another
        ``surface`` (H×W ids of continuous texture mappings) are ignored.
        """
        nan = np.float32(np.nan)
        steps = []
        for axis in (0, 1):
            same = np.diff(surface, axis=axis) == 0
            delta = np.abs(np.diff(texel_xy, axis=axis))
            step = np.where(same, np.maximum(delta[..., 0], delta[..., 1]), nan)
            both = np.full(surface.shape, nan, np.float32)
            head = (slice(None, -1), slice(None)) if axis == 0 else (slice(None), slice(None, -1))
            tail = (slice(1, None), slice(None)) if axis == 0 else (slice(None), slice(1, None))
            both[head] = step
            both[tail] = np.fmin(both[tail], step)
            steps.append(both)
        footprint = np.nan_to_num(np.fmax(*steps), nan=1.0)
        return np.log2(np.maximum(footprint, 1.0)).astype(np.float32)

    def sample(self, material: np.ndarray, texel_xy: np.ndarray, lod: np.ndarray) -> tuple[np.ndarray, ...]:
        """Bilinear albedo from the nearest mip level; textures wrap around.

        Args:
            material: N material indices; texel_xy: N×2 level-0 texel coordinates; lod: N levels.

        Returns:
            Three N float32 arrays (R, G, B) scaled so that 255 × 256 is full intensity.
        """
        key = material.astype(np.int32) * self._n_levels + np.minimum(
            np.rint(lod).astype(np.int32), self._n_levels - 1
        )
        key = np.minimum(key, self._last_key[material])
        start, side, scale = self._start[key], self._side[key], self._scale[key]
        sx = texel_xy[:, 0] * scale - 0.5
        sy = texel_xy[:, 1] * scale - 0.5
        x0f, y0f = np.floor(sx), np.floor(sy)
        wx = np.rint((sx - x0f) * 16).astype(np.uint64)
        wy = np.rint((sy - y0f) * 16).astype(np.uint64)
        mask = side - 1
        x0, y0 = x0f.astype(np.int32) & mask, y0f.astype(np.int32) & mask
        x1, y1 = (x0 + 1) & mask, (y0 + 1) & mask
        row0, row1 = start + y0 * side, start + y1 * side
        tex = self.texels
        sixteen = np.uint64(16)
        upper = tex[row0 + x0] * (sixteen - wx) + tex[row0 + x1] * wx
        lower = tex[row1 + x0] * (sixteen - wx) + tex[row1 + x1] * wx
        blend = upper * (sixteen - wy) + lower * wy
        lane = np.uint64(0xFFFF)
        return (
            (blend & lane).astype(np.float32),
            ((blend >> sixteen) & lane).astype(np.float32),
            (blend >> np.uint64(32)).astype(np.float32),
        )
