"""LPIPS (Zhang et al., CVPR 2018; version 0.1, AlexNet backbone), only from weights found locally.

Two weight files are needed and never downloaded:

- the ImageNet AlexNet backbone as torchvision saves it (``alexnet-owt-7be5be79.pth``; keys
  ``features.{0,3,6,8,10}.{weight,bias}``), and
- the LPIPS linear heads (``alex.pth`` of the ``lpips`` package, ``weights/v0.1/``; keys
  ``lin{0..4}.model.*.weight`` of shape 1×C×1×1).

They are looked up in, in order: the ``weights_dir`` argument, ``$MGSLAM_LPIPS_DIR``, the torch hub
cache (``torch.hub.get_dir()/checkpoints``) and an installed ``lpips`` package. When either is
missing, :func:`lpips_distance` returns ``None`` and reports say "n/a: weights not installed".
"""

from __future__ import annotations

import functools
import importlib.util
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from mgslam.errors import EvaluationError

logger = logging.getLogger(__name__)

BACKBONE_FILE = "alexnet-owt-7be5be79.pth"
HEADS_FILE = "alex.pth"
#: Channels of the five AlexNet ReLU outputs LPIPS compares.
_CHANNELS = (64, 192, 384, 256, 256)
#: LPIPS input normalisation (applied to images in -1..1).
_SHIFT = (-0.030, -0.088, -0.188)
_SCALE = (0.458, 0.448, 0.450)


@dataclass(frozen=True)
class LpipsWeights:
    """Paths of the two weight files."""

    backbone: Path
    heads: Path


def _search_dirs(weights_dir: str | Path | None) -> list[Path]:
    dirs = []
    if weights_dir is not None:
        dirs.append(Path(weights_dir))
    if os.environ.get("MGSLAM_LPIPS_DIR"):
        dirs.append(Path(os.environ["MGSLAM_LPIPS_DIR"]))
    dirs.append(Path(torch.hub.get_dir()) / "checkpoints")
    spec = importlib.util.find_spec("lpips")
    if spec is not None and spec.submodule_search_locations:
        dirs.extend(Path(p) / "weights" / "v0.1" for p in spec.submodule_search_locations)
    return dirs


def find_lpips_weights(weights_dir: str | Path | None = None) -> LpipsWeights | None:
    """The first backbone and heads files found in the search path, or ``None`` when one is missing."""
    dirs = _search_dirs(weights_dir)
    backbone = next((d / BACKBONE_FILE for d in dirs if (d / BACKBONE_FILE).is_file()), None)
    heads = next((d / HEADS_FILE for d in dirs if (d / HEADS_FILE).is_file()), None)
    if backbone is None or heads is None:
        logger.info("LPIPS weights not found in %s", ", ".join(map(str, dirs)))
        return None
    return LpipsWeights(backbone=backbone, heads=heads)


class LpipsAlex(nn.Module):
    """LPIPS v0.1 with an AlexNet feature extractor: distance of two N×3×H×W images in -1..1."""

    def __init__(self) -> None:
        super().__init__()
        # Conv layers of torchvision's AlexNet ``features`` (indices 0, 3, 6, 8, 10).
        self.convs = nn.ModuleList(
            [
                nn.Conv2d(3, 64, kernel_size=11, stride=4, padding=2),
                nn.Conv2d(64, 192, kernel_size=5, padding=2),
                nn.Conv2d(192, 384, kernel_size=3, padding=1),
                nn.Conv2d(384, 256, kernel_size=3, padding=1),
                nn.Conv2d(256, 256, kernel_size=3, padding=1),
            ]
        )
        self.heads = nn.ModuleList([nn.Conv2d(c, 1, kernel_size=1, bias=False) for c in _CHANNELS])
        self.register_buffer("shift", torch.tensor(_SHIFT).view(1, 3, 1, 1))
        self.register_buffer("scale", torch.tensor(_SCALE).view(1, 3, 1, 1))

    def load_weights(self, weights: LpipsWeights) -> None:
        """Loads the two files (state dicts) into this module.

        Raises:
            EvaluationError: a file cannot be read or lacks a tensor of the expected shape.
        """
        backbone = _load_state(weights.backbone)
        heads = _load_state(weights.heads)
        with torch.no_grad():
            for conv, index in zip(self.convs, (0, 3, 6, 8, 10), strict=True):
                for part in ("weight", "bias"):
                    _copy_into(getattr(conv, part), backbone, f"features.{index}.{part}", weights.backbone)
            for k, head in enumerate(self.heads):
                key = next((n for n in heads if n.startswith(f"lin{k}.") and n.endswith("weight")), None)
                _copy_into(head.weight, heads, key or f"lin{k}.model.1.weight", weights.heads)

    def _features(self, images: torch.Tensor) -> list[torch.Tensor]:
        x = (images - self.shift) / self.scale
        out = []
        for index, conv in enumerate(self.convs):
            if index in (1, 2):  # max-pool before conv2 and conv3, as AlexNet
                x = nn.functional.max_pool2d(x, kernel_size=3, stride=2)
            x = torch.relu(conv(x))
            out.append(x)
        return out

    def forward(self, first: torch.Tensor, second: torch.Tensor) -> torch.Tensor:
        """N distances of N×3×H×W image batches in -1..1."""
        total = torch.zeros(first.shape[0], dtype=first.dtype, device=first.device)
        for head, fa, fb in zip(self.heads, self._features(first), self._features(second), strict=True):
            na = fa / (torch.sqrt(torch.sum(fa**2, dim=1, keepdim=True)) + 1e-10)
            nb = fb / (torch.sqrt(torch.sum(fb**2, dim=1, keepdim=True)) + 1e-10)
            total = total + head((na - nb) ** 2).mean(dim=(1, 2, 3))
        return total


def _load_state(path: Path) -> dict[str, torch.Tensor]:
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a bad file
        raise EvaluationError(f"{path}: cannot read LPIPS weights ({exc})") from exc
    if not isinstance(state, dict):
        raise EvaluationError(f"{path}: LPIPS weights must be a state dict, got {type(state).__name__}")
    return state


def _copy_into(target: torch.Tensor, state: dict[str, torch.Tensor], key: str, path: Path) -> None:
    value = state.get(key)
    if value is None or tuple(value.shape) != tuple(target.shape):
        found = None if value is None else tuple(value.shape)
        raise EvaluationError(
            f"{path}: expected tensor {key!r} of shape {tuple(target.shape)}, found {found}"
        )
    target.copy_(value)


@functools.lru_cache(maxsize=2)
def _model(weights: LpipsWeights) -> LpipsAlex:
    model = LpipsAlex()
    model.load_weights(weights)
    return model.eval()


def _to_batch(image: np.ndarray) -> torch.Tensor:
    array = np.asarray(image)
    array = array.astype(np.float32) / 255.0 if array.dtype == np.uint8 else array.astype(np.float32)
    if array.ndim != 3 or array.shape[2] != 3:
        raise EvaluationError(f"LPIPS needs H×W×3 colour images, got shape {array.shape}")
    return torch.from_numpy(array * 2.0 - 1.0).permute(2, 0, 1)[None]


def lpips_distance(
    rendered: np.ndarray, reference: np.ndarray, *, weights_dir: str | Path | None = None
) -> float | None:
    """LPIPS (AlexNet, v0.1) of two H×W×3 images (uint8, or float in 0..1); ``None`` when the
    weights are not installed locally (see the module docstring for the search path)."""
    weights = find_lpips_weights(weights_dir)
    if weights is None:
        return None
    a, b = _to_batch(rendered), _to_batch(reference)
    if a.shape != b.shape:
        raise EvaluationError(f"LPIPS needs images of equal shape, got {tuple(a.shape)} and {tuple(b.shape)}")
    with torch.no_grad():
        return float(_model(weights)(a, b)[0])
