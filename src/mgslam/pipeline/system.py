"""SlamSystem: tracking in the caller's thread, Gaussian mapping in a worker thread, outputs, resume.

A run is the ordered stages of :mod:`mgslam.pipeline.stages` (:meth:`SlamSystem.stages`), each
marked done in the one-file checkpoint (:mod:`mgslam.pipeline.checkpoint`). Resume works by
determinism: in ``offline`` mode tracking is re-run from the first frame (it is fast) and
regenerates the same keyframe messages, while the mapper's state is restored from the checkpoint
and the messages it already contains are skipped; finished stages are not run again.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from mgslam.config import dump_yaml
from mgslam.config.slam import SlamConfig
from mgslam.datasets.base import Sequence
from mgslam.errors import DatasetError, MgslamError
from mgslam.io.run_dir import RunDirectory
from mgslam.mapping import Mapper
from mgslam.pipeline.checkpoint import Checkpoint, CheckpointState
from mgslam.pipeline.events import FrameTracked, MapUpdated, RunObserver
from mgslam.pipeline.mapping_frames import MappingFrames
from mgslam.pipeline.mapping_worker import MappingWorker
from mgslam.pipeline.mesh_stage import run_mesh_stage
from mgslam.pipeline.messages import NewKeyframe, PosesUpdated
from mgslam.pipeline.progress import RunProgress
from mgslam.pipeline.realtime_stats import RealtimeStats
from mgslam.pipeline.stages import Stage, stages_to_run
from mgslam.pipeline.structure_stage import complete_run_or_warn
from mgslam.tracking import STATE_LOST, Tracker, TrackResult
from mgslam.tracking.line_export import line_landmarks
from mgslam.tracking.map_file import SavedMap, save_tracking_map
from mgslam.types import Frame
from mgslam.utils.atomic import atomic_write_text
from mgslam.utils.memory import peak_resident_bytes, resident_bytes

logger = logging.getLogger(__name__)

STATE_SKIPPED = "skipped"
#: A run that lost more than this fraction of its frames says so (summary line, metrics.json).
LOST_WARNING_FRACTION = 0.1
#: The run's memory is sampled every this many frames (metrics.json ``memory``).
MEMORY_EVERY_FRAMES = 50


@dataclass
class RunSummary:
    """What a run did; also written to metrics.json (``run``; the real-time figures: ``realtime``)."""

    n_frames: int
    n_keyframes: int
    n_mapping_frames: int  # frames mapped beside the keyframes (new surface, see MappingFrames)
    n_lost: int
    n_skipped: int
    n_gaussians: int
    wall_s: float
    tracking_fps: float
    resumed_messages: int
    mode: str = "offline"
    realtime_line: str = ""
    lost_fraction: float = 0.0
    #: Empty, or a warning that tracking lost too much of the sequence for the run to be trusted.
    warning: str = ""

    def line(self) -> str:
        """One human-readable line: frames, keyframes, mapped frames, losses, map size, speed (in
        realtime mode, whether tracking kept up with the sensor; a warning when tracking lost much)."""
        text = (
            f"{self.n_frames} frames, {self.n_keyframes} keyframes "
            f"(+{self.n_mapping_frames} mapping frames), {self.n_lost} lost, {self.n_skipped} skipped, "
            f"{self.n_gaussians} Gaussians; "
            f"tracking {self.tracking_fps:.1f} FPS; {self.wall_s:.0f} s"
        )
        if self.mode == "realtime" and self.realtime_line:
            text = f"{text}; {self.realtime_line}"
        return f"{text}; WARNING: {self.warning}" if self.warning else text


class SlamSystem:
    """Runs one sequence through tracking and mapping and writes the run folder.

    Args:
        sequence: the input frames (undistorted; see :func:`mgslam.datasets.open_sequence`).
        config: the resolved configuration (saved as ``config.yaml``).
        run_dir: the output folder.
        observers: told of every tracked frame and mapped keyframe (:mod:`mgslam.pipeline.events`).
        reuse: a saved run's tracking map to localise in and extend (``mgslam run --reuse-map``).
        localize_only: track against ``reuse`` without adding keyframes (``--localize-only``).

    The tracking map is saved to ``checkpoint/tracking_map.npz`` once every frame is tracked.
    """

    def __init__(
        self,
        sequence: Sequence,
        config: SlamConfig,
        run_dir: RunDirectory,
        observers: tuple[RunObserver, ...] = (),
        *,
        reuse: SavedMap | None = None,
        localize_only: bool = False,
    ) -> None:
        self.sequence = sequence
        self.observers = tuple(observers)
        self.config = config
        self.run_dir = run_dir
        self.checkpoint = Checkpoint(run_dir.checkpoint_dir, config)
        self.frame_indices = self._frame_indices()
        tracking_config = dataclasses.replace(config.tracking, offline=config.mode == "offline")
        self.tracker = Tracker(sequence.camera, tracking_config, config.loop, localize_only=localize_only)
        if reuse is not None:
            self.tracker.reuse_map(reuse)
        self.mapper = (
            Mapper(sequence.camera, config.mapping, seed=config.seed) if config.mapping_enabled else None
        )
        self.mapping_frames = (
            MappingFrames(sequence.camera, config.map_min_seen_fraction) if self.mapper is not None else None
        )
        self._skipped: list[tuple[int, float]] = []
        self._tracking_s = 0.0
        self._memory: list[dict] = []
        self._state = CheckpointState()
        self._restored_messages = 0
        self._worker: MappingWorker | None = None
        self._stage = ""
        self._start = 0.0
        self._summary: RunSummary | None = None
        self._realtime = RealtimeStats([self.sequence.timestamps[i] for i in self.frame_indices])
        #: Names of the stages the last :meth:`run` ran (empty: the run was already complete).
        self.stages_run: list[str] = []

    def _frame_indices(self) -> list[int]:
        indices = list(range(0, len(self.sequence), self.config.frame_stride))
        return indices[: self.config.max_frames] if self.config.max_frames else indices

    # ------------------------------------------------------------------------------------ run
    def stages(self, evaluate: Callable[[], None] | None = None) -> list[Stage]:
        """The run's stages in order (:mod:`mgslam.pipeline.stages`); ``evaluate`` adds the last."""
        stages = [
            Stage("mapping", self._track_and_map, replayed=True),
            Stage("refinement", self._refine),
            Stage("outputs", self._final_outputs, needs_replay=True),
            Stage("structure", self._structure),
            Stage("mesh", self._mesh),
        ]
        if evaluate is not None:
            stages.append(Stage("evaluation", evaluate))
        return stages

    def run(
        self,
        *,
        resume: bool = False,
        show_progress: bool = True,
        evaluate: Callable[[], None] | None = None,
    ) -> RunSummary:
        """Runs the stages that are not done: tracks every frame, maps every keyframe, refines,
        writes the outputs, then calls ``evaluate`` (the evaluation stage) when given.

        With ``resume``, continues from the checkpoint; a run whose stages are all done is left
        untouched (:attr:`stages_run` is empty) and its summary read back.

        Raises:
            KeyboardInterrupt: after writing consistent partial outputs and a checkpoint.
        """
        torch.manual_seed(self.config.seed)
        np.random.seed(self.config.seed)
        self._restore(resume)
        self._show_progress = show_progress
        todo = stages_to_run(self.stages(evaluate), self._state.stages_done)
        self.stages_run = [stage.name for stage in todo]
        if not todo:
            logger.info("%s: every stage is done; nothing to resume", self.run_dir.root)
            return self._saved_summary()
        if self._state.n_messages and self.mapper is not None and "mapping" in self.stages_run:
            self._restore_mapper()
        atomic_write_text(self.run_dir.config, dump_yaml(self.config))
        self._start = time.perf_counter()
        try:
            for stage in todo:
                self._stage = stage.name
                stage.run()
                self._mark_done(stage.name)
        except KeyboardInterrupt:
            logger.warning("interrupted during %s: writing partial outputs and a checkpoint", self._stage)
            self._on_interrupt()
            raise
        finally:
            for observer in self.observers:
                observer.run_finished()
        return self._summary if self._summary is not None else self._saved_summary()

    def _restore(self, resume: bool) -> None:
        """The checkpoint's stages and message count (the mapper state is read when needed)."""
        if not resume:  # a new run: nothing of an older one in this folder is kept
            self.checkpoint.clear()
            self.run_dir.forget_results()
            return
        if self.config.mode != "offline":
            raise MgslamError("--resume needs mode offline (realtime runs are not deterministic)")
        state = self.checkpoint.load(with_mapper=False)
        if state is None:
            logger.warning("no checkpoint in %s: starting from the first frame", self.checkpoint.root)
            return
        logger.info(
            "resuming: %d mapping messages in the checkpoint, stages done: %s",
            state.n_messages, ", ".join(state.stages_done) or "none",
        )
        self._state = state
        self._restored_messages = state.n_messages

    def _restore_mapper(self) -> None:
        state = self.checkpoint.load()
        if state.mapper_state is not None:
            self.mapper.load_state_dict(state.mapper_state)

    def _mark_done(self, name: str) -> None:
        """Adds ``name`` to the checkpoint's stages, with the mapper state where it changed."""
        if name in self._state.stages_done:
            return  # a replayed stage
        self._state.stages_done.append(name)
        if name in ("mapping", "refinement") and self.mapper is not None:
            if name == "mapping":
                self._state.n_messages = self._worker.n_done
            self._state.mapper_state = self.mapper.state_dict()
            self.checkpoint.save(self._state)
            self._state.mapper_state = None  # the file holds it; do not keep a second copy
        else:
            self.checkpoint.save_meta(self._state)

    def _saved_summary(self) -> RunSummary:
        run = (self._state.run_metrics or {}).get("run", {})
        names = {f.name for f in dataclasses.fields(RunSummary)}
        return RunSummary(**{k: v for k, v in run.items() if k in names})

    # --------------------------------------------------------------------------------- stages
    def _track_and_map(self) -> None:
        """Stage ``mapping``: every frame tracked, every mapping message processed."""
        self._worker = self._start_worker(self._restored_messages)
        progress = RunProgress(len(self.frame_indices), enabled=self._show_progress)
        try:
            for index in self.frame_indices:
                self._realtime.frame_started()
                self._step(index, self._worker, progress)
                self._realtime.frame_done(self._worker.backlog if self._worker is not None else 0)
            self.tracker.wait_for_mapping()
            save_tracking_map(self.run_dir.tracking_map, self.tracker.map, self.sequence.camera)
            self._send_pose_updates(self._worker)
            if self._worker is not None:
                self._send_closing_frames(self._worker)
                progress.note("finishing mapping")
                self._worker.finish()
        finally:
            progress.close()
            self.tracker.close()

    def _refine(self) -> None:
        """Stage ``refinement``: the mapper's final refinement (nothing without a map)."""
        if self.mapper is not None:
            logger.info("final refinement")
            self._state.refine_stats = self.mapper.refine()
            self._notify_map(len(self._worker.keyframe_stats) if self._worker is not None else 0, final=True)

    def _final_outputs(self) -> None:
        """Stage ``outputs``: the trajectory, keyframes, map and the run's metrics; the run is complete."""
        self._summary, metrics = self._write_outputs(final=True)
        self._state.run_metrics = metrics
        self._state.complete = True

    def _structure(self) -> None:
        """Stage ``structure``: structure.json and map_completed.ply (:mod:`.structure_stage`; a
        failure is a warning, the other outputs stay)."""
        if self.mapper is not None:
            complete_run_or_warn(self.run_dir, self.config.structure)

    def _mesh(self) -> None:
        """Stage ``mesh``: mesh.ply (and the TSDF baseline) from the final map (:mod:`.mesh_stage`)."""
        if self.mapper is not None:
            run_mesh_stage(self.run_dir, self.sequence.camera, self.config)

    def _on_interrupt(self) -> None:
        """Ctrl-C: partial outputs, and a checkpoint where the mapper has more than the saved one
        (never of a part-refined map: the refinement restarts from the checkpoint before it)."""
        if self._stage not in ("mapping", "refinement"):
            return  # later stages redo their work on resume; their outputs are written atomically
        mapping = self._stage == "mapping"
        if mapping and self._worker is not None:
            self._worker.abort()
        _, metrics = self._write_outputs(final=False)
        self._state.run_metrics = metrics
        worker = self._worker
        progressed = worker is not None and worker.n_done > self._restored_messages
        if mapping and self.mapper is not None and progressed:
            self._state.n_messages = self._worker.n_done
            self._state.mapper_state = self.mapper.state_dict()
            self.checkpoint.save(self._state)
            self._state.mapper_state = None
        else:
            self.checkpoint.save_meta(self._state)

    def _start_worker(self, skip: int) -> MappingWorker | None:
        if self.mapper is None:
            return None

        def on_keyframe_mapped(n_done: int, stats: dict) -> None:
            if len(worker.keyframe_stats) % self.config.checkpoint_every_keyframes == 0:
                state = dataclasses.replace(self._state, n_messages=n_done)
                state.mapper_state = self.mapper.state_dict()
                self.checkpoint.save(state)
            self._notify_map(len(worker.keyframe_stats))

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
        if self.observers:
            event = FrameTracked(index, frame, result, len(self.tracker.keyframes()))
            for observer in self.observers:
                observer.frame_tracked(event)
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

    def _notify_map(self, n_mapped: int, *, final: bool = False) -> None:
        """Tells the observers that the map changed (they take a snapshot when they need one)."""
        if self.observers and self.mapper is not None:
            event = MapUpdated(n_mapped, self.mapper.n_gaussians, self.mapper.map_arrays, final=final)
            for observer in self.observers:
                observer.map_updated(event)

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
            extra = self.mapping_frames.propose(frame.index, frame.timestamp, frame.depth, pose,
                                                result.line_segments_px)
            if extra is not None:
                worker.send(NewKeyframe(extra.id, frame, pose, result.line_segments_px))

    def _send_closing_frames(self, worker: MappingWorker) -> None:
        """The end of the sequence: the last frames' new surface is mapped before the refinement
        (:meth:`MappingFrames.closing_frames`)."""
        picked = self.mapping_frames.closing_frames(
            self.config.map_closing_min_seen_fraction, self.config.map_closing_max_frames
        )
        for pending, mapping_frame in picked:
            frame = self.sequence[pending.index]
            logger.info("closing mapping frame: frame %d (new surface at the sequence's end)", pending.index)
            worker.send(NewKeyframe(mapping_frame.id, frame, mapping_frame.world_from_cam.copy(),
                                    pending.line_segments_px))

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

    def _write_outputs(self, *, final: bool) -> tuple[RunSummary, dict]:
        """Writes the trajectory, keyframes, map and the run's metrics; returns the summary and
        the metrics (the run's own sections of metrics.json)."""
        worker = self._worker
        stamps, poses, states = self._trajectory()
        self.run_dir.write_trajectory(stamps, poses, states)
        self.run_dir.write_line_landmarks(line_landmarks(self.tracker.map))
        keyframes = self.tracker.keyframes(reused=False)  # this run's frames (--reuse-map)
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
        timings = self.tracker.timing_summary()
        n_tracked = sum(1 for s in states if s != STATE_SKIPPED)
        realtime = self._realtime.summary()
        n_lost = sum(1 for s in states if s == STATE_LOST)
        lost_fraction = n_lost / max(1, len(states))
        warning = ""
        if lost_fraction > LOST_WARNING_FRACTION:
            warning = (
                f"tracking lost {100 * lost_fraction:.0f}% of the frames; their poses are motion-model "
                "guesses (tracking_states.txt, '# lost' rows in trajectory.txt)"
            )
            if final:
                logger.warning("%s: %s", self.run_dir.root, warning)
        summary = RunSummary(
            n_frames=len(states),
            n_keyframes=len(keyframes),
            n_mapping_frames=0 if self.mapping_frames is None else len(self.mapping_frames.frames),
            n_lost=n_lost,
            n_skipped=len(self._skipped),
            n_gaussians=n_gaussians,
            wall_s=time.perf_counter() - self._start,
            tracking_fps=n_tracked / self._tracking_s if self._tracking_s > 0 else float("nan"),
            resumed_messages=self._restored_messages,
            mode=self.config.mode,
            realtime_line=realtime.line(),
            lost_fraction=lost_fraction,
            warning=warning,
        )
        metrics = {
            "run": dataclasses.asdict(summary) | {"complete": final, "dataset": str(self.sequence.path)},
            "realtime": realtime.to_dict(),
            "timings_ms": {"tracking": timings},
            "loop_closure": {
                "enabled": self.config.loop.enabled,
                "loops": [
                    {"query_kf": e.query_id, "candidate_kf": e.candidate_id, "inliers": e.n_inliers,
                     "projected_matches": e.n_projected}
                    for e in self.tracker.loop_closer.loops
                ],
            },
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
                "iters_per_keyframe": _mean([s.get("iters", float("nan")) for s in kf_stats]),
                "refine": self._state.refine_stats,
            }
        self.run_dir.write_run_metrics(metrics)
        return summary, metrics


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else float("nan")
