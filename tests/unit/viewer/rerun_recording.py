"""Reads an .rrd back through rerun's own chunk reader (tests of ``mgslam run --rerun``)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np


def read_recording(path: Path) -> dict[str, list[dict]]:
    """Entity path (without the leading ``/``) → its rows in frame order, each a dict of column name
    → value (``frame``: the frame index; ``sensor_time``: nanoseconds; ``Transform3D:translation``,
    ...); static rows have no ``frame``."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    rows: dict[str, list[dict]] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        table = chunk.to_record_batch()
        batch = {}
        for name, column in zip(table.schema.names, table.columns, strict=True):
            temporal = pa.types.is_temporal(column.type)  # timelines: integer nanoseconds
            batch[name] = (column.cast(pa.int64()) if temporal else column).to_pylist()
        names = [n for n in batch if not n.startswith("rerun.controls")]
        for i in range(chunk.num_rows):
            rows[chunk.entity_path.lstrip("/")].append({n: batch[n][i] for n in names})
    return {entity: sorted(r, key=lambda row: row.get("frame", -1)) for entity, r in rows.items()}


def frames_of(rows: list[dict]) -> list[int]:
    """The frame indices of an entity's rows."""
    return [row["frame"] for row in rows]


def array(row: dict, column: str) -> np.ndarray:
    """One component of a row as a float64 array (a batch of one value is unwrapped)."""
    value = np.asarray(row[column], dtype=np.float64)
    return value[0] if value.ndim > 1 and len(value) == 1 else value
