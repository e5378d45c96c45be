"""The run's own figures of metrics.json grouped by the stage that wrote them, with their units, for
report.html: one table per top-level section (``run``, ``realtime``, ``mapping``, ...).

Units come from the names (DESIGN.md "units as suffixes"): ``wall_s`` is shown as "wall" in s,
``map_size_mb`` as "map size" in MB. Timing tables (``{stage: {mean_ms, ...}}``), lists and the
evaluation section are left out: the report shows them elsewhere.
"""

from __future__ import annotations

import math

#: metrics.json section -> the report's title for it, in the order shown; other sections follow.
STAGE_TITLES = {
    "run": "Run and tracking",
    "realtime": "Real time",
    "mapping": "Mapping",
    "structure": "Structure completion",
    "mesh": "Mesh",
    "memory": "Memory",
}
#: Sections never shown here (the evaluation has its own sections, timings their table).
SKIPPED_SECTIONS = ("evaluation", "timings_ms")
#: Name suffix -> unit, longest first.
UNIT_SUFFIXES = (
    ("_fps", "FPS"), ("_deg", "deg"), ("_ms", "ms"), ("_mb", "MB"), ("_cm", "cm"), ("_px", "px"),
    ("_db", "dB"), ("_s", "s"), ("_m", "m"),
)
#: Deepest nesting shown (section.key.subkey).
MAX_DEPTH = 3


def label_and_unit(key: str) -> tuple[str, str]:
    """``("map size", "MB")`` for ``map_size_mb``, ``("time per keyframe", "ms")`` for
    ``ms_per_keyframe``; ``n_`` reads "number of"; a name without a unit suffix has no unit."""
    if key.startswith("ms_per_"):
        return "time per " + key[len("ms_per_") :].replace("_", " "), "ms"
    unit = ""
    for suffix, name in UNIT_SUFFIXES:
        if key.endswith(suffix) and len(key) > len(suffix):
            key, unit = key[: -len(suffix)], name
            break
    if key.startswith("n_"):
        key = "number of " + key[2:]
    return key.replace("_", " "), unit


def format_value(value) -> str:
    """Booleans as yes/no, integers as they are, floats with 3 decimals (4 significant below 0.1)."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int) or isinstance(value, str):
        return str(value)
    if not math.isfinite(value):
        return str(value)
    return f"{value:.4g}" if 0 < abs(value) < 0.1 else f"{value:.3f}"


def is_timing_table(value) -> bool:
    """A ``{stage: {count, mean_ms, ...}}`` table (:meth:`mgslam.utils.StageTimer.summary`)."""
    return isinstance(value, dict) and bool(value) and all(
        isinstance(v, dict) and "mean_ms" in v for v in value.values()
    )


def _rows(section: dict, prefix: tuple[str, ...]) -> list[list[str]]:
    rows = []
    for key, value in section.items():
        if isinstance(value, dict):
            if len(prefix) + 1 < MAX_DEPTH and not is_timing_table(value):
                rows += _rows(value, (*prefix, key))
            continue
        if not isinstance(value, bool | int | float | str):
            continue  # lists (planes, memory samples) and nulls
        label, unit = label_and_unit(key)
        rows.append([": ".join([*(p.replace("_", " ") for p in prefix), label]), format_value(value), unit])
    return rows


def stage_tables(metrics: dict) -> list[tuple[str, list[list[str]]]]:
    """``[(title, rows)]``, one per section of ``metrics`` with figures; each row is
    ``[figure, value, unit]``."""
    order = [k for k in STAGE_TITLES if k in metrics]
    order += sorted(k for k in metrics if k not in STAGE_TITLES and k not in SKIPPED_SECTIONS)
    tables = []
    for key in order:
        section = metrics[key]
        rows = _rows(section, ()) if isinstance(section, dict) else []
        if rows:
            tables.append((STAGE_TITLES.get(key, key.replace("_", " ").capitalize()), rows))
    return tables
