"""Real-time factor, late frames and backlog against a fake clock."""

from __future__ import annotations

import math

import pytest

from mgslam.pipeline.realtime_stats import RealtimeStats


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _run(period_s: float, cost_s: float, n: int = 30):
    clock = _Clock()
    stats = RealtimeStats([10.0 + i * period_s for i in range(n)], clock=clock)
    for _ in range(n):
        stats.frame_started()
        clock.now += cost_s
        stats.frame_done(mapping_backlog=2)
    return stats.summary()


def test_a_tracker_twice_as_slow_as_the_sensor_falls_behind():
    summary = _run(period_s=1 / 32, cost_s=1 / 16)
    assert summary.real_time_factor == pytest.approx(0.5)
    # Frame i starts at i/16 s and arrived at i/32 s: late once i/32 > 1/32, i.e. from i = 2.
    assert summary.frames_late == 28
    # Frame i finds min(2i + 1, 30) frames arrived, i started: backlog min(i, 29 - i), at most 14.
    assert summary.max_backlog_frames == 14
    assert summary.max_mapping_backlog == 2 and summary.dropped_frames == 0
    assert "(behind)" in summary.line() and "28 frames late" in summary.line()


def test_a_fast_tracker_keeps_up():
    summary = _run(period_s=1 / 32, cost_s=1 / 64)
    assert summary.real_time_factor == pytest.approx(2.0)
    assert summary.frames_late == 0 and summary.max_backlog_frames == 0
    assert "(behind)" not in summary.line()


def test_no_frame_gives_nan():
    assert math.isnan(RealtimeStats([]).summary().real_time_factor)
