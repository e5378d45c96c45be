"""Helpers for formats that number their frame files instead of listing them (Replica, ScanNet)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from mgslam.errors import DatasetError
from mgslam.io.input_file import read_text_file

#: Frame rate assumed for formats without timestamps (frame N at N / rate seconds).
NOMINAL_RATE_HZ = 30.0


def numbered_files(folder: Path, pattern: str) -> dict[int, Path]:
    """``{number: path}`` of the files in ``folder`` whose name matches ``pattern`` (one int group)."""
    regex = re.compile(pattern)
    found = {}
    for entry in folder.iterdir():
        match = regex.fullmatch(entry.name)
        if match:
            found[int(match.group(1))] = entry
    return found


def paired_numbers(
    first: dict[int, Path], second: dict[int, Path], first_what: str, folder: Path
) -> list[int]:
    """Sorted numbers present in both maps; a :class:`DatasetError` when ``second`` lacks some."""
    if not first:
        raise DatasetError(f"{folder}: no {first_what} found")
    missing = sorted(set(first) - set(second))
    if missing:
        shown = ", ".join(str(first[n].name) for n in missing[:3])
        raise DatasetError(
            f"{folder}: {len(missing)} of {len(first)} {first_what} have no depth image ({shown})"
        )
    return sorted(first)


def read_matrix_rows(path: Path) -> np.ndarray:
    """``traj.txt``-style file: K lines of 16 numbers → K×4×4 float64 (NaN/inf rejected)."""
    rows = []
    for line_no, line in enumerate(read_text_file(path, "trajectory file").splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            values = [float(v) for v in line.split()]
        except ValueError as exc:
            raise DatasetError(f"{path}:{line_no}: not a number ({exc})") from exc
        if len(values) != 16:
            raise DatasetError(f"{path}:{line_no}: expected 16 numbers (a row-major 4x4), got {len(values)}")
        if not all(math.isfinite(v) for v in values):
            raise DatasetError(f"{path}:{line_no}: contains NaN or infinite values")
        rows.append(values)
    if not rows:
        raise DatasetError(f"{path}: has no poses")
    return np.asarray(rows, dtype=np.float64).reshape(-1, 4, 4)
