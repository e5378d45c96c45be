"""TUM-style list files: one ``timestamp value [value ...]`` record per line, ``#`` comments."""

from __future__ import annotations

import math
from pathlib import Path

from mgslam.errors import DatasetError
from mgslam.io.input_file import read_text_file


def parse_timestamp(text: str, path: Path, line_no: int, what: str = "timestamp") -> float:
    """``text`` as finite seconds, or a :class:`DatasetError` naming ``path:line_no``."""
    try:
        stamp = float(text)
    except ValueError:
        raise DatasetError(f"{path}:{line_no}: {what} {text[:40]!r} is not a number") from None
    if not math.isfinite(stamp):
        raise DatasetError(f"{path}:{line_no}: {what} is NaN or infinite")
    return stamp


def read_timestamped_list(
    path: Path, min_columns: int = 2, timestamp_columns: tuple[int, ...] = ()
) -> list[tuple[float, list[str]]]:
    """Reads ``rgb.txt`` / ``depth.txt`` / ``associations.txt`` style files.

    Args:
        path: the list file.
        min_columns: the fewest whitespace-separated columns a record must have (timestamp included).
        timestamp_columns: further columns (0-based, counting the first timestamp as 0) that must
            hold timestamps too, e.g. ``(2,)`` for ``associations.txt``'s second timestamp.

    Returns:
        ``[(timestamp_s, [column, ...]), ...]`` in file order; the columns after the timestamp.

    Raises:
        DatasetError: the file is missing or unreadable, lists nothing, or a line is short or has a
            bad timestamp (naming the line).
    """
    path = Path(path)
    records = []
    for line_no, line in enumerate(read_text_file(path, "list file").splitlines(), 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        parts = text.split()
        if len(parts) < min_columns:
            raise DatasetError(
                f"{path}:{line_no}: expected at least {min_columns} columns 'timestamp path ...', "
                f"got {len(parts)}"
            )
        stamp = parse_timestamp(parts[0], path, line_no)
        for column in timestamp_columns:
            parse_timestamp(parts[column], path, line_no, f"timestamp in column {column + 1}")
        records.append((stamp, parts[1:]))
    if not records:
        raise DatasetError(f"{path}: lists no frames (the file is empty or only has comments)")
    return records
