"""The whole system's configuration, composed of the component configs, and its presets."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from mgslam.config.base import check, doc_field
from mgslam.config.mapping import MAPPING_PRESETS, MappingConfig
from mgslam.config.structure import StructureConfig
from mgslam.config.tracking import TrackingConfig, tracking_preset
from mgslam.errors import ConfigError

_OWNER = "SlamConfig"
MODES = ("offline", "realtime")


@dataclass(frozen=True)
class SlamConfig:
    """Everything ``mgslam run`` needs; saved as ``config.yaml`` with every run."""

    mode: str = doc_field(
        "offline",
        "offline: every keyframe is fully mapped, deterministic from the seed; "
        "realtime: tracking never waits, mapping does what it can and catches up at the end",
    )
    seed: int = doc_field(0, "seed of every random draw (mapping window, Gaussian insertion)")
    mapping_enabled: bool = doc_field(True, "build the Gaussian map (False: tracking only, as --no-map)")
    max_frames: int = doc_field(0, "process only the first N frames (0 = all)")
    frame_stride: int = doc_field(1, "use every N-th frame of the sequence")
    checkpoint_every_keyframes: int = doc_field(
        10, "a checkpoint (map state, trajectory so far) is written after this many mapped keyframes"
    )
    evaluate_every: int = doc_field(5, "rendering metrics on every N-th frame (DESIGN.md protocol)")
    map_min_seen_fraction: float = doc_field(
        0.8,
        "a tracked frame that is not a keyframe is mapped too when the last 3 mapped frames' depth saw "
        "less than this share of its view (new surface; 0 = map the tracker's keyframes only)",
    )
    tracking: TrackingConfig = field(default_factory=TrackingConfig, metadata={"doc": "the tracker"})
    mapping: MappingConfig = field(
        default_factory=lambda: MAPPING_PRESETS["cpu"], metadata={"doc": "the Gaussian mapping backend"}
    )
    structure: StructureConfig = field(
        default_factory=StructureConfig, metadata={"doc": "Manhattan calibration and structure completion"}
    )

    def __post_init__(self) -> None:
        check(self.mode in MODES, _OWNER, "mode", f"must be one of {', '.join(MODES)}, got {self.mode!r}")
        check(self.max_frames >= 0, _OWNER, "max_frames", f"must be >= 0, got {self.max_frames}")
        check(self.frame_stride >= 1, _OWNER, "frame_stride", f"must be >= 1, got {self.frame_stride}")
        check(self.checkpoint_every_keyframes >= 1, _OWNER, "checkpoint_every_keyframes", "must be >= 1")
        check(self.evaluate_every >= 1, _OWNER, "evaluate_every", "must be >= 1")
        check(
            0 <= self.map_min_seen_fraction <= 1,
            _OWNER,
            "map_min_seen_fraction",
            f"must be in [0, 1], got {self.map_min_seen_fraction}",
        )


def slam_preset(name: str) -> SlamConfig:
    """Named presets.

    ``default``: the tracker's default features (measured as accurate as the paper's counts and
    faster), CPU mapping settings (half resolution, 60 iterations per keyframe). ``paper``: the
    paper's feature counts and full mapping schedule (slow on a CPU). ``preview``: a map in seconds
    (10 iterations per keyframe, 50 of refinement) to check a data set or the installation, not for
    quality.
    """
    if name == "default":
        return SlamConfig()
    if name == "paper":
        return SlamConfig(tracking=tracking_preset("paper"), mapping=MAPPING_PRESETS["paper"])
    if name == "preview":
        preview = dataclasses.replace(MAPPING_PRESETS["cpu"], iters_per_keyframe=10, refine_iters=50)
        return SlamConfig(mapping=preview)
    raise ConfigError(f"unknown preset {name!r}; known: {', '.join(SLAM_PRESETS)}")


SLAM_PRESETS = ("default", "paper", "preview")
