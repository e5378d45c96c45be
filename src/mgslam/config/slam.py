"""The whole system's configuration, composed of the component configs, and its presets."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from mgslam.config.base import apply_diff, doc_field, validate_fields
from mgslam.config.dataset import DatasetConfig
from mgslam.config.loop import LoopConfig
from mgslam.config.mapping import MAPPING_PRESETS, MappingConfig
from mgslam.config.mesh import MeshConfig
from mgslam.config.structure import StructureConfig
from mgslam.config.tracking import TrackingConfig, tracking_preset
from mgslam.config.yaml_text import read_yaml_mapping
from mgslam.errors import ConfigError

MODES = ("offline", "realtime")
SLAM_PRESETS = ("default", "paper", "preview")


@dataclass(frozen=True)
class SlamConfig:
    """Everything ``mgslam run`` needs; saved as ``config.yaml`` with every run."""

    preset: str = doc_field(
        "default",
        "the named preset this config starts from: a config file's other keys are changes to it",
        choices=SLAM_PRESETS,
    )
    mode: str = doc_field(
        "offline",
        "offline: every keyframe is fully mapped, deterministic from the seed; "
        "realtime: tracking never waits, mapping does what it can and catches up at the end",
        choices=MODES,
    )
    seed: int = doc_field(
        0, "seed of every random draw (mapping window, Gaussian insertion)", ge=0, lt=2**32
    )
    mapping_enabled: bool = doc_field(True, "build the Gaussian map (False: tracking only, as --no-map)")
    max_frames: int = doc_field(0, "process only the first N frames (0 = all)", ge=0)
    frame_stride: int = doc_field(1, "use every N-th frame of the sequence", ge=1)
    checkpoint_every_keyframes: int = doc_field(
        10,
        "a checkpoint (mapper state and the count of mapping messages it holds) is written after this many "
        "mapped keyframes",
        ge=1,
    )
    evaluate_every: int = doc_field(5, "rendering metrics on every N-th frame (DESIGN.md protocol)", ge=1)
    map_min_seen_fraction: float = doc_field(
        0.8,
        "a tracked frame that is not a keyframe is mapped too when the last 3 mapped frames' depth saw "
        "less than this share of its view (new surface; 0 = map the tracker's keyframes only)",
        ge=0,
        le=1,
    )
    map_closing_min_seen_fraction: float = doc_field(
        0.95,
        "when the sequence ends, the frames tracked since the last mapped one are mapped too (the one "
        "showing most new surface first) while the recent mapped frames saw less than this share of "
        "one of them (0 = off: surface first seen at the very end stays unmapped)",
        ge=0,
        le=1,
    )
    map_closing_max_frames: int = doc_field(
        3, "at most this many such closing mapping frames at the end of the sequence", ge=0
    )
    tracking: TrackingConfig = field(default_factory=TrackingConfig, metadata={"doc": "the tracker"})
    loop: LoopConfig = field(
        default_factory=LoopConfig, metadata={"doc": "place recognition, relocalisation and loop closure"}
    )
    mapping: MappingConfig = field(
        default_factory=lambda: MAPPING_PRESETS["cpu"], metadata={"doc": "the Gaussian mapping backend"}
    )
    structure: StructureConfig = field(
        default_factory=StructureConfig, metadata={"doc": "Manhattan calibration and structure completion"}
    )
    mesh: MeshConfig = field(default_factory=MeshConfig, metadata={"doc": "the mesh stage (mesh.ply)"})
    dataset: DatasetConfig = field(
        default_factory=DatasetConfig, metadata={"doc": "how the sequence is opened (--depth-scale)"}
    )

    def __post_init__(self) -> None:
        validate_fields(self)


def slam_preset(name: str) -> SlamConfig:
    """Named presets.

    ``default``: the tracker's default features (measured as accurate as the paper's counts and
    faster), CPU mapping settings (half resolution, 60 iterations per keyframe). ``paper``: the
    paper's feature counts and full mapping schedule (slow on a CPU). ``preview``: a map in seconds
    (10 iterations per keyframe, 50 of refinement, a coarse mesh) to check a data set or the
    installation, not for quality.
    """
    if name == "default":
        return SlamConfig()
    if name == "paper":
        return SlamConfig(preset=name, tracking=tracking_preset("paper"), mapping=MAPPING_PRESETS["paper"])
    if name == "preview":
        preview = dataclasses.replace(MAPPING_PRESETS["cpu"], iters_per_keyframe=10, refine_iters=50)
        quick_mesh = MeshConfig(refine_iters=20, surface_points=50_000, poisson_depth=8)
        return SlamConfig(preset=name, mapping=preview, mesh=quick_mesh)
    raise ConfigError(f"unknown preset {name!r}; known: {', '.join(SLAM_PRESETS)}")


def load_config(path: str | Path, preset: str | None = None) -> SlamConfig:
    """A config file applied as a diff onto the preset it names (``preset: paper``).

    Keys the file omits keep the preset's values at every depth, so ``mapping: {iters_per_keyframe:
    60}`` changes that one field; a run's ``config.yaml`` (every key) reloads to the same config.

    Args:
        path: the YAML file.
        preset: the preset to start from when the file names none (default ``"default"``); a file
            naming a different one is an error.

    Raises:
        ConfigError: one sentence naming the file and the key (or line).
    """
    data = read_yaml_mapping(path)
    named = data.get("preset", preset or "default")
    if named not in SLAM_PRESETS:
        raise ConfigError(f"{path}: preset: must be one of {', '.join(SLAM_PRESETS)}, got {named!r}")
    if preset is not None and named != preset:
        raise ConfigError(f"{path}: preset: the file starts from {named!r} but --preset asks for {preset!r}")
    return apply_diff(slam_preset(named), data, str(path))
