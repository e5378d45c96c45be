"""Local mapping: covisibility, landmark culling, duplicate fusion, local BA, keyframe culling,
then the step after them (the tracker's loop closing), whose pose corrections join the updates.

Runs on its own thread (a queue of new keyframes) or, with ``offline``, synchronously inside
:meth:`LocalMapper.insert` so that a run is deterministic. The bundle adjustment solve runs with
the map lock released (the native solver releases the GIL), so tracking continues meanwhile.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable

import numpy as np

from mgslam.config.tracking import TrackingConfig
from mgslam.features import hamming
from mgslam.features.matching import project_points
from mgslam.geometry import invert
from mgslam.ops.optim import LineObservations, PointObservations, SolverSettings, local_bundle_adjustment
from mgslam.tracking.map import LINE, POINT, Keyframe, Map
from mgslam.tracking.observations import orient_segments
from mgslam.types import Camera
from mgslam.utils import StageTimer

logger = logging.getLogger(__name__)

#: Hamming distance under which a projected landmark and a keypoint are the same point (fusion).
FUSE_MAX_HAMMING = 50
#: Fusion search radius in pixels (times the keypoint's octave scale).
FUSE_RADIUS_PX = 3.0


class LocalMapper:
    """Processes new keyframes; collects keyframe poses changed by bundle adjustment.

    Args:
        world, camera, config, settings: the map, intrinsics, tracker settings and BA solver settings.
        after_keyframe: run on each keyframe after its local mapping (loop closing); returns
            ``{kf_id: world_from_cam}`` of the keyframes it moved.
        global_ba_after_loop: a global bundle adjustment follows every step that moved keyframes.
    """

    def __init__(
        self,
        world: Map,
        camera: Camera,
        config: TrackingConfig,
        settings: SolverSettings,
        after_keyframe: Callable[[Keyframe], dict[int, np.ndarray]] | None = None,
        global_ba_after_loop: bool = False,
    ) -> None:
        self.map = world
        self.after_keyframe = after_keyframe
        self.global_ba_after_loop = global_ba_after_loop
        self.camera = camera
        self.config = config
        self.settings = settings
        self.timer = StageTimer()
        self._recent: dict[str, list[int]] = {POINT: [], LINE: []}
        self._updates: dict[int, np.ndarray] = {}
        self._updates_lock = threading.Lock()
        self._queue: queue.Queue[Keyframe | None] = queue.Queue()
        self._idle = threading.Event()
        self._idle.set()
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        self.last_process_ms = 0.0
        if not config.offline:
            self._thread = threading.Thread(target=self._run, name="mgslam-local-mapping", daemon=True)
            self._thread.start()

    # ---- public ----

    def insert(self, kf: Keyframe, new_points: np.ndarray, new_lines: np.ndarray) -> None:
        """Hands over a keyframe and the ids of the landmarks it created."""
        if self._error is not None:
            raise self._error
        if self._thread is None:
            self.process(kf, new_points, new_lines)
            return
        self._idle.clear()
        self._queue.put((kf, new_points, new_lines))

    @property
    def idle(self) -> bool:
        """No keyframe waiting or being processed (always True offline)."""
        return self._idle.is_set() and self._queue.empty()

    def queued(self) -> int:
        return self._queue.qsize()

    def wait_idle(self, timeout_s: float | None = None) -> bool:
        """Blocks until every queued keyframe is processed."""
        if self._thread is None:
            return True
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not self.idle:
            if self._error is not None:
                raise self._error
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                return False
            self._idle.wait(0.01 if remaining is None else min(0.01, remaining))
        return True

    def pop_pose_updates(self) -> dict[int, np.ndarray]:
        """``{kf_id: world_from_cam}`` changed by BA or culling since the last call."""
        with self._updates_lock:
            out, self._updates = self._updates, {}
        return out

    def close(self) -> None:
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        if self._error is not None:
            raise self._error

    # ---- the work ----

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            try:
                self.process(*item)
            except BaseException as exc:  # surfaced to the tracking thread on its next insert
                logger.exception("local mapping failed")
                self._error = exc
                return
            finally:
                if self._queue.empty():
                    self._idle.set()

    def process(self, kf: Keyframe, new_points: np.ndarray, new_lines: np.ndarray) -> None:
        """Runs every local-mapping step for one new keyframe."""
        t0 = time.perf_counter()
        self._process(kf, new_points, new_lines)
        self.last_process_ms = (time.perf_counter() - t0) * 1e3
        self.timer.add("total", self.last_process_ms)

    def _process(self, kf: Keyframe, new_points: np.ndarray, new_lines: np.ndarray) -> None:
        with self.timer.stage("covisibility"):
            self.map.update_covisibility(kf)
        with self.timer.stage("landmark_culling"):
            self._recent[POINT].extend(int(i) for i in new_points)
            self._recent[LINE].extend(int(i) for i in new_lines)
            self._cull_recent(kf.id)
        with self.timer.stage("fusion"):
            self._fuse_into_neighbours(kf)
            self.map.update_covisibility(kf)
        with self.timer.stage("local_ba"):
            self._local_ba(kf)
        with self.timer.stage("keyframe_culling"):
            self._cull_keyframes(kf)
        if self.after_keyframe is not None:
            with self.timer.stage("loop_closing"):
                moved = self.after_keyframe(kf)
            with self._updates_lock:
                self._updates.update(moved)
            if moved and self.global_ba_after_loop:
                with self.timer.stage("global_ba"):
                    self.global_bundle_adjustment()

    def _cull_recent(self, current_kf: int) -> None:
        """ORB-SLAM's recent-landmark test: found often enough, and re-observed by another keyframe."""
        c = self.config
        with self.map.lock:
            for kind, recent in self._recent.items():
                table = self.map.table(kind)
                ids = np.asarray(recent, np.int64)
                ids = ids[table.alive[ids]]
                age = current_kf - table.first_kf[ids]
                rare = (age >= 2) & (table.n_obs[ids] < 2)
                bad = (table.found_ratio(ids) < c.landmark_min_found_ratio) | rare
                for lm in ids[bad]:
                    self.map.kill_landmark(kind, int(lm))
                self._recent[kind] = [int(i) for i in ids[~bad & (age < 3)]]

    def _fuse_into_neighbours(self, kf: Keyframe) -> None:
        """Projects the keyframe's points into its neighbours: fuses duplicates, adds observations."""
        scale = kf.features.point_scale_factors.astype(np.float64)
        with self.map.lock:
            table = self.map.points
            mine = kf.point_lm[kf.point_lm >= 0]
            mine = mine[table.alive[mine]]
            for other_id in kf.best_covisible(self.config.local_ba_keyframes):
                other = self.map.keyframes[other_id]
                if other.bad or len(mine) == 0:
                    continue
                uv, z = project_points(table.geometry[mine], other.cam_from_world, self.camera)
                ok = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < self.camera.width) & (uv[:, 1] >= 0)
                ok &= uv[:, 1] < self.camera.height
                cand = np.flatnonzero(ok)
                if len(cand) == 0:
                    continue
                dist, nearest = other.keypoint_tree().query(
                    uv[cand], k=1, distance_upper_bound=FUSE_RADIUS_PX * scale[-1]
                )
                hit = np.isfinite(dist)
                cand, dist, nearest = cand[hit], dist[hit], nearest[hit]
                within = dist <= FUSE_RADIUS_PX * scale[other.features.points.octave[nearest]]
                cand, nearest = cand[within], nearest[within]
                if len(cand) == 0:
                    continue
                lm = mine[cand]
                d = hamming(table.descriptors[lm], other.features.points.descriptors[nearest])
                act = (d <= FUSE_MAX_HAMMING) & (other.point_lm[nearest] != lm)  # most are already linked
                for lm_i, kp_i in zip(lm[act], nearest[act], strict=True):
                    if not table.alive[lm_i] or other.id in table.observations[lm_i]:
                        continue
                    existing = int(other.point_lm[kp_i])
                    if existing < 0:
                        self.map.add_observation(POINT, int(lm_i), other, int(kp_i))
                    elif existing != lm_i and table.alive[existing]:
                        # Keep the landmark with more observations.
                        keep, drop = (
                            (existing, int(lm_i))
                            if table.n_obs[existing] >= table.n_obs[lm_i]
                            else (int(lm_i), existing)
                        )
                        self.map.replace_landmark(POINT, drop, keep)

    def _local_ba(self, kf: Keyframe) -> None:
        c = self.config
        with self.map.lock:
            local = [kf] + [self.map.keyframes[k] for k in kf.best_covisible(c.local_ba_keyframes)]
            local = [k for k in local if not k.bad]
        if len(local) >= 2:  # else no covisible keyframe yet
            self._bundle_adjust(local, c.local_ba_fixed_keyframes)

    def global_bundle_adjustment(self) -> None:
        """Bundle adjustment of every live keyframe, point and line (the first keyframe fixed);
        after a loop correction, so that the landmarks and poses agree again."""
        with self.map.lock:
            frames = sorted(self.map.live_keyframes(), key=lambda k: k.id)
        if len(frames) >= 2:
            self._bundle_adjust(frames, 0)

    def _bundle_adjust(self, local: list[Keyframe], n_fixed: int) -> None:
        """BA of the ``local`` keyframes and their landmarks, with up to ``n_fixed`` other keyframes
        that see the most of those landmarks held fixed (and the first keyframe, else the oldest, and
        every :attr:`~mgslam.tracking.map.Keyframe.held` one)."""
        with self.map.lock:
            local_ids = {k.id for k in local}
            pts = np.unique(np.concatenate([k.point_lm[k.point_lm >= 0] for k in local]))
            pts = pts[self.map.points.alive[pts]]
            lns = np.unique(np.concatenate([k.line_lm[k.line_lm >= 0] for k in local]))
            lns = lns[self.map.lines.alive[lns]]
            # Fixed: the other keyframes that see the most local landmarks.
            shared: dict[int, int] = {}
            for kind, ids in ((POINT, pts), (LINE, lns)):
                table = self.map.table(kind)
                for lm in ids:
                    for k in table.observations[lm]:
                        if k not in local_ids:
                            shared[k] = shared.get(k, 0) + 1
            fixed_ids = [
                k for k, _ in sorted(shared.items(), key=lambda kv: -kv[1]) if not self.map.keyframes[k].bad
            ]
            frames = local + [self.map.keyframes[k] for k in fixed_ids[:n_fixed]]
            fixed = np.array([False] * len(local) + [True] * (len(frames) - len(local)))
            # The first keyframe anchors the gauge; else the oldest local keyframe does.
            fixed |= np.array([f.id == 0 for f in frames])
            # Poses the features do not determine stay where depth alignment put them (Keyframe.held).
            fixed |= np.array([f.held for f in frames])
            if not fixed.any():
                fixed[int(np.argmin([f.id for f in frames]))] = True
            poses = np.array([f.cam_from_world for f in frames])
            p_slot, p_feat, p_row = self._rows(POINT, pts, frames)
            l_slot, l_feat, l_row = self._rows(LINE, lns, frames)
            point_geometry = self.map.points.geometry[pts].copy()
            line_geometry = self.map.lines.geometry[lns].copy()
            obs = PointObservations(
                self._stack(frames, p_slot, p_feat, "point_obs", 3),
                self._stack(frames, p_slot, p_feat, "point_info", 0),
                np.stack([p_slot, p_row], axis=1).astype(np.int32),
            )
            l3d = self._stack(frames, l_slot, l_feat, "line_3d", 6)
            for i in range(len(frames)):
                rows = l_slot == i
                if rows.any():
                    l3d[rows] = orient_segments(l3d[rows], line_geometry[l_row[rows]], poses[i])
            lobs = LineObservations(
                self._stack(frames, l_slot, l_feat, "line_2d", 3),
                self._stack(frames, l_slot, l_feat, "line_info_2d", 0),
                l3d,
                self._stack(frames, l_slot, l_feat, "line_info_3d", 0),
                np.stack([l_slot, l_row], axis=1).astype(np.int32),
            )
        if len(obs.obs) == 0:
            return
        with self.timer.stage("local_ba_solve"):
            new_poses, new_pts, new_lns, result = local_bundle_adjustment(
                self.settings, poses, fixed, point_geometry, obs, line_geometry, lobs
            )
        with self.map.lock:
            updates = {}
            for i, f in enumerate(frames):
                if not fixed[i] and not f.bad:
                    f.cam_from_world = new_poses[i]
                    updates[f.id] = invert(new_poses[i])
            alive_p = self.map.points.alive[pts]
            self.map.points.geometry[pts[alive_p]] = new_pts[alive_p]
            alive_l = self.map.lines.alive[lns]
            self.map.lines.geometry[lns[alive_l]] = new_lns[alive_l]
            for kind, inlier, slots, rows, ids in (
                (POINT, result.point_inlier, p_slot, p_row, pts),
                (LINE, result.line_inlier, l_slot, l_row, lns),
            ):
                table = self.map.table(kind)
                for k in np.flatnonzero(~inlier):
                    lm = int(ids[rows[k]])
                    if table.alive[lm]:
                        self.map.erase_observation(kind, lm, frames[slots[k]])
                        if table.n_obs[lm] == 0:
                            self.map.kill_landmark(kind, lm)
        with self._updates_lock:
            self._updates.update(updates)
        logger.debug("BA of %d poses: %s", len(frames), result.stats)

    @staticmethod
    def _rows(
        kind: str, ids: np.ndarray, frames: list[Keyframe]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Observations of the sorted landmarks ``ids`` in ``frames``: (frame slot, feature index,
        landmark row) per observation, read from the frames' feature-to-landmark arrays."""
        slots, feats, rows = [], [], []
        for i, f in enumerate(frames):
            lm = f.point_lm if kind == POINT else f.line_lm
            feat = np.flatnonzero(lm >= 0)
            row = np.searchsorted(ids, lm[feat])
            hit = row < len(ids)
            hit[hit] = ids[row[hit]] == lm[feat][hit]
            slots.append(np.full(int(hit.sum()), i, np.int64))
            feats.append(feat[hit])
            rows.append(row[hit])
        return np.concatenate(slots), np.concatenate(feats), np.concatenate(rows)

    @staticmethod
    def _stack(
        frames: list[Keyframe], slots: np.ndarray, feats: np.ndarray, name: str, width: int
    ) -> np.ndarray:
        """Rows ``feats`` of each frame's ``obs.<name>`` array, in observation order."""
        shape = (0, width) if width else (0,)
        parts = [getattr(f.obs, name)[feats[slots == i]] for i, f in enumerate(frames)]
        return np.concatenate(parts) if parts else np.zeros(shape)

    def _cull_keyframes(self, kf: Keyframe) -> None:
        """Removes covisible keyframes whose points are 90% seen by 3 other keyframes at similar scale."""
        c = self.config
        with self.map.lock:
            table = self.map.points
            for other_id in kf.best_covisible(c.local_ba_keyframes):
                other = self.map.keyframes[other_id]
                if other.bad or other.id == 0:
                    continue
                mapped = np.flatnonzero(other.point_lm >= 0)
                mapped = mapped[table.alive[other.point_lm[mapped]]]
                if len(mapped) == 0:
                    continue
                # Upper bound without the scale test; most keyframes stop here.
                observers = table.n_obs[other.point_lm[mapped]] - 1
                if np.count_nonzero(observers >= c.kf_cull_observers) <= c.kf_cull_redundancy * len(mapped):
                    continue
                octave = other.features.points.octave
                redundant = 0
                for i in mapped:
                    lm = int(other.point_lm[i])
                    seen = 0
                    for k, feat in table.observations[lm].items():
                        if k == other.id:
                            continue
                        if self.map.keyframes[k].features.points.octave[feat] <= octave[i] + 1:
                            seen += 1
                            if seen >= c.kf_cull_observers:
                                redundant += 1
                                break
                if redundant > c.kf_cull_redundancy * len(mapped):
                    self.map.remove_keyframe(other)
                    logger.debug("culled keyframe %d (%d/%d redundant)", other.id, redundant, len(mapped))
