"""``lines.txt``: the tracker's 3D line landmarks of one run (world frame, metres).

One line per landmark: ``px py pz qx qy qz n_obs`` — the two endpoints P and Q in the run's world
frame and the number of keyframes that observed the segment. Lines starting with ``#`` are
comments. Structure completion (``mgslam complete RUN_DIR``) reads it, so a run folder alone is
enough to calibrate the Manhattan frame later.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mgslam.errors import DatasetError
from mgslam.utils.atomic import atomic_write_text

HEADER = "# mgslam 3D line landmarks, world frame, metres: px py pz qx qy qz n_obs"


@dataclass(frozen=True)
class LineLandmarks:
    """N 3D segments.

    Attributes:
        endpoints_in_world: N×2×3 float64 endpoints P, Q (world frame, metres).
        n_obs: N int64 number of observing keyframes.
    """

    endpoints_in_world: np.ndarray
    n_obs: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.endpoints_in_world)
        if self.endpoints_in_world.shape != (n, 2, 3) or self.n_obs.shape != (n,):
            raise ValueError(
                f"LineLandmarks needs N×2×3 endpoints and N counts, got {self.endpoints_in_world.shape} "
                f"and {self.n_obs.shape}"
            )

    def __len__(self) -> int:
        return len(self.n_obs)

    @property
    def lengths_m(self) -> np.ndarray:
        """N segment lengths, metres."""
        return np.linalg.norm(self.endpoints_in_world[:, 1] - self.endpoints_in_world[:, 0], axis=1)

    @classmethod
    def from_rows(cls, geometry: np.ndarray, n_obs: np.ndarray) -> LineLandmarks:
        """From the tracker's N×6 ``(P, Q)`` rows and N observation counts."""
        geometry = np.asarray(geometry, dtype=np.float64).reshape(-1, 6)
        return cls(geometry.reshape(-1, 2, 3).copy(), np.asarray(n_obs, dtype=np.int64).reshape(-1).copy())


def write_line_landmarks(path: str | Path, lines: LineLandmarks) -> None:
    """Writes ``lines`` to ``path`` (text, atomically)."""
    rows = [
        " ".join(f"{v:.6f}" for v in seg.reshape(6)) + f" {int(n)}"
        for seg, n in zip(lines.endpoints_in_world, lines.n_obs, strict=True)
    ]
    atomic_write_text(path, "\n".join([HEADER, *rows]) + "\n")


def read_line_landmarks(path: str | Path) -> LineLandmarks:
    """Reads ``lines.txt``; raises DatasetError naming the file and the problem."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(
            f"{path}: no line landmarks file (runs before structure completion lack it; "
            "run 'mgslam run' again)"
        )
    rows = []
    for number, text in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        text = text.strip()
        if not text or text.startswith("#"):
            continue
        words = text.split()
        try:
            values = [float(w) for w in words]
        except ValueError:
            values = []
        if len(values) != 7 or not np.all(np.isfinite(values)) or values[6] < 0:
            raise DatasetError(f"{path}:{number}: expected 6 finite coordinates and a count, got {text!r}")
        rows.append(values)
    table = np.asarray(rows, dtype=np.float64).reshape(-1, 7)
    return LineLandmarks.from_rows(table[:, :6], table[:, 6].astype(np.int64))
