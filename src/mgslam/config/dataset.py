"""How ``mgslam run`` opens its sequence: overrides of what the data set's own files say.

Saved with the run's ``config.yaml`` so that ``--config`` and ``--resume`` open the data the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

from mgslam.config.base import doc_field, validate_fields


@dataclass(frozen=True)
class DatasetConfig:
    """Arguments of :func:`mgslam.datasets.open_sequence` beyond the folder."""

    depth_scale: float | None = doc_field(
        None,
        "depth units per metre, overriding the format's default or calibration file "
        "(null = the data set's own; set by --depth-scale)",
        gt=0,
    )
    undistort: bool = doc_field(
        True, "undistort the frames when the camera has distortion coefficients (False: use them as stored)"
    )

    def __post_init__(self) -> None:
        validate_fields(self)
