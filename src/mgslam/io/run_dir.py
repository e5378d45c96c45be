"""The output folder of one run (DESIGN.md "Outputs of a run"); every file is written atomically.

Files: ``config.yaml``, ``trajectory.txt`` (TUM, every frame), ``tracking_states.txt``,
``keyframes.txt`` (TUM, every mapped frame), ``map.ply``, ``metrics.json``, ``report.html``,
``viewer.png`` (``mgslam view --screenshot``), ``log.txt``, ``checkpoint/checkpoint.npz``
(:mod:`mgslam.io.checkpoint_file`), ``checkpoint/tracking_map.npz`` (the sparse map that
``mgslam run --reuse-map`` loads) and, while a process
owns the folder, ``run.lock`` (:mod:`mgslam.io.run_lock`). A stage that writes a new file adds its
name to :data:`RUN_FILE_NAMES`, so that ``--overwrite`` removes it and the folder check knows it.

``metrics.json`` holds sections: the run's own (``run``, ``timings_ms``, ``memory``, ``mapping``,
``realtime``, ...) and ``evaluation``. The run's sections are also kept in the checkpoint's header,
so a corrupt metrics.json is rebuilt from them instead of losing them.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import stat
from pathlib import Path

import numpy as np

from mgslam.errors import MgslamError
from mgslam.io.checkpoint_file import CheckpointError, read_checkpoint
from mgslam.io.line_landmarks import LineLandmarks, write_line_landmarks
from mgslam.io.trajectory import format_tum_trajectory
from mgslam.utils.atomic import FILE_MODE, atomic_write_text

logger = logging.getLogger(__name__)

#: Every entry a run folder may hold; anything else makes ``--overwrite`` refuse the folder.
RUN_FILE_NAMES = (
    "config.yaml",
    "trajectory.txt",
    "tracking_states.txt",
    "keyframes.txt",
    "map.ply",
    "lines.txt",
    "structure.json",
    "map_completed.ply",
    "mesh.ply",
    "mesh_tsdf.ply",
    "metrics.json",
    "report.html",
    "viewer.png",
    "log.txt",
    "checkpoint",
    "run.lock",
)
#: The metrics.json section written by the evaluation (everything else is the run's own).
EVALUATION_SECTION = "evaluation"
#: Values of :meth:`RunDirectory.completeness`.
RUN_COMPLETE, RUN_PARTIAL, RUN_UNKNOWN = "complete", "partial", "unknown"


class RunFolderError(MgslamError):
    """A run folder cannot be used: in use, not empty, not writable, or not a folder."""


class RunDirectory:
    """Paths and writers of ``runs/<name>/`` (see the module docstring).

    Args:
        root: the folder; created with its ``checkpoint/`` unless ``create`` is false.
    """

    def __init__(self, root: str | Path, *, create: bool = True) -> None:
        self.root = Path(root)
        if create:
            if self.root.exists() and not self.root.is_dir():
                raise RunFolderError(f"{self.root}: exists and is not a folder; choose another --out")
            try:
                self.checkpoint_dir.mkdir(parents=True, exist_ok=True)
            except FileExistsError as exc:
                message = f"{self.root}: exists and is not a folder; choose another --out"
                raise RunFolderError(message) from exc
            except OSError as exc:
                raise RunFolderError(f"{self.root}: cannot create the run folder ({exc.strerror})") from exc

    config = property(lambda self: self.root / "config.yaml")
    trajectory = property(lambda self: self.root / "trajectory.txt")
    tracking_states = property(lambda self: self.root / "tracking_states.txt")
    keyframes = property(lambda self: self.root / "keyframes.txt")
    map_ply = property(lambda self: self.root / "map.ply")
    mesh_ply = property(lambda self: self.root / "mesh.ply")
    lines = property(lambda self: self.root / "lines.txt")
    structure_json = property(lambda self: self.root / "structure.json")
    map_completed_ply = property(lambda self: self.root / "map_completed.ply")
    metrics = property(lambda self: self.root / "metrics.json")
    report = property(lambda self: self.root / "report.html")
    viewer_png = property(lambda self: self.root / "viewer.png")
    log = property(lambda self: self.root / "log.txt")
    lock = property(lambda self: self.root / "run.lock")
    checkpoint_dir = property(lambda self: self.root / "checkpoint")
    checkpoint_file = property(lambda self: self.checkpoint_dir / "checkpoint.npz")
    #: The tracking map another run can reuse (:mod:`mgslam.tracking.map_file`).
    tracking_map = property(lambda self: self.checkpoint_dir / "tracking_map.npz")

    # ------------------------------------------------------------------------- folder state
    def entries(self) -> list[str]:
        """Names in the folder other than the lock, an empty ``checkpoint/`` and temporary files."""
        names = []
        for path in sorted(self.root.iterdir()) if self.root.is_dir() else []:
            if path.name == self.lock.name or _is_temporary(path.name):
                continue
            if path == self.checkpoint_dir and path.is_dir() and not any(
                not _is_temporary(p.name) for p in path.iterdir()
            ):
                continue
            names.append(path.name)
        return names

    def clear(self) -> None:
        """Removes every run file (``--overwrite``); refuses a folder that holds anything else.

        Raises:
            RunFolderError: the folder holds entries that are not a run's (they are named).
        """
        foreign = [name for name in self.entries() if name not in RUN_FILE_NAMES]
        if foreign:
            raise RunFolderError(
                f"{self.root}: holds files that are not a run's ({', '.join(foreign[:5])}); "
                "--overwrite removes only run folders, choose another --out"
            )
        self.remove_temporaries()
        for name in RUN_FILE_NAMES:
            path = self.root / name
            if name == self.lock.name:
                continue
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                with contextlib.suppress(FileNotFoundError):
                    path.unlink()
        self.checkpoint_dir.mkdir(exist_ok=True)

    def forget_results(self) -> None:
        """Deletes metrics.json, report.html and viewer.png (a new run's are not merged with, or
        shown beside, an older run's)."""
        for path in (self.metrics, self.report, self.viewer_png):
            with contextlib.suppress(FileNotFoundError):
                path.unlink()

    def remove_temporaries(self) -> None:
        """Deletes temporary files that a killed atomic write left behind."""
        for folder in (self.root, self.checkpoint_dir):
            for path in folder.glob(".*.tmp") if folder.is_dir() else []:
                with contextlib.suppress(FileNotFoundError):
                    path.unlink()

    def checkpoint_meta(self) -> dict | None:
        """The checkpoint's header ``meta`` (no array is read), or None without a readable one."""
        if not self.checkpoint_file.is_file():
            return None
        try:
            return read_checkpoint(self.checkpoint_file, meta_only=True).meta
        except CheckpointError as exc:
            logger.warning("%s", exc)
            return None

    def completeness(self) -> str:
        """:data:`RUN_COMPLETE` when the run wrote its final outputs, :data:`RUN_PARTIAL` when it was
        interrupted before, :data:`RUN_UNKNOWN` for a folder without checkpoint or run metrics."""
        meta = self.checkpoint_meta()
        if meta is not None and "complete" in meta:
            return RUN_COMPLETE if meta["complete"] else RUN_PARTIAL
        run = self.read_metrics().get("run")
        if isinstance(run, dict) and "complete" in run:
            return RUN_COMPLETE if run["complete"] else RUN_PARTIAL
        return RUN_UNKNOWN

    # ------------------------------------------------------------------------------ writers
    def open_log(self):
        """``log.txt`` opened for appending (UTF-8 text), never through a symbolic link.

        Raises:
            RunFolderError: log.txt is a symbolic link or not a regular file, or cannot be opened.
        """
        flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
        try:
            fd = os.open(self.log, flags, FILE_MODE)
        except OSError as exc:
            reason = "it is a symbolic link" if self.log.is_symlink() else exc.strerror
            raise RunFolderError(f"{self.log}: cannot open the run log ({reason}); remove it") from exc
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise RunFolderError(f"{self.log}: the run log is not a regular file; remove it")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "a", encoding="utf-8")

    def write_trajectory(
        self, timestamps_s: np.ndarray, world_from_cam: np.ndarray, states: list[str]
    ) -> None:
        """Every frame's pose (TUM) and, beside it, one tracking state per frame; the row of a lost
        frame (whose pose is the motion-model estimate) follows a ``# lost`` comment line."""
        notes = ["lost: tracking failed, motion-model estimate" if s == "lost" else None for s in states]
        atomic_write_text(
            self.trajectory,
            format_tum_trajectory(
                timestamps_s, world_from_cam, header="mgslam estimate, camera-to-world", notes=notes
            ),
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

    def write_run_metrics(self, metrics: dict) -> None:
        """The run's own sections: replaces those given, drops the evaluation (and report.html),
        which scored older outputs, and keeps the others (sections of the same run's other stages)."""
        current = self.read_metrics()
        current.pop(EVALUATION_SECTION, None)
        with contextlib.suppress(FileNotFoundError):
            self.report.unlink()
        self._write_metrics(current | metrics)

    def write_evaluation(self, evaluation: dict) -> None:
        """Replaces the ``evaluation`` section; the run's own sections are kept (rebuilt from the
        checkpoint when metrics.json is corrupt)."""
        self._write_metrics(self.read_metrics() | {EVALUATION_SECTION: evaluation})

    def _write_metrics(self, metrics: dict) -> None:
        atomic_write_text(
            self.metrics, json.dumps(metrics, indent=2, sort_keys=True, default=_jsonable) + "\n"
        )

    def read_metrics(self) -> dict:
        """metrics.json; when it is missing or corrupt, the run's sections kept in the checkpoint
        (without an evaluation), or ``{}``."""
        if self.metrics.is_file():
            try:
                metrics = json.loads(self.metrics.read_text(encoding="utf-8"))
                if isinstance(metrics, dict):
                    return metrics
            except (UnicodeDecodeError, json.JSONDecodeError):
                pass
            logger.warning("%s is corrupt: rebuilding it from the run's checkpoint", self.metrics)
        meta = self.checkpoint_meta() or {}
        return dict(meta.get("run_metrics") or {})


def _is_temporary(name: str) -> bool:
    return name.startswith(".") and name.endswith(".tmp")


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value)}")
