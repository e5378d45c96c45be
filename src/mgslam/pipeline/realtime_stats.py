"""Whether tracking kept up with the sensor: real-time factor, late frames, backlog.

Frame ``i`` *arrives* ``t_i - t_0`` seconds (its timestamp after the first one's) after the first
frame started processing, as a live camera would deliver it. A frame is *late* when it starts
processing more than one frame period (the median timestamp step) after it arrived; the *backlog*
when a frame starts is the number of frames that have arrived but not started yet. The real-time
factor is the span of the timestamps processed over the wall time spent (>= 1: kept up). mgslam
drops no frame: a frame that arrives while the tracker is busy waits, so ``dropped_frames`` is 0
and the lag shows as late frames and backlog.
"""

from __future__ import annotations

import bisect
import math
import time
from dataclasses import asdict, dataclass


@dataclass
class RealtimeSummary:
    """The figures of :class:`RealtimeStats` (metrics.json ``realtime``)."""

    real_time_factor: float
    frames_late: int
    max_backlog_frames: int
    max_mapping_backlog: int
    dropped_frames: int = 0

    def to_dict(self) -> dict:
        return asdict(self)

    def line(self) -> str:
        """``real-time factor 0.52, 250 frames late (backlog up to 120), mapping queue up to 3``."""
        behind = "" if self.real_time_factor >= 1 or not math.isfinite(self.real_time_factor) else " (behind)"
        return (
            f"real-time factor {self.real_time_factor:.2f}{behind}, {self.frames_late} frames late "
            f"(backlog up to {self.max_backlog_frames}), mapping queue up to {self.max_mapping_backlog}, "
            f"{self.dropped_frames} dropped"
        )


class RealtimeStats:
    """Records when each frame starts processing against when it would have arrived.

    Args:
        timestamps_s: the timestamps of the frames to be processed, in processing order.
        clock: seconds, monotonic (tests pass a fake one).
    """

    def __init__(self, timestamps_s, clock=time.perf_counter) -> None:
        first = float(timestamps_s[0]) if len(timestamps_s) else 0.0
        self._arrival_s = [float(t) - first for t in timestamps_s]
        steps = sorted(b - a for a, b in zip(self._arrival_s, self._arrival_s[1:], strict=False))
        self._period_s = steps[len(steps) // 2] if steps else 0.0
        self._clock = clock
        self._start: float | None = None
        self._started = 0
        self._late = 0
        self._max_backlog = 0
        self._max_mapping_backlog = 0
        self._end: float | None = None

    def frame_started(self) -> None:
        """Call when the next frame starts processing."""
        now = self._clock()
        if self._start is None:
            self._start = now
        elapsed = now - self._start
        i = self._started
        arrived = bisect.bisect_right(self._arrival_s, elapsed)  # timestamps are in order
        self._max_backlog = max(self._max_backlog, arrived - i - 1)
        if elapsed > self._arrival_s[i] + self._period_s:
            self._late += 1
        self._started += 1

    def frame_done(self, mapping_backlog: int = 0) -> None:
        """Call when the frame has been processed, with the mapping worker's queue length."""
        self._end = self._clock()
        self._max_mapping_backlog = max(self._max_mapping_backlog, int(mapping_backlog))

    def summary(self) -> RealtimeSummary:
        wall_s = (self._end - self._start) if self._start is not None and self._end is not None else 0.0
        span_s = self._arrival_s[self._started - 1] + self._period_s if self._started else 0.0
        return RealtimeSummary(
            real_time_factor=span_s / wall_s if wall_s > 0 else math.nan,
            frames_late=self._late,
            max_backlog_frames=self._max_backlog,
            max_mapping_backlog=self._max_mapping_backlog,
        )
