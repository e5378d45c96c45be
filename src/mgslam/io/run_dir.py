"""The output folder of one run (DESIGN.md "Outputs of a run"); every file is written atomically."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from mgslam.io.line_landmarks import LineLandmarks, write_line_landmarks
from mgslam.io.trajectory import format_tum_trajectory
from mgslam.utils.atomic import atomic_write_text

logger = logging.getLogger(__name__)


class RunDirectory:
    """Paths and writers of ``runs/<name>/``.

    Files: ``config.yaml``, ``trajectory.txt`` (TUM, every frame), ``tracking_states.txt``,
    ``keyframes.txt`` (TUM, every mapped frame), ``map.ply``, ``lines.txt`` (the tracker's 3D line
    landmarks), ``structure.json`` and ``map_completed.ply`` (structure completion), ``metrics.json``,
    ``log.txt``, ``checkpoint/``.
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.checkpoint_dir.mkdir(exist_ok=True)

    config = property(lambda self: self.root / "config.yaml")
    trajectory = property(lambda self: self.root / "trajectory.txt")
    tracking_states = property(lambda self: self.root / "tracking_states.txt")
    keyframes = property(lambda self: self.root / "keyframes.txt")
    map_ply = property(lambda self: self.root / "map.ply")
    lines = property(lambda self: self.root / "lines.txt")
    structure_json = property(lambda self: self.root / "structure.json")
    map_completed_ply = property(lambda self: self.root / "map_completed.ply")
    metrics = property(lambda self: self.root / "metrics.json")
    report = property(lambda self: self.root / "report.html")
    log = property(lambda self: self.root / "log.txt")
    checkpoint_dir = property(lambda self: self.root / "checkpoint")

    def write_trajectory(
        self, timestamps_s: np.ndarray, world_from_cam: np.ndarray, states: list[str]
    ) -> None:
        """Every frame's pose (TUM) and, beside it, one tracking state per frame."""
        atomic_write_text(
            self.trajectory,
            format_tum_trajectory(timestamps_s, world_from_cam, header="mgslam estimate, camera-to-world"),
        )
        lines = ["# timestamp state"] + [f"{t:.6f} {s}" for t, s in zip(timestamps_s, states, strict=True)]
        atomic_write_text(self.tracking_states, "\n".join(lines) + "\n")

    def write_keyframes(self, timestamps_s: np.ndarray, world_from_cam: np.ndarray) -> None:
        atomic_write_text(
            self.keyframes,
            format_tum_trajectory(timestamps_s, world_from_cam, header="mgslam keyframes, camera-to-world"),
        )

    def write_line_landmarks(self, lines: LineLandmarks) -> None:
        """The tracker's 3D line landmarks (world frame), for structure completion."""
        write_line_landmarks(self.lines, lines)

    def write_metrics(self, metrics: dict) -> None:
        """Merges ``metrics`` into metrics.json (keys already there and not given are kept)."""
        current = self.read_metrics()
        current.update(metrics)
        atomic_write_text(
            self.metrics, json.dumps(current, indent=2, sort_keys=True, default=_jsonable) + "\n"
        )

    def read_metrics(self) -> dict:
        if not self.metrics.is_file():
            return {}
        try:
            return json.loads(self.metrics.read_text(encoding="utf-8"))
        except json.JSONDecodeError:
            logger.warning("%s is not valid JSON; starting it afresh", self.metrics)
            return {}


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value)}")
