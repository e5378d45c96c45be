"""Which stages a resume runs."""

from __future__ import annotations

from mgslam.pipeline.stages import Stage, stages_to_run


def _noop() -> None:
    pass


STAGES = [
    Stage("mapping", _noop, replayed=True),
    Stage("refinement", _noop),
    Stage("outputs", _noop, needs_replay=True),
    Stage("evaluation", _noop),
]


def _names(done: list[str]) -> list[str]:
    return [s.name for s in stages_to_run(STAGES, done)]


def test_a_fresh_run_runs_every_stage():
    assert _names([]) == ["mapping", "refinement", "outputs", "evaluation"]


def test_done_stages_are_skipped_and_tracking_is_replayed_only_for_the_outputs():
    assert _names(["mapping"]) == ["mapping", "refinement", "outputs", "evaluation"]
    assert _names(["mapping", "refinement"]) == ["mapping", "outputs", "evaluation"]
    assert _names(["mapping", "refinement", "outputs"]) == ["evaluation"]


def test_a_complete_run_runs_nothing():
    assert _names(["mapping", "refinement", "outputs", "evaluation"]) == []
    assert stages_to_run(STAGES[:3], ["mapping", "refinement", "outputs"]) == []
