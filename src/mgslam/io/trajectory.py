"""TUM trajectories: ``timestamp tx ty tz qx qy qz qw`` per line, ``#`` comments, camera-to-world."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mgslam.errors import DatasetError
from mgslam.io.input_file import read_text_file
from mgslam.utils.atomic import atomic_write_text


def read_tum_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Reads a TUM trajectory.

    Returns:
        ``(timestamps_s, world_from_cam)``: N float64 seconds and N×4×4 float64 transforms.

    Raises:
        DatasetError: naming the file and line when the file is missing, empty, has a line that is
            not 8 numbers, a NaN/inf, or a zero quaternion.
    """
    path = Path(path)
    rows = []
    for line_no, line in enumerate(read_text_file(path, "trajectory file").splitlines(), 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        parts = text.replace(",", " ").split()
        if len(parts) != 8:
            raise DatasetError(
                f"{path}:{line_no}: expected 8 numbers 'timestamp tx ty tz qx qy qz qw', got {len(parts)}"
            )
        try:
            values = [float(p) for p in parts]
        except ValueError as exc:
            raise DatasetError(f"{path}:{line_no}: not a number ({exc})") from exc
        if not np.all(np.isfinite(values)):
            raise DatasetError(f"{path}:{line_no}: contains NaN or infinite values")
        quaternion = np.asarray(values[4:])
        largest = np.abs(quaternion).max()
        if largest == 0 or np.linalg.norm(quaternion / largest) * largest < 1e-6:
            raise DatasetError(f"{path}:{line_no}: quaternion is zero")
        values[4:] = quaternion / largest  # scaled so that normalising cannot overflow
        rows.append(values)
    if not rows:
        raise DatasetError(f"{path}: trajectory file has no poses")
    data = np.asarray(rows, dtype=np.float64)
    world_from_cam = np.tile(np.eye(4), (len(data), 1, 1))
    world_from_cam[:, :3, :3] = Rotation.from_quat(data[:, 4:8]).as_matrix()
    world_from_cam[:, :3, 3] = data[:, 1:4]
    return data[:, 0], world_from_cam


def format_tum_trajectory(
    timestamps_s: np.ndarray,
    world_from_cam: np.ndarray,
    header: str = "",
    notes: list[str | None] | None = None,
) -> str:
    """TUM text for N timestamps and N×4×4 transforms (quaternions xyzw, w >= 0).

    ``notes``: optional N per-row notes, each written as a ``# note`` comment line just before its
    row (TUM readers skip comment lines, so the file stays a plain TUM trajectory).
    """
    quats = Rotation.from_matrix(world_from_cam[:, :3, :3]).as_quat()
    quats[quats[:, 3] < 0] *= -1
    lines = [f"# {h}" for h in header.splitlines()] if header else []
    lines.append("# timestamp tx ty tz qx qy qz qw")
    notes = [None] * len(timestamps_s) if notes is None else notes
    for ts, T, q, note in zip(timestamps_s, world_from_cam, quats, notes, strict=True):
        t = T[:3, 3]
        if note:
            lines.append(f"# {note}")
        lines.append(f"{ts:.6f} {t[0]:.7f} {t[1]:.7f} {t[2]:.7f} {q[0]:.7f} {q[1]:.7f} {q[2]:.7f} {q[3]:.7f}")
    return "\n".join(lines) + "\n"


def write_tum_trajectory(
    path: str | Path, timestamps_s: np.ndarray, world_from_cam: np.ndarray, header: str = ""
) -> None:
    """Writes a TUM trajectory atomically."""
    atomic_write_text(path, format_tum_trajectory(timestamps_s, world_from_cam, header))
