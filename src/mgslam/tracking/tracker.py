"""Frame-to-map tracking with points and lines (paper §III-A; ORB-SLAM2 RGB-D structure).

Per frame: extract features; predict the pose with a constant-velocity model and search the last
frame's landmarks by projection (falling back to descriptor matching against the reference
keyframe, then to relocalisation); optimise the pose; search the local map (landmarks of the
covisible keyframes) and optimise again; decide on a keyframe. Frames without valid depth or with
a black image are marked lost without being tracked; tracking resumes on the next good frame.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from mgslam.config.loop import LoopConfig
from mgslam.config.tracking import TrackingConfig
from mgslam.errors import ConfigError
from mgslam.features import (
    Extractor,
    FrameFeatures,
    Matches,
    PointFeatures,
    match_lines,
    match_points,
    search_lines_by_projection,
)
from mgslam.features.matching import project_points
from mgslam.geometry import invert, transform_points
from mgslam.ops.optim import PosePrior, optimize_pose
from mgslam.tracking.depth_alignment import DepthMaps, DepthSources, depth_settings, depth_sources
from mgslam.tracking.history import TrajectoryHistory
from mgslam.tracking.keyframe_policy import KeyframeEvidence, need_keyframe
from mgslam.tracking.landmark_creation import create_landmarks
from mgslam.tracking.local_mapping import LocalMapper
from mgslam.tracking.loop_closing import LoopCloser
from mgslam.tracking.map import LINE, POINT, Keyframe, Map
from mgslam.tracking.map_file import MapReuseError, SavedMap, restore_tracking_map
from mgslam.tracking.motion_model import MAX_MOTION_GAP, MotionModel
from mgslam.tracking.observations import (
    FrameObservations,
    close_depth_m,
    frame_observations,
    line_rows,
    point_rows,
    solver_settings,
)
from mgslam.tracking.place_recognition import PlaceRecognition, vocabulary_of
from mgslam.tracking.projection_search import search_landmarks
from mgslam.tracking.relocalisation import Relocaliser
from mgslam.types import Camera, Frame
from mgslam.utils import StageTimer

logger = logging.getLogger(__name__)

STATE_OK, STATE_LOST, STATE_INIT = "ok", "lost", "init"
#: A relocalisation by depth alone needs this fraction of the frame's depth points as inliers.
RELOCALISATION_DEPTH_FRACTION = 0.8


@dataclass
class TrackResult:
    """What :meth:`Tracker.track` returns for one frame.

    Attributes:
        world_from_cam: 4×4 float64 pose estimate (for a lost frame: the motion-model prediction).
        state: ``"init"`` (map created on this frame), ``"ok"`` or ``"lost"``.
        n_point_inliers, n_line_inliers: inlier correspondences of the final pose optimisation.
        is_keyframe: a keyframe was made from this frame; keyframe_id: its id, else None.
        timings_ms: wall-clock per stage of this frame (``extract``, ``track``, ``local_map``,
            ``keyframe``, ``total``; ``local_mapping`` when it ran synchronously).
        line_segments_px: L×4 float32 fused line segments ``(x0, y0, x1, y1)`` of this frame in
            pixels (the mapper re-weights their pixels, paper eq. map loss); None for a lost frame.
        tracked_points_px: M×2 float32 pixel positions of the keypoints matched to map points
            (what a viewer draws over the frame); None for a lost frame.
    """

    world_from_cam: np.ndarray
    state: str
    n_point_inliers: int = 0
    n_line_inliers: int = 0
    is_keyframe: bool = False
    keyframe_id: int | None = None
    timings_ms: dict = field(default_factory=dict)
    line_segments_px: np.ndarray | None = None
    tracked_points_px: np.ndarray | None = None


@dataclass(frozen=True)
class KeyframeInfo:
    """A keyframe as the pipeline sees it: id, timestamp (s), frame index and current pose."""

    id: int
    timestamp: float
    frame_index: int
    world_from_cam: np.ndarray


@dataclass
class _Current:
    index: int
    timestamp: float
    features: FrameFeatures
    obs: FrameObservations
    point_lm: np.ndarray
    line_lm: np.ndarray
    cam_from_world: np.ndarray
    #: The frame's depth (m) and its dense-term source points (None without the depth term).
    depth_m: np.ndarray | None = None
    depth_src: DepthSources | None = None
    #: Keypoints matched to temporary "visual odometry" points of the last frame (ORB-SLAM2
    #: RGB-D): their indices and the points (world) they observe; used by pose optimisation only.
    vo_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    vo_in_world: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    #: Statistics of the last pose optimisation (``min_eigenvalue``, ``depth_inliers``, ...).
    solve_stats: dict = field(default_factory=dict)
    #: The last pose optimisation's points and lines alone left the pose ill-conditioned or with
    #: fewer than ``min_local_map_inliers`` inliers (the depth term and prior determined it).
    feature_blind: bool = False

    def clear_associations(self) -> None:
        self.point_lm[:] = -1
        self.line_lm[:] = -1
        self.vo_index = np.zeros(0, np.int64)
        self.vo_in_world = np.zeros((0, 3))


class Tracker:
    """RGB-D point + line tracker with local mapping; see the module docstring.

    Use: ``with Tracker(seq.camera, config) as t: results = [t.track(f) for f in seq]``; then
    :meth:`trajectory` (every frame, relative to the bundle-adjusted keyframes), :meth:`keyframes`,
    :meth:`map_points` / :meth:`map_lines`; a pipeline polls :meth:`pop_pose_updates` to move what
    it anchored to keyframes. With ``config.offline`` False local mapping runs on its own thread
    (:meth:`wait_for_mapping` drains it; :meth:`close` joins it).

    Every keyframe joins a bag-of-words keyframe database (relocalisation candidates); with
    ``loop.enabled`` the loop closer runs after each keyframe's local mapping and its corrections
    reach :meth:`pop_pose_updates` too.

    A saved map (:mod:`mgslam.tracking.map_file`) given to :meth:`reuse_map` before the first frame
    replaces the initialisation: the first frames are relocalised in it, then tracking goes on in
    its world frame and adds keyframes to it, or none with ``localize_only``.

    Args:
        camera: pinhole intrinsics of the (undistorted) frames.
        config: tracking configuration (``config.offline`` runs local mapping synchronously).
        loop: place recognition and loop-closure settings (default :class:`LoopConfig`).
        localize_only: never make a keyframe (track against a reused map without changing it).
    """

    def __init__(
        self,
        camera: Camera,
        config: TrackingConfig | None = None,
        loop: LoopConfig | None = None,
        *,
        localize_only: bool = False,
    ) -> None:
        if camera.distortion is not None:
            raise ConfigError(
                "Tracker: the camera has lens distortion; undistort the frames first (open_sequence does)"
            )
        self.camera = camera
        self.config = config or TrackingConfig()
        self.map = Map()
        self.timer = StageTimer()
        self._extractor = Extractor(self.config.features)
        self._settings = solver_settings(camera, self.config)
        loop = loop or LoopConfig()
        self._places = PlaceRecognition(self.map, vocabulary_of(loop), loop)
        self.loop_closer = LoopCloser(self.map, camera, self._places, loop, self.config)
        self._mapper = LocalMapper(
            self.map,
            camera,
            self.config,
            solver_settings(camera, self.config, bundle_adjustment=True),
            after_keyframe=self.loop_closer.process,
            global_ba_after_loop=loop.global_ba,
        )
        self._depth = DepthMaps(camera, self.config.depth) if self.config.depth.enabled else None
        self._depth_settings = depth_settings(self.config.depth)
        self._last: _Current | None = None
        self._motion = MotionModel()
        self._ref_kf: Keyframe | None = None
        self._last_kf_index = -(10**9)
        self._last_reloc_index = -(10**9)
        self._relocaliser = Relocaliser(self.map, camera, self.config, self._places)
        self._history = TrajectoryHistory()
        self._closed = False
        self._localize_only = localize_only
        self._reused = False
        self._reused_ids: set[int] = set()

    # ---- public API ----

    @property
    def initialised(self) -> bool:
        return self._ref_kf is not None

    def reuse_map(self, saved: SavedMap) -> int:
        """Loads a saved tracking map before the first frame (see the class docstring); returns
        its number of keyframes.

        Raises:
            MapReuseError: a frame was tracked already.
        """
        if self._history or self.map.keyframes:
            raise MapReuseError(f"{saved.path}: a saved map is loaded before the first frame only")
        for kf in restore_tracking_map(self.map, saved, self.camera, self.config):
            self._places.add(kf)
            self.loop_closer.record_parent(kf)
            self._reused_ids.add(kf.id)
        self._reused = True
        logger.info("reusing the map of %s: %d keyframes", saved.path, saved.n_keyframes)
        return saved.n_keyframes

    def keyframes(self, *, reused: bool = True) -> list[KeyframeInfo]:
        """Live keyframes with their current (bundle-adjusted) poses, by id; without ``reused``
        only those made from this tracker's frames (not those of a map given to :meth:`reuse_map`,
        whose timestamps and frame indices are the saved run's)."""
        return [
            KeyframeInfo(kf.id, kf.timestamp, kf.frame_index, kf.world_from_cam)
            for kf in sorted(self.map.live_keyframes(), key=lambda k: k.id)
            if reused or kf.id not in self._reused_ids
        ]

    def map_points(self) -> np.ndarray:
        """N×3 float64 live point landmarks (world, m)."""
        with self.map.lock:
            return self.map.points.geometry[self.map.points.alive_ids()].copy()

    def map_lines(self) -> np.ndarray:
        """M×6 float64 live line landmarks, endpoints ``(P, Q)`` (world, m)."""
        with self.map.lock:
            return self.map.lines.geometry[self.map.lines.alive_ids()].copy()

    def pop_pose_updates(self) -> dict[int, np.ndarray]:
        """``{kf_id: world_from_cam}`` of keyframes moved by local BA since the last call."""
        return self._mapper.pop_pose_updates()

    def wait_for_mapping(self, timeout_s: float | None = None) -> bool:
        """Blocks until local mapping has processed every keyframe handed to it."""
        return self._mapper.wait_idle(timeout_s)

    def trajectory(self) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Every tracked frame: ``(timestamps N, world_from_cam N×4×4, states N)``.

        Tracked frames are stored relative to their reference keyframe (ORB-SLAM), so poses
        reflect the keyframes' latest bundle adjustment.
        """
        with self.map.lock:
            return self._history.trajectory()

    def timing_summary(self) -> dict[str, dict[str, float]]:
        """Per-stage timing statistics of tracking, local mapping (``mapping/...``) and loop closing
        (``loop/...``)."""
        out = self.timer.summary()
        out.update({f"mapping/{k}": v for k, v in self._mapper.timer.summary().items()})
        out.update({f"loop/{k}": v for k, v in self.loop_closer.timer.summary().items()})
        return out

    def close(self) -> None:
        """Joins the local-mapping thread and releases the feature extractor."""
        if self._closed:
            return
        self._closed = True
        try:
            self._mapper.close()
        finally:
            self._extractor.close()

    def __enter__(self) -> Tracker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- per frame ----

    def track(self, frame: Frame) -> TrackResult:
        """Tracks one frame and returns its pose estimate and state."""
        t0 = time.perf_counter()
        timings: dict[str, float] = {}
        reason = self._unusable(frame)
        if reason is not None:
            logger.info("frame %d marked lost: %s", frame.index, reason)
            return self._lost(frame, timings, t0)
        with self.timer.stage("extract"):
            features = self._extractor.extract(frame.rgb, frame.depth, self.camera)
        timings["extract"] = self.timer.last_ms("extract")
        cur = _Current(
            frame.index,
            float(frame.timestamp),
            features,
            frame_observations(features, self.camera, self.config),
            np.full(len(features.points), -1, np.int64),
            np.full(len(features.lines), -1, np.int64),
            np.eye(4),
            frame.depth,
        )

        if not self.initialised and not self._reused:
            if not self._initialise(cur):
                return self._lost(frame, timings, t0)
            kf = self._ref_kf
            timings["total"] = (time.perf_counter() - t0) * 1e3
            self._history.add_tracked(cur.timestamp, STATE_INIT, kf, kf.cam_from_world)
            return TrackResult(
                kf.world_from_cam,
                STATE_INIT,
                int((cur.point_lm >= 0).sum()),
                int((cur.line_lm >= 0).sum()),
                True,
                kf.id,
                timings,
                features.lines.endpoints_px,
                _tracked_points_px(cur),
            )

        self._follow_loop_corrections(self._last)
        with self.timer.stage("track"):
            source = self._track_initial(cur)
        timings["track"] = self.timer.last_ms("track")
        ok = source is not None
        n_p = n_l = 0
        if ok:
            # A relocalised pose (EPnP on few matches) is coarse: search wider (ORB-SLAM2).
            radius = (
                self.config.local_map_radius_wide_px
                if source == "relocalisation"
                else self.config.local_map_radius_px
            )
            with self.timer.stage("local_map"):
                n_p, n_l = self._track_local_map(cur, radius)
            timings["local_map"] = self.timer.last_ms("local_map")
            recently_relocalised = cur.index - self._last_reloc_index < self.config.kf_max_frames
            needed = (
                self.config.min_relocalisation_inliers
                if recently_relocalised
                else self.config.min_local_map_inliers
            )
            ok = self._pose_accepted(cur, n_p + n_l, needed)
        if not ok:
            return self._lost(frame, timings, t0)
        if source == "relocalisation":
            logger.info("frame %d relocalised against keyframe %d", cur.index, self._ref_kf.id)

        if self._last is not None:
            self._motion.update(self._last.index, self._last.cam_from_world, cur.index, cur.cam_from_world)
        kf = None
        with self.timer.stage("keyframe"):
            if not self._localize_only and self._need_keyframe(cur, n_p + n_l):
                kf = self._insert_keyframe(cur)
        timings["keyframe"] = self.timer.last_ms("keyframe")
        if kf is not None and self.config.offline:
            timings["local_mapping"] = self._mapper.last_process_ms
        self._follow_loop_corrections(cur)
        self._last = cur
        ref = self._ref_kf
        self._history.add_tracked(cur.timestamp, STATE_OK, ref, cur.cam_from_world)
        timings["total"] = (time.perf_counter() - t0) * 1e3
        self.timer.add("total", timings["total"])
        return TrackResult(
            invert(cur.cam_from_world),
            STATE_OK,
            n_p,
            n_l,
            kf is not None,
            None if kf is None else kf.id,
            timings,
            cur.features.lines.endpoints_px,
            _tracked_points_px(cur),
        )

    def _follow_loop_corrections(self, frame: _Current | None) -> None:
        """Moves ``frame``'s pose with its reference keyframe after a loop correction moved the map."""
        moved = self.loop_closer.pop_corrections()
        if frame is not None and self._ref_kf is not None and self._ref_kf.id in moved:
            frame.cam_from_world = frame.cam_from_world @ invert(moved[self._ref_kf.id])

    def _unusable(self, frame: Frame) -> str | None:
        """Why a frame cannot be tracked (None if it can); checked on a 1/16 subsample."""
        if frame.depth is None or frame.rgb is None:
            return "no depth" if frame.depth is None else "no colour image"
        depth = np.asarray(frame.depth)[::4, ::4]
        grey = np.asarray(frame.rgb)[::4, ::4, 1]
        if depth.size == 0 or grey.size == 0:
            return "empty image"
        valid = np.count_nonzero(depth > 0) / depth.size  # NaN > 0 is False
        if valid < self.config.min_valid_depth_fraction:
            return f"only {100 * valid:.1f}% valid depth"
        if float(grey.std()) < self.config.min_image_std:
            return "black (uniform) image"
        return None

    def _predicted(self, index: int) -> np.ndarray | None:
        """cam_from_world predicted for frame ``index`` from the last tracked frame."""
        if self._last is None:
            return None
        return self._motion.predict(self._last.index, self._last.cam_from_world, index)

    def _lost(self, frame: Frame, timings: dict, t0: float) -> TrackResult:
        predicted = self._predicted(frame.index)
        cam_from_world = predicted if predicted is not None else np.eye(4)
        self._history.add_lost(float(frame.timestamp), STATE_LOST, cam_from_world)
        timings["total"] = (time.perf_counter() - t0) * 1e3
        return TrackResult(invert(cam_from_world), STATE_LOST, timings_ms=timings)

    def _pose_accepted(self, cur: _Current, n_inliers: int, needed: int) -> bool:
        """Tracked when the pose problem is well conditioned (smallest Hessian eigenvalue) and
        enough features are inliers, or the dense term agrees (a large inlier fraction)."""
        min_eig = float(cur.solve_stats.get("min_eigenvalue", 0.0))
        if min_eig < self.config.lost_min_eigenvalue:
            logger.info(
                "frame %d lost: ill-conditioned pose (smallest Hessian eigenvalue %.3g < %.3g), %d inliers",
                cur.index,
                min_eig,
                self.config.lost_min_eigenvalue,
                n_inliers,
            )
            return False
        return n_inliers >= needed or self._depth_supported(cur)

    def _depth_supported(self, cur: _Current, fraction: float | None = None) -> bool:
        """The dense term of the last solve had at least ``fraction`` (default: the config's) of
        its source points as inliers."""
        points = int(cur.solve_stats.get("depth_points", 0))
        need = self.config.depth.min_inlier_fraction if fraction is None else fraction
        return points > 0 and cur.solve_stats.get("depth_inliers", 0) >= need * points

    # ---- initialisation and keyframes ----

    def _initialise(self, cur: _Current) -> bool:
        pts = cur.features.points
        usable = pts.has_depth & (pts.depth_m < self.config.max_depth_m)
        # With the depth term the map's depth carries the first poses: a few points suffice.
        needed = self.config.min_init_points
        if self._depth is not None:
            needed = min(needed, self.config.depth.min_init_points)
        if int(usable.sum()) < needed:
            logger.info(
                "frame %d: %d points with depth, waiting for %d",
                cur.index,
                usable.sum(),
                needed,
            )
            return False
        cur.cam_from_world = np.eye(4)
        self._insert_keyframe(cur)
        self._last = cur
        logger.info(
            "map initialised on frame %d with %d points, %d lines",
            cur.index,
            int((cur.point_lm >= 0).sum()),
            int((cur.line_lm >= 0).sum()),
        )
        return True

    def _need_keyframe(self, cur: _Current, n_inliers: int) -> bool:
        c = self.config
        n_kfs = len(self.map.keyframes)
        # ORB-SLAM2 counts an RGB-D observation twice and asks for 2 (3 beyond two keyframes):
        # with few keyframes every landmark counts, later those seen by two keyframes.
        min_obs = 2 if n_kfs > 2 else 1
        ref = self._ref_kf
        with self.map.lock:
            ref_tracked = 0
            for kind, lms in ((POINT, ref.point_lm), (LINE, ref.line_lm)):
                table = self.map.table(kind)
                lms = lms[lms >= 0]
                ref_tracked += int(np.count_nonzero(table.alive[lms] & (table.n_obs[lms] >= min_obs)))
        depth = cur.features.points.depth_m
        close = (depth > 0) & (depth < close_depth_m(c))
        evidence = KeyframeEvidence(
            frames_since_keyframe=cur.index - self._last_kf_index,
            frames_since_relocalisation=cur.index - self._last_reloc_index,
            n_keyframes=n_kfs,
            n_inliers=n_inliers,
            reference_tracked=ref_tracked,
            tracked_close=int((close & (cur.point_lm >= 0)).sum()),
            untracked_close=int((close & (cur.point_lm < 0)).sum()),
            depth_overlap_low=self._depth is not None
            and n_inliers < c.depth.max_feature_inliers
            and not self._depth_supported(cur, c.depth.kf_min_overlap),
            mapper_idle=self._mapper.idle,
            mapper_queued=self._mapper.queued(),
        )
        return need_keyframe(evidence, c)

    def _insert_keyframe(self, cur: _Current) -> Keyframe:
        with self.map.lock:
            kf = Keyframe(
                self.map.new_keyframe_id(),
                cur.index,
                cur.timestamp,
                cur.cam_from_world.copy(),
                cur.features,
                cur.obs,
                cur.point_lm.copy(),
                cur.line_lm.copy(),
                held=cur.feature_blind and self.config.depth.hold_keyframes,
            )
            self.map.add_keyframe(kf)
            for kind, lms in ((POINT, kf.point_lm), (LINE, kf.line_lm)):
                table = self.map.table(kind)
                for i in np.flatnonzero(lms >= 0):
                    lm = int(lms[i])
                    if table.alive[lm]:
                        table.link(lm, kf.id, int(i))
                    else:
                        lms[i] = -1
            new_points, new_lines = create_landmarks(
                self.map.points,
                self.map.lines,
                kf.id,
                cur.features,
                invert(cur.cam_from_world),
                kf.point_lm,
                kf.line_lm,
                self.config,
            )
            cur.point_lm[kf.point_lm >= 0] = kf.point_lm[kf.point_lm >= 0]
            cur.line_lm[kf.line_lm >= 0] = kf.line_lm[kf.line_lm >= 0]
        self._ref_kf = kf
        self._last_kf_index = cur.index
        self._places.add(kf)
        if self._depth is not None:
            self._depth.add(kf.id, cur.depth_m)
        self._mapper.insert(kf, new_points, new_lines)
        return kf

    # ---- pose estimation ----

    def _optimise(self, cur: _Current, start: np.ndarray, with_prior: bool = True) -> tuple[int, int]:
        """Pose optimisation over the current associations; drops outliers.

        Points and lines first; where they track the frame weakly (fewer inliers than
        ``depth.max_feature_inliers``, or an ill-conditioned problem), the same problem again from
        ``start`` with the dense depth term and, when ``with_prior``, the features alone leave the
        pose ill-conditioned or track fewer than ``min_local_map_inliers``, and the motion model is
        usable, its prediction as a pose prior (:meth:`_motion_prior`). Returns the point and line landmark
        inliers (temporary visual-odometry points help the pose but are not counted).
        """
        pi = np.flatnonzero(cur.point_lm >= 0)
        li = np.flatnonzero(cur.line_lm >= 0)
        with self.map.lock:
            pts = self.map.points.geometry[cur.point_lm[pi]].copy()
            lns = self.map.lines.geometry[cur.line_lm[li]].copy()
        rows = np.concatenate([pi, cur.vo_index])
        problem = (
            self._settings,
            start,
            np.concatenate([pts, cur.vo_in_world]),
            point_rows(cur.obs, rows),
            lns,
            line_rows(cur.obs, li, lns, start),
        )
        pose, result = optimize_pose(*problem)
        n_map = int(result.point_inlier[: len(pi)].sum()) + int(result.line_inlier.sum())
        ill_posed = result.stats["min_eigenvalue"] < self.config.lost_min_eigenvalue
        weak = ill_posed or n_map < self.config.depth.max_feature_inliers
        cur.feature_blind = ill_posed or n_map < self.config.min_local_map_inliers
        if weak and self._depth is not None:
            depth = self._depth_problem(cur, start)
            if depth is not None:
                # The prior only where the features leave the pose undetermined: with tens of
                # inliers it is no help and (TUM fr1/rpy, first 100 frames) costs accuracy.
                prior = self._motion_prior(cur.index) if with_prior and cur.feature_blind else None
                pose, result = optimize_pose(
                    *problem, depth=depth, depth_settings=self._depth_settings, prior=prior
                )
        cur.solve_stats = result.stats
        map_inlier, vo_inlier = result.point_inlier[: len(pi)], result.point_inlier[len(pi) :]
        cur.point_lm[pi[~map_inlier]] = -1
        cur.line_lm[li[~result.line_inlier]] = -1
        cur.vo_index, cur.vo_in_world = cur.vo_index[vo_inlier], cur.vo_in_world[vo_inlier]
        cur.cam_from_world = pose
        return int(map_inlier.sum()), int(result.line_inlier.sum())

    def _motion_prior(self, index: int) -> PosePrior | None:
        """The motion model's prediction of frame ``index`` as a pose prior whose sigmas grow with
        the frames since the last tracked one; None when the motion model is not usable or
        ``depth.motion_prior`` is off."""
        usable = self._last is not None and self._motion.usable(self._last.index, index)
        if not (usable and self.config.depth.motion_prior):
            return None
        gap = index - self._last.index
        c = self.config.depth
        return PosePrior.isotropic(
            self._predicted(index),
            gap * c.motion_prior_sigma_m,
            gap * np.deg2rad(c.motion_prior_sigma_deg),
        )

    def _depth_problem(self, cur: _Current, cam_from_world: np.ndarray):
        """The dense term of ``cur`` against the kept keyframes nearest ``cam_from_world``."""
        if self._depth is None:
            return None
        if cur.depth_src is None:  # sampled on first use: frames with plenty of features never need it
            with self.timer.stage("depth_sources"):
                cur.depth_src = depth_sources(cur.depth_m, self.camera, self.config.depth)
        with self.map.lock:
            poses = {
                k: self.map.keyframes[k].cam_from_world.copy()
                for k in self._depth.ids()
                if not self.map.keyframes[k].bad
            }
        ids = self._depth.nearest(cam_from_world, poses, self.config.depth.target_keyframes)
        return self._depth.problem(cur.depth_src, ids, poses)

    def _track_initial(self, cur: _Current) -> str | None:
        """Motion model, else reference keyframe, else relocalisation; sets associations and pose.

        Returns which one succeeded (``"motion"``, ``"reference"``, ``"relocalisation"``) or None.
        """
        if self._last is not None and self._motion.usable(self._last.index, cur.index):
            if self._track_motion_model(cur):
                return "motion"
        if self._last is not None and cur.index - self._last.index <= MAX_MOTION_GAP:
            cur.clear_associations()
            if self._track_reference_keyframe(cur):
                return "reference"
        if self._last is not None and self._depth is not None:
            # The last pose (or its motion-model prediction) aligned to the keyframes' depth.
            cur.clear_associations()
            if self._track_motion_model(cur):
                return "depth"
        cur.clear_associations()
        ok = self._relocalise(cur)
        if ok:
            self._last_reloc_index = cur.index
            self._motion.reset()
        logger.debug("frame %d: relocalisation %s", cur.index, "succeeded" if ok else "failed")
        return "relocalisation" if ok else None

    def _track_motion_model(self, cur: _Current) -> bool:
        c = self.config
        last = self._last
        predicted = self._predicted(cur.index)
        sel = np.flatnonzero(last.point_lm >= 0)
        with self.map.lock:
            alive = self.map.points.alive[last.point_lm[sel]]
            sel = sel[alive]
            lms = last.point_lm[sel]
            geometry = self.map.points.geometry[lms].copy()
            lsel = np.flatnonzero(last.line_lm >= 0)
            lsel = lsel[self.map.lines.alive[last.line_lm[lsel]]]
            llms = last.line_lm[lsel]
            lgeometry = self.map.lines.geometry[llms].copy()
            ldesc = self.map.lines.descriptors[llms].copy()
        vo = self._vo_candidates(last)
        lp = last.features.points
        vo_in_world = transform_points(invert(last.cam_from_world), lp.points_in_cam[vo].astype(np.float64))
        query = np.concatenate([sel, vo])
        pf = cur.features.points
        for radius in (c.motion_radius_px, 2 * c.motion_radius_px):
            m = self._search_points(
                pf,
                np.concatenate([geometry, vo_in_world]),
                lp.descriptors[query],
                predicted,
                radius,
                lp.octave[query],
                cur.features.point_scale_factors,
                landmark_angle_deg=lp.angle_deg[query],
            )
            if int((m.index_a < len(sel)).sum()) >= c.min_motion_matches:
                break
        is_vo = m.index_a >= len(sel)
        cur.vo_index = m.index_b[is_vo].astype(np.int64)
        cur.vo_in_world = vo_in_world[m.index_a[is_vo] - len(sel)]
        m = m.subset(~is_vo)
        lm_matches = search_lines_by_projection(
            cur.features.lines,
            lgeometry,
            ldesc,
            predicted,
            self.camera,
            c.line_radius_px,
            config=c.features.matching,
        )
        with_depth = self._depth is not None and len(self._depth) > 0
        if len(m) + len(lm_matches) < c.min_motion_matches and not with_depth:
            return False
        cur.point_lm[m.index_b] = lms[m.index_a]
        cur.line_lm[lm_matches.index_b] = llms[lm_matches.index_a]
        n_p, n_l = self._optimise(cur, predicted)
        if n_p + n_l >= c.min_pose_inliers and len(m) + len(lm_matches) >= c.min_motion_matches:
            return True
        # Few features: the motion model's pose aligned to the keyframes' depth (with the lines
        # and points it matched) is kept when the combined problem is well determined.
        accepted = (
            with_depth
            and cur.solve_stats.get("min_eigenvalue", 0.0) >= c.lost_min_eigenvalue
            and self._depth_supported(cur)
        )
        if accepted:
            logger.debug(
                "frame %d: tracked by depth alignment (%d point, %d line inliers)", cur.index, n_p, n_l
            )
        return accepted

    def _search_points(
        self,
        points: PointFeatures,
        points_in_world: np.ndarray,
        descriptors: np.ndarray,
        cam_from_world: np.ndarray,
        radius_px: float,
        landmark_octave: np.ndarray,
        scale_factors: np.ndarray,
        landmark_angle_deg: np.ndarray | None = None,
    ) -> Matches:
        """:func:`~mgslam.tracking.projection_search.search_landmarks` with this tracker's camera."""
        return search_landmarks(
            self.camera, self.config, points, points_in_world, descriptors, cam_from_world, radius_px,
            landmark_octave=landmark_octave, scale_factors=scale_factors,
            landmark_angle_deg=landmark_angle_deg,
        )  # fmt: skip

    def _vo_candidates(self, last: _Current) -> np.ndarray:
        """Up to ``config.vo_points`` unmapped keypoints of the last frame with depth, closest first."""
        pts = last.features.points
        cand = np.flatnonzero((last.point_lm < 0) & pts.has_depth & (pts.depth_m < self.config.max_depth_m))
        return cand[np.argsort(pts.depth_m[cand], kind="stable")][: self.config.vo_points]

    def _track_reference_keyframe(self, cur: _Current) -> bool:
        c = self.config
        kf = self._ref_kf
        with self.map.lock:
            sel = np.flatnonzero(kf.point_lm >= 0)
            sel = sel[self.map.points.alive[kf.point_lm[sel]]]
            lsel = np.flatnonzero(kf.line_lm >= 0)
            lsel = lsel[self.map.lines.alive[kf.line_lm[lsel]]]
            lms, llms = kf.point_lm[sel].copy(), kf.line_lm[lsel].copy()
        kp = kf.features.points
        m = match_points(
            kp.descriptors[sel],
            cur.features.points.descriptors,
            angle_a_deg=kp.angle_deg[sel],
            angle_b_deg=cur.features.points.angle_deg,
            config=c.features.matching,
        )
        ml = match_lines(kf.features.lines.subset(lsel), cur.features.lines, config=c.features.matching)
        if len(m) + len(ml) < c.min_reference_matches:
            return False
        cur.point_lm[m.index_b] = lms[m.index_a]
        cur.line_lm[ml.index_b] = llms[ml.index_a]
        n_p, n_l = self._optimise(cur, self._last.cam_from_world)
        return n_p + n_l >= c.min_pose_inliers

    def _relocalise(self, cur: _Current) -> bool:
        """Points: EPnP against candidate keyframes, then pose optimisation; where that fails,
        depth: the combined alignment started at each keyframe nearest the last tracked pose."""
        c = self.config
        for kf in self._relocaliser.candidates(cur.features):
            found = self._relocaliser.pnp(kf, cur.features)
            if found is None:
                continue
            cur.clear_associations()
            cur.point_lm[found.keypoint_index] = found.landmark_id
            cur.line_lm[found.segment_index] = found.line_landmark_id
            n_p, _ = self._optimise(cur, found.cam_from_world, with_prior=False)
            if n_p >= c.min_reference_matches:
                self._ref_kf = kf
                return True
        return self._relocalise_depth(cur)

    def _relocalise_depth(self, cur: _Current) -> bool:
        if self._depth is None or self._last is None:
            return False
        with self.map.lock:
            poses = {k: self.map.keyframes[k].cam_from_world.copy() for k in self._depth.ids()}
            poses = {k: p for k, p in poses.items() if not self.map.keyframes[k].bad}
        for kf_id in self._depth.nearest(
            self._last.cam_from_world, poses, self.config.depth.target_keyframes
        ):
            cur.clear_associations()
            self._optimise(cur, poses[kf_id], with_prior=False)
            well_posed = cur.solve_stats.get("min_eigenvalue", 0.0) >= self.config.lost_min_eigenvalue
            if well_posed and self._depth_supported(cur, RELOCALISATION_DEPTH_FRACTION):
                self._ref_kf = self.map.keyframes[kf_id]
                return True
        return False

    def _local_keyframes(self, cur: _Current) -> list[Keyframe]:
        """Keyframes observing the current landmarks, then their best covisible neighbours."""
        c = self.config
        counts: dict[int, int] = {}
        with self.map.lock:
            for kind, lms in ((POINT, cur.point_lm), (LINE, cur.line_lm)):
                table = self.map.table(kind)
                for lm in lms[lms >= 0]:
                    for k in table.observations[lm]:
                        counts[k] = counts.get(k, 0) + 1
            ordered = [k for k, _ in sorted(counts.items(), key=lambda kv: (-kv[1], -kv[0]))]
            ordered = [k for k in ordered if not self.map.keyframes[k].bad][: c.local_keyframes]
            local = list(ordered)
            seen = set(local)
            for k in ordered:
                if len(local) >= c.local_keyframes:
                    break
                for n in self.map.keyframes[k].best_covisible(c.covisible_per_keyframe):
                    if n not in seen and not self.map.keyframes[n].bad:
                        seen.add(n)
                        local.append(n)
            if ordered:
                best = self.map.keyframes[ordered[0]]
                self._ref_kf = best
            return [self.map.keyframes[k] for k in local]

    def _track_local_map(self, cur: _Current, radius_px: float) -> tuple[int, int]:
        c = self.config
        local = self._local_keyframes(cur)
        centre = invert(cur.cam_from_world)[:3, 3]
        scale_factors = cur.features.point_scale_factors.astype(np.float64)
        with self.map.lock:
            table = self.map.points
            lms = np.unique(
                np.concatenate([k.point_lm[k.point_lm >= 0] for k in local] + [np.zeros(0, np.int64)])
            )
            lms = lms[table.alive[lms]]
            lms = np.setdiff1d(lms, cur.point_lm[cur.point_lm >= 0], assume_unique=True)
            geometry = table.geometry[lms].copy()
            desc = table.descriptors[lms].copy()
            max_d = table.max_distance_m[lms].copy()
            normal = table.normal[lms].copy()
            ltable = self.map.lines
            llms = np.unique(
                np.concatenate([k.line_lm[k.line_lm >= 0] for k in local] + [np.zeros(0, np.int64)])
            )
            llms = llms[ltable.alive[llms]]
            llms = np.setdiff1d(llms, cur.line_lm[cur.line_lm >= 0], assume_unique=True)
            lgeometry = ltable.geometry[llms].copy()
            ldesc = ltable.descriptors[llms].copy()
        # Points: frustum, scale-invariance range and viewing angle (ORB-SLAM isInFrustum).
        uv, z = project_points(geometry, cur.cam_from_world, self.camera)
        offset = geometry - centre
        dist = np.linalg.norm(offset, axis=1)
        min_d = max_d / scale_factors[-1]
        view_cos = np.sum(offset * normal, axis=1) / np.maximum(dist, 1e-9)
        visible = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] <= self.camera.width - 1) & (uv[:, 1] >= 0)
        visible &= (uv[:, 1] <= self.camera.height - 1) & (dist >= 0.8 * min_d) & (dist <= 1.2 * max_d)
        visible &= view_cos >= 0.5
        vis = np.flatnonzero(visible)
        # Lines: visible when both endpoints are in front and the midpoint is in the image.
        (luv0, lz0), (luv1, lz1) = (
            project_points(lgeometry[:, :3], cur.cam_from_world, self.camera),
            project_points(lgeometry[:, 3:], cur.cam_from_world, self.camera),
        )
        lmid = 0.5 * (luv0 + luv1)
        lvisible = (lz0 > 0) & (lz1 > 0) & (lmid[:, 0] >= 0) & (lmid[:, 0] <= self.camera.width - 1)
        lvisible &= (lmid[:, 1] >= 0) & (lmid[:, 1] <= self.camera.height - 1)
        with self.map.lock:
            table.n_visible[lms[vis]] += 1
            table.n_visible[cur.point_lm[cur.point_lm >= 0]] += 1
            ltable.n_visible[llms[lvisible]] += 1
            ltable.n_visible[cur.line_lm[cur.line_lm >= 0]] += 1
        octave = np.ceil(
            np.log(np.maximum(max_d[vis], 1e-9) / np.maximum(dist[vis], 1e-9)) / np.log(scale_factors[1])
        )
        octave = np.clip(octave, 0, len(scale_factors) - 1).astype(np.int32)
        m = self._search_points(
            cur.features.points,
            geometry[vis],
            desc[vis],
            cur.cam_from_world,
            radius_px,
            octave,
            cur.features.point_scale_factors,
        )
        free = cur.point_lm[m.index_b] < 0
        cur.point_lm[m.index_b[free]] = lms[vis[m.index_a[free]]]
        keep = cur.point_lm[cur.vo_index] < 0  # a landmark replaces a temporary point
        cur.vo_index, cur.vo_in_world = cur.vo_index[keep], cur.vo_in_world[keep]
        if lvisible.any():
            ml = search_lines_by_projection(
                cur.features.lines,
                lgeometry[lvisible],
                ldesc[lvisible],
                cur.cam_from_world,
                self.camera,
                c.line_radius_px,
                config=c.features.matching,
            )
            lfree = cur.line_lm[ml.index_b] < 0
            cur.line_lm[ml.index_b[lfree]] = llms[np.flatnonzero(lvisible)[ml.index_a[lfree]]]
        n_p, n_l = self._optimise(cur, cur.cam_from_world)
        with self.map.lock:
            table.n_found[cur.point_lm[cur.point_lm >= 0]] += 1
            ltable.n_found[cur.line_lm[cur.line_lm >= 0]] += 1
        return n_p, n_l


def _tracked_points_px(cur: _Current) -> np.ndarray:
    """M×2 float32 pixels of the current frame's keypoints matched to map points."""
    return cur.features.points.keypoints_px[cur.point_lm >= 0].astype(np.float32, copy=False)
