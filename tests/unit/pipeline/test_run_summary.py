"""A run that lost many frames says so in its summary line (and metrics.json, from the same fields)."""

from __future__ import annotations

import dataclasses

from mgslam.pipeline.system import RunSummary


def _summary(**kw) -> RunSummary:
    base = dict(
        n_frames=300, n_keyframes=20, n_mapping_frames=0, n_lost=0, n_skipped=0, n_gaussians=1000,
        wall_s=10.0, tracking_fps=30.0, resumed_messages=0,
    )  # fmt: skip
    return RunSummary(**(base | kw))


def test_a_clean_run_has_no_warning():
    line = _summary().line()
    assert "WARNING" not in line and "0 lost" in line


def test_a_run_that_lost_most_frames_warns_in_its_line_and_fields():
    s = _summary(n_lost=243, lost_fraction=0.81, warning="tracking lost 81% of the frames; ...")
    assert s.line().endswith("WARNING: tracking lost 81% of the frames; ...")
    fields = dataclasses.asdict(s)
    assert fields["lost_fraction"] == 0.81 and fields["warning"].startswith("tracking lost 81%")
