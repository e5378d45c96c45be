"""All material images of a scene in one flat mip-mapped texel array.

:mod:`mgslam.ops.shading` samples it bilinearly at a level of detail from screen-space texel
steps, as a GPU does, so distant or grazing surfaces are filtered instead of aliasing into
spurious corners. Every texture wraps around; single images (posters, rugs) have uniform borders,
so the half texel that wraps at their edges does not show.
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
            flat = _pack(np.concatenate([level.reshape(-1, 3) for level in chain]))
            chains.append(flat)
            bases.append(offset)
            sizes.append(side)
            tiles.append(material.tile_m if material.tile_m is not None else (1.0, 1.0))
            offset += len(flat)
        self.texels = np.concatenate(chains)
        self.base = np.asarray(bases, np.int64)
        self.size = np.asarray(sizes, np.int64)
        max_level = np.log2(self.size).astype(np.int64) - 2
        # Per (material, level): first texel, side and level-0 → level scale (see mgslam.ops.shading).
        levels = np.arange(int(max_level.max()) + 1)
        side = np.maximum(self.size[:, None] >> levels[None, :], 1)
        self.level_start = (self.base[:, None] + (self.size[:, None] ** 2 - side**2) * 4 // 3).astype(
            np.int32
        )
        self.level_side = side.astype(np.int32)
        self.level_scale = (side / self.size[:, None]).astype(np.float32)
        self.last_level = max_level.astype(np.int32)
        self.tile_m = np.asarray(tiles, np.float32)

    def texel_scale(self, material: np.ndarray) -> np.ndarray:
        """Level-0 texels per texture-coordinate unit along (u, v) for each material (…×2 float32)."""
        return self.size[material, None].astype(np.float32) / self.tile_m[material]
