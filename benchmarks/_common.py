"""What the benchmark scripts share: cached synthetic data sets and the results JSON."""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

from mgslam.datasets.synthetic import synthesize
from mgslam.datasets.synthetic.config import SynthConfig

CACHE = Path(__file__).resolve().parent / ".cache"


def cached_synthetic(
    preset: str = "room", frames: int = 0, width: int = 640, height: int = 480, seed: int = 0
) -> Path:
    """The synthetic ``preset`` (``frames`` 0 = the preset's) of this size and seed, made on first use."""
    name = f"{preset}_{frames or 'default'}f_{width}x{height}" + (f"_seed{seed}" if seed else "")
    path = CACHE / name
    if not (path / "groundtruth.txt").is_file():
        print(f"synthesising {preset} ({width}x{height}, seed {seed}) into {path}", flush=True)
        config = SynthConfig(preset=preset, seed=seed, frames=frames or None, width=width, height=height)
        synthesize(config, path)
    return path


def write_results(path: Path, command: str, load_before: tuple[float, float, float], results: dict) -> None:
    """Writes ``results`` as JSON with the command, the machine and the load average around the run."""
    payload = {
        "command": command,
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        **results,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2) + "\n")
    print(f"wrote {path}")
