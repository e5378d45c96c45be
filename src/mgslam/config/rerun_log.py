"""Configuration of ``mgslam run --rerun FILE.rrd``; like the viewer's, not part of a run's
config.yaml: it changes what is recorded, never what is computed."""

from __future__ import annotations

from dataclasses import dataclass

from mgslam.config.base import doc_field, validate_fields


@dataclass(frozen=True)
class RerunConfig:
    """What the rerun recording holds and how often."""

    images_every: int = doc_field(
        1, "log the colour and depth images of every N-th frame (poses and features: every frame)", ge=1
    )
    jpeg_quality: int = doc_field(
        90, "JPEG quality of the logged colour images (0: uncompressed RGB)", ge=0, le=100
    )
    depth: bool = doc_field(True, "log the depth images (uint16 millimetres)")
    map_every_s: float = doc_field(
        30.0, "seconds between two copies of the Gaussian map logged (the final map is always logged; "
        "a copy of N Gaussians takes 44 N bytes of the file)", gt=0
    )

    def __post_init__(self) -> None:
        validate_fields(self)
