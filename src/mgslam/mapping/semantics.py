"""The fixed 3-channel colour code of each semantic class (what the semantic feature is fitted to).

Each class of :data:`mgslam.types.SEMANTIC_CLASSES` maps to a corner of the RGB cube, so a fitted
feature decodes back to a class by its nearest code. Ids outside the table count as ``unknown``.
"""

from __future__ import annotations

import numpy as np
import torch

from mgslam.types import SEMANTIC_CLASSES

#: Class name → code in [0, 1]^3.
SEMANTIC_CODES: dict[str, tuple[float, float, float]] = {
    "unknown": (0.0, 0.0, 0.0),
    "floor": (1.0, 0.0, 0.0),
    "ceiling": (0.0, 1.0, 0.0),
    "wall": (0.0, 0.0, 1.0),
    "object": (1.0, 1.0, 0.0),
}

SEMANTIC_DIM = 3


def _lookup_table() -> np.ndarray:
    table = np.tile(np.asarray(SEMANTIC_CODES["unknown"], np.float32), (256, 1))
    for name, class_id in SEMANTIC_CLASSES.items():
        table[class_id] = SEMANTIC_CODES[name]
    return table


_TABLE = _lookup_table()
_IDS = np.array(sorted(SEMANTIC_CLASSES.values()), dtype=np.uint8)


def encode_semantics(class_ids: np.ndarray) -> np.ndarray:
    """H×W uint8 class ids → H×W×3 float32 codes in [0, 1]."""
    return _TABLE[np.asarray(class_ids, dtype=np.uint8)]


def decode_semantics(features: np.ndarray | torch.Tensor) -> np.ndarray:
    """…×3 semantic features (rendered or per Gaussian) → …  uint8 class id of the nearest code."""
    values = features.detach().cpu().numpy() if isinstance(features, torch.Tensor) else np.asarray(features)
    codes = _TABLE[_IDS]
    dist = ((values[..., None, :] - codes) ** 2).sum(axis=-1)
    return _IDS[np.argmin(dist, axis=-1)]
