"""Synthetic data sets for the benchmarks, generated once under ``benchmarks/.cache``."""

from __future__ import annotations

from pathlib import Path

from mgslam.datasets.synthetic import synthesize
from mgslam.datasets.synthetic.config import SynthConfig

CACHE = Path(__file__).resolve().parent / ".cache"


def cached_synthetic(preset: str = "room", frames: int = 0, width: int = 640, height: int = 480) -> Path:
    """The synthetic ``preset`` (seed 0; ``frames`` 0 = the preset's) of this size, made on first use."""
    path = CACHE / f"{preset}_{frames or 'default'}f_{width}x{height}"
    if not (path / "groundtruth.txt").is_file():
        print(f"synthesising {preset} ({width}x{height}) into {path}", flush=True)
        config = SynthConfig(preset=preset, seed=0, frames=frames or None, width=width, height=height)
        synthesize(config, path)
    return path
