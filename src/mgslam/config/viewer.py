"""Configuration of the web viewer (``mgslam view``, ``mgslam run --viewer``); not part of a run's
config.yaml: it changes what is shown, never what is computed."""

from __future__ import annotations

from dataclasses import dataclass

from mgslam.config.base import doc_field, validate_fields


@dataclass(frozen=True)
class ViewerConfig:
    """Where the viewer listens and how often the live viewer redraws."""

    host: str = doc_field("127.0.0.1", "address the viewer binds to (0.0.0.0: every interface)")
    port: int = doc_field(
        8080, "TCP port of the viewer's page and websocket (the next free one when taken; 0: any free one)",
        ge=0, le=65535,
    )
    frame_rate_hz: float = doc_field(
        4.0, "live viewer: most redraws per second of the current frame, camera and trajectory", gt=0
    )
    map_every_s: float = doc_field(
        3.0, "live viewer: seconds between two copies of the Gaussian map sent to the browser", gt=0
    )
    image_width_px: int = doc_field(
        320, "width the current frame and the keyframe images are shown at (height follows)", ge=16
    )
    frustum_scale_m: float = doc_field(0.12, "depth of the drawn camera frusta, metres", gt=0)

    def __post_init__(self) -> None:
        validate_fields(self)
