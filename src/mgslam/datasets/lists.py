"""TUM-style list files: one ``timestamp value [value ...]`` record per line, ``#`` comments."""

from __future__ import annotations

import math
from pathlib import Path

from mgslam.errors import DatasetError


def read_timestamped_list(path: Path, min_columns: int = 2) -> list[tuple[float, list[str]]]:
    """Reads ``rgb.txt`` / ``depth.txt`` / ``associations.txt`` style files.

    Args:
        path: the list file.
        min_columns: the fewest whitespace-separated columns a record must have (timestamp included).

    Returns:
        ``[(timestamp_s, [column, ...]), ...]`` in file order; the columns after the timestamp.

    Raises:
        DatasetError: the file is missing, lists nothing, or a line is short or has a bad timestamp.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: list file not found")
    records = []
    for line_no, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        parts = text.split()
        if len(parts) < min_columns:
            raise DatasetError(
                f"{path}:{line_no}: expected at least {min_columns} columns 'timestamp path ...', "
                f"got {len(parts)}"
            )
        try:
            stamp = float(parts[0])
        except ValueError as exc:
            raise DatasetError(f"{path}:{line_no}: timestamp {parts[0]!r} is not a number") from exc
        if not math.isfinite(stamp):
            raise DatasetError(f"{path}:{line_no}: timestamp is NaN or infinite")
        records.append((stamp, parts[1:]))
    if not records:
        raise DatasetError(f"{path}: lists no frames (the file is empty or only has comments)")
    return records
