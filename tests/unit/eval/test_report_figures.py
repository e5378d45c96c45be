"""metrics.json figures grouped by stage with units from their names (report.html)."""

import pytest

from mgslam.eval.report_figures import format_value, label_and_unit, stage_tables


@pytest.mark.parametrize(
    ("key", "expected"),
    [
        ("map_size_mb", ("map size", "MB")),
        ("wall_s", ("wall", "s")),
        ("tracking_fps", ("tracking", "FPS")),
        ("ms_per_keyframe", ("time per keyframe", "ms")),
        ("pose_correction_deg", ("pose correction", "deg")),
        ("n_gaussians", ("number of gaussians", "")),
        ("lost_fraction", ("lost fraction", "")),
        ("ms", ("ms", "")),  # a bare unit name is a name
    ],
)
def test_label_and_unit(key, expected):
    assert label_and_unit(key) == expected


def test_values():
    assert [format_value(v) for v in (True, 3, "cpu", 0.5, 0.012345, 2.0, float("nan"))] == [
        "yes", "3", "cpu", "0.500", "0.01235", "2.000", "nan"
    ]


def test_sections_in_stage_order_with_nesting_and_leaving_out_lists_timings_and_evaluation():
    metrics = {
        "evaluation": {"ate": 1.0},
        "zeta": {"wall_s": 1.5},
        "mapping": {"refine": {"iters": 10, "deep": {"deeper": {"x": 1}}}, "map_size_mb": 0.25},
        "run": {"n_frames": 12, "complete": True, "samples": [1, 2], "missing": None},
        "timings_ms": {"tracking": {"a": {"mean_ms": 1.0}}},
        "memory": {"timing": {"a": {"mean_ms": 2.0}}, "peak_rss_mb": 512.0},
    }
    tables = stage_tables(metrics)
    assert [title for title, _ in tables] == ["Run and tracking", "Mapping", "Memory", "Zeta"]
    assert tables[0][1] == [["number of frames", "12", ""], ["complete", "yes", ""]]
    assert tables[1][1] == [["refine: iters", "10", ""], ["map size", "0.250", "MB"]]
    assert tables[2][1] == [["peak rss", "512.000", "MB"]]
    assert tables[3][1] == [["wall", "1.500", "s"]]
