"""What a running :class:`~mgslam.pipeline.system.SlamSystem` tells its observers (a live viewer,
a logger): one event per tracked frame, one per mapped keyframe, one at the end.

Observers are called synchronously: ``frame_tracked`` on the tracking thread right after
:meth:`Tracker.track`, ``map_updated`` on the mapping thread after a keyframe is mapped (and once
more, on the caller's thread, after the final refinement). An observer must return at once (hand
the event to its own thread) or it slows the run down; the events hold references, never copies.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

from mgslam.io.ply_gaussians import GaussianArrays
from mgslam.tracking import TrackResult
from mgslam.types import Frame

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class FrameTracked:
    """One frame went through tracking.

    Attributes:
        frame_index: index of the frame in the sequence.
        frame: the measurement (rgb uint8 H×W×3, depth float32 metres); do not modify it.
        result: the tracker's output (``world_from_cam`` 4×4 metres, state, tracked points and lines).
        n_keyframes: keyframes the tracker holds after this frame.
    """

    frame_index: int
    frame: Frame
    result: TrackResult
    n_keyframes: int


@dataclass(frozen=True)
class MapUpdated:
    """The Gaussian map changed (a keyframe was mapped, or the final refinement ended).

    Attributes:
        n_keyframes_mapped: keyframes (and mapping frames) this process has mapped so far.
        n_gaussians: Gaussians in the map now.
        snapshot: returns a copy of the map. It takes the mapper's lock: called in the callback
            (between two keyframes) it does not wait; from another thread it waits while a keyframe
            is being mapped.
        final: True for the map after the final refinement.
    """

    n_keyframes_mapped: int
    n_gaussians: int
    snapshot: Callable[[], GaussianArrays]
    final: bool = False


class RunObserver:
    """Receives a run's events; every method is a no-op here, subclasses override what they use."""

    def frame_tracked(self, event: FrameTracked) -> None:
        """Called on the tracking thread after each tracked frame."""

    def map_updated(self, event: MapUpdated) -> None:
        """Called after each mapped keyframe and after the final refinement."""

    def run_finished(self) -> None:
        """Called once when the run's stages are done (or it was interrupted)."""


class MapThrottle:
    """Copies the map of at most one :class:`MapUpdated` every ``every_s`` seconds (and of every
    final one), for an observer that shows or records snapshots.

    Call :meth:`take` in ``map_updated``, where the mapper's lock is free; a failing copy is logged
    and skipped, never raised into the mapping thread.
    """

    def __init__(self, every_s: float, clock: Callable[[], float] = time.perf_counter) -> None:
        self.every_s = every_s
        self._clock = clock
        self._taken_at = -float("inf")

    def take(self, event: MapUpdated) -> GaussianArrays | None:
        """The map's copy, or None: too soon after the last one, or the copy failed."""
        now = self._clock()
        if not event.final and now - self._taken_at < self.every_s:
            return None
        self._taken_at = now
        try:
            return event.snapshot()
        except Exception:  # an observer must never stop the mapping thread
            logger.exception("copying the map for an observer failed")
            return None
