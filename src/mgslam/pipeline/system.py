"""SlamSystem: tracking in the caller's thread, Gaussian mapping in a worker thread, outputs, resume.

Resume works by determinism: in ``offline`` mode tracking is re-run from the first frame (it is
fast) and regenerates the same keyframe messages, while the mapper's state is restored from the
last checkpoint and the messages it already contains are skipped.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass

import numpy as np
import torch

from mgslam.config import dump_yaml
from mgslam.config.slam import SlamConfig
from mgslam.datasets.base import Sequence
from mgslam.errors import DatasetError, MgslamError
from mgslam.io.run_dir import RunDirectory
from mgslam.mapping import Mapper
from mgslam.pipeline.checkpoint import Checkpoint
from mgslam.pipeline.mapping_frames import MappingFrames
from mgslam.pipeline.mapping_worker import MappingWorker
from mgslam.pipeline.messages import NewKeyframe, PosesUpdated
from mgslam.pipeline.progress import RunProgress
from mgslam.pipeline.structure_stage import complete_run_or_warn
from mgslam.tracking import STATE_LOST, Tracker, TrackResult
from mgslam.tracking.line_export import line_landmarks
from mgslam.types import Frame
from mgslam.utils.atomic import atomic_write_text
from mgslam.utils.memory import peak_resident_bytes, resident_bytes

logger = logging.getLogger(__name__)

STATE_SKIPPED = "skipped"
#: The run's memory is sampled every this many frames (metrics.json ``memory``).
MEMORY_EVERY_FRAMES = 50


@dataclass
class RunSummary:
    """What a run did; also written to metrics.json."""

    n_frames: int
    n_keyframes: int
    n_mapping_frames: int  # frames mapped beside the keyframes (new surface, see MappingFrames)
    n_lost: int
    n_skipped: int
    n_gaussians: int
    wall_s: float
    tracking_fps: float
    resumed_messages: int

    def line(self) -> str:
        """One human-readable line: frames, keyframes, mapped frames, losses, map size, speed."""
        return (
            f"{self.n_frames} frames, {self.n_keyframes} keyframes "
            f"(+{self.n_mapping_frames} mapping frames), {self.n_lost} lost, {self.n_skipped} skipped, "
            f"{self.n_gaussians} Gaussians; "
            f"tracking {self.tracking_fps:.1f} FPS; {self.wall_s:.0f} s"
        )


class SlamSystem:
    """Runs one sequence through tracking and mapping and writes the run folder.

    Args:
        sequence: the input frames (undistorted; see :func:`mgslam.datasets.open_sequence`).
        config: the resolved configuration (saved as ``config.yaml``).
        run_dir: the output folder.
    """

    def __init__(self, sequence: Sequence, config: SlamConfig, run_dir: RunDirectory) -> None:
        self.sequence = sequence
        self.config = config
        self.run_dir = run_dir
        self.checkpoint = Checkpoint(run_dir.checkpoint_dir)
        self.frame_indices = self._frame_indices()
        tracking_config = dataclasses.replace(config.tracking, offline=config.mode == "offline")
        self.tracker = Tracker(sequence.camera, tracking_config)
        self.mapper = (
            Mapper(sequence.camera, config.mapping, seed=config.seed) if config.mapping_enabled else None
        )
        self.mapping_frames = (
            MappingFrames(sequence.camera, config.map_min_seen_fraction) if self.mapper is not None else None
        )
        self._skipped: list[tuple[int, float]] = []
        self._tracking_s = 0.0
        self._memory: list[dict] = []

    def _frame_indices(self) -> list[int]:
        indices = list(range(0, len(self.sequence), self.config.frame_stride))
        return indices[: self.config.max_frames] if self.config.max_frames else indices

    # ------------------------------------------------------------------------------------ run
    def run(self, *, resume: bool = False, show_progress: bool = True) -> RunSummary:
        """Tracks every frame, maps every keyframe, refines, and writes the outputs.

        Raises:
            KeyboardInterrupt: after writing consistent partial outputs and a checkpoint.
        """
        torch.manual_seed(self.config.seed)
        np.random.seed(self.config.seed)
        skip = self._restore(resume)
        atomic_write_text(self.run_dir.config, dump_yaml(self.config))
        worker = self._start_worker(skip)
        progress = RunProgress(len(self.frame_indices), enabled=show_progress)
        start = time.perf_counter()
        try:
            for index in self.frame_indices:
                self._step(index, worker, progress)
            self.tracker.wait_for_mapping()
            self._send_pose_updates(worker)
            if worker is not None:
                progress.note("finishing mapping")
                worker.finish()
                progress.note("final refinement")
                refine_stats = self.mapper.refine()
            else:
                refine_stats = {}
        except KeyboardInterrupt:
            logger.warning("interrupted: writing partial outputs and a checkpoint")
            if worker is not None:
                worker.abort()
            self._write_outputs(worker, {}, time.perf_counter() - start, skip, final=False)
            raise
        finally:
            progress.close()
            self.tracker.close()
        summary = self._write_outputs(worker, refine_stats, time.perf_counter() - start, skip, final=True)
        if self.mapper is not None:
            complete_run_or_warn(self.run_dir, self.config.structure)
        return summary

    def _restore(self, resume: bool) -> int:
        if not resume:
            self.checkpoint.clear()
            return 0
        if self.config.mode != "offline":
            raise MgslamError("--resume needs mode offline (realtime runs are not deterministic)")
        state = self.checkpoint.load(self.config)
        if state is None:
            logger.warning("no checkpoint in %s: starting from the first frame", self.checkpoint.root)
            return 0
        if self.mapper is not None and state.mapper_state is not None:
            self.mapper.load_state_dict(state.mapper_state)
        logger.info("resuming: %d mapping messages restored from the checkpoint", state.n_messages)
        return state.n_messages

    def _start_worker(self, skip: int) -> MappingWorker | None:
        if self.mapper is None:
            return None

        def on_keyframe_mapped(n_done: int, stats: dict) -> None:
            if len(worker.keyframe_stats) % self.config.checkpoint_every_keyframes == 0:
                self.checkpoint.save(n_done, self.mapper.state_dict(), self.config)

        worker = MappingWorker(
            self.mapper,
            realtime=self.config.mode == "realtime",
            skip_messages=skip,
            on_keyframe_mapped=on_keyframe_mapped,
        )
        return worker

    def _step(self, index: int, worker: MappingWorker | None, progress: RunProgress) -> None:
        try:
            frame = self.sequence[index]
        except DatasetError as exc:
            logger.warning("frame %d skipped: %s", index, exc)
            self._skipped.append((index, float(self.sequence.timestamps[index])))
            progress.advance(state=STATE_SKIPPED)
            return
        start = time.perf_counter()
        result = self.tracker.track(frame)
        self._tracking_s += time.perf_counter() - start
        if worker is not None:
            self._send_frame_to_map(frame, result, worker)
            self._send_pose_updates(worker)
        if len(self._memory) * MEMORY_EVERY_FRAMES <= index // self.config.frame_stride:
            self._sample_memory(index)
        progress.advance(
            state=result.state,
            keyframes=len(self.tracker.keyframes()),
            gaussians=len(self.mapper.gaussian_map) if self.mapper is not None else 0,
            track_ms=sum(result.timings_ms.values()),
            map_backlog=worker.backlog if worker is not None else 0,
        )

    def _sample_memory(self, frame_index: int) -> None:
        """Records the process's resident memory beside what the map and its keyframes hold (MB)."""
        sample = {"frame_index": frame_index, "rss_mb": resident_bytes() / 2**20}
        if self.mapper is not None:
            sample["map_mb"] = self.mapper.map_nbytes() / 2**20
            sample["keyframe_images_mb"] = self.mapper.keyframe_nbytes() / 2**20
        self._memory.append(sample)

    def _send_frame_to_map(self, frame: Frame, result: TrackResult, worker: MappingWorker) -> None:
        """A keyframe goes to the mapper, and so does a tracked frame that shows new surface."""
        pose = result.world_from_cam.copy()
        if result.is_keyframe:
            self.mapping_frames.add_keyframe(result.keyframe_id, frame.depth, pose)
            worker.send(NewKeyframe(result.keyframe_id, frame, pose, result.line_segments_px))
        elif result.state != STATE_LOST:
            extra = self.mapping_frames.propose(frame.timestamp, frame.depth, pose)
            if extra is not None:
                worker.send(NewKeyframe(extra.id, frame, pose, result.line_segments_px))

    def _send_pose_updates(self, worker: MappingWorker | None) -> None:
        updates = self.tracker.pop_pose_updates()
        if worker is not None and updates:
            updates |= self.mapping_frames.update_keyframes(updates)
            worker.send(PosesUpdated(updates))

    # -------------------------------------------------------------------------------- outputs
    def _trajectory(self) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Every processed frame, skipped ones holding the previous pose (identity before the first)."""
        stamps, poses, states = self.tracker.trajectory()
        if not self._skipped:
            return stamps, poses, states
        rows = [(t, p, s) for t, p, s in zip(stamps, poses, states, strict=True)]
        rows += [(t, None, STATE_SKIPPED) for _, t in self._skipped]
        rows.sort(key=lambda r: r[0])
        out_poses, last = [], np.eye(4)
        for _, pose, _ in rows:
            last = last if pose is None else pose
            out_poses.append(last)
        return np.array([r[0] for r in rows]), np.stack(out_poses), [r[2] for r in rows]

    def _write_outputs(
        self, worker: MappingWorker | None, refine_stats: dict, wall_s: float, skip: int, *, final: bool
    ) -> RunSummary:
        stamps, poses, states = self._trajectory()
        self.run_dir.write_trajectory(stamps, poses, states)
        self.run_dir.write_line_landmarks(line_landmarks(self.tracker.map))
        keyframes = self.tracker.keyframes()
        mapped = [(kf.timestamp, kf.world_from_cam) for kf in keyframes]
        if self.mapping_frames is not None:
            mapped += [(f.timestamp, f.world_from_cam) for f in self.mapping_frames.frames]
        mapped.sort(key=lambda item: item[0])
        if mapped:
            self.run_dir.write_keyframes(
                np.array([t for t, _ in mapped]), np.stack([pose for _, pose in mapped])
            )
        n_gaussians = 0
        if self.mapper is not None:
            self.mapper.save_ply(self.run_dir.map_ply)
            n_gaussians = len(self.mapper.gaussian_map)
            if worker is not None:
                self.checkpoint.save(worker.n_done, self.mapper.state_dict(), self.config)
        timings = self.tracker.timing_summary()
        n_tracked = sum(1 for s in states if s != STATE_SKIPPED)
        summary = RunSummary(
            n_frames=len(states),
            n_keyframes=len(keyframes),
            n_mapping_frames=0 if self.mapping_frames is None else len(self.mapping_frames.frames),
            n_lost=sum(1 for s in states if s == STATE_LOST),
            n_skipped=len(self._skipped),
            n_gaussians=n_gaussians,
            wall_s=wall_s,
            tracking_fps=n_tracked / self._tracking_s if self._tracking_s > 0 else float("nan"),
            resumed_messages=skip,
        )
        metrics = {
            "run": dataclasses.asdict(summary) | {"complete": final, "dataset": str(self.sequence.path)},
            "timings_ms": {"tracking": timings},
            "memory": {
                "peak_rss_mb": peak_resident_bytes() / 2**20,
                "every_frames": MEMORY_EVERY_FRAMES,
                "samples": self._memory,
            },
        }
        if self.mapper is not None and worker is not None:
            kf_stats = worker.keyframe_stats
            metrics["mapping"] = {
                "n_gaussians": n_gaussians,
                "map_size_mb": self.mapper.map_nbytes() / 2**20,
                "keyframes_mapped": len(kf_stats),
                "ms_per_keyframe": _mean([s["wall_ms"] for s in kf_stats]),
                "ms_per_iter": _mean([s.get("ms_per_iter", float("nan")) for s in kf_stats]),
                "refine": refine_stats,
            }
        self.run_dir.write_metrics(metrics)
        return summary


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else float("nan")
