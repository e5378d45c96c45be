"""The sequence interface every loader implements.

A :class:`Sequence` is lazy (frames are read on access), indexable, iterable and sized. Loaders
validate the layout when they are opened (missing files, empty lists, NaN poses) and raise
:class:`~mgslam.errors.DatasetError` naming the file and the problem; a frame that turns out to be
corrupt when it is read raises the same error, which the pipeline reports and skips.
"""

from __future__ import annotations

import abc
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from mgslam.types import Camera, Frame


class Sequence(abc.ABC):
    """An RGB-D sequence on disk.

    Attributes:
        path: the folder the sequence was read from.
        camera: intrinsics of the (undistorted) images the frames deliver.
        depth_scale: stored depth units per metre.
        format_name: short name of the detected layout ("tum", "replica", ...).
    """

    format_name: str = "unknown"

    def __init__(self, path: Path, camera: Camera, depth_scale: float) -> None:
        self.path = Path(path)
        self.camera = camera
        self.depth_scale = float(depth_scale)

    @property
    def name(self) -> str:
        return self.path.name

    @abc.abstractmethod
    def __len__(self) -> int: ...

    @abc.abstractmethod
    def _load(self, index: int) -> Frame:
        """Reads frame ``index`` (0 <= index < len)."""

    @property
    @abc.abstractmethod
    def timestamps(self) -> np.ndarray:
        """N float64 timestamps in seconds, one per frame."""

    def ground_truth(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(timestamps_s, world_from_cam N×4×4)`` of the ground truth, or ``None`` when absent.

        The timestamps are the ground truth's own (TUM mocap runs at 100 Hz); evaluation associates
        them with the estimate. Loaders whose ground truth is per frame return frame timestamps.
        """
        return None

    @property
    def has_semantics(self) -> bool:
        return False

    def __getitem__(self, index: int) -> Frame:
        n = len(self)
        if index < 0:
            index += n
        if not 0 <= index < n:
            raise IndexError(f"frame {index} out of range for {n} frames in {self.path}")
        return self._load(index)

    def __iter__(self) -> Iterator[Frame]:
        for index in range(len(self)):
            yield self._load(index)
