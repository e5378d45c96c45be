"""Loop closing after each keyframe's local mapping (ORB-SLAM2's LoopClosing, SE(3) for RGB-D).

For a new keyframe ``q``:

1. its spanning-tree parent is recorded (the older keyframe it shares most landmarks with);
2. detection: the keyframe database's loop candidates (:meth:`PlaceRecognition.loop_candidates`)
   must be covisibility-consistent over ``consistent_detections`` keyframes in a row
   (:class:`~mgslam.tracking.loop_consistency.LoopConsistency`);
3. verification: ORB matches between ``q`` and a candidate ``c``, both back-projected with their
   depth, give ``c_from_q`` by RANSAC + Umeyama without scale
   (:func:`~mgslam.tracking.loop_verification.verify_loop_candidate`); the landmarks of ``c`` and
   its covisible keyframes, projected into ``q`` at the corrected pose, must match at least
   ``min_projected_matches`` keypoints;
4. correction: the essential graph (spanning tree, earlier loops, strong covisibility edges) is
   optimised with the loop edge by the native SE(3) pose-graph solver
   (:func:`~mgslam.tracking.essential_graph.close_loop`); keyframe poses are replaced, every
   landmark moves rigidly with its reference keyframe (the one that created it), and the
   candidate side's landmarks seen again from ``q``'s neighbourhood replace their duplicates
   (fusion), so that the covisibility graph joins the two ends of the loop.

The caller (local mapping) runs :meth:`LoopCloser.process` after the keyframe's local bundle
adjustment: synchronously offline (deterministic runs, resume by replay), on the local-mapping
thread otherwise (tracking never waits for it). :meth:`LoopCloser.pop_corrections` tells the
tracker how the world moved under its last frame.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from mgslam.config.loop import LoopConfig
from mgslam.config.tracking import TrackingConfig
from mgslam.features import Matches, match_points
from mgslam.geometry import invert
from mgslam.tracking.essential_graph import close_loop, correct_points, essential_graph_edges
from mgslam.tracking.landmarks import LandmarkTable
from mgslam.tracking.loop_consistency import LoopConsistency
from mgslam.tracking.loop_verification import verify_loop_candidate
from mgslam.tracking.map import LINE, POINT, Keyframe, Map
from mgslam.tracking.place_recognition import PlaceRecognition
from mgslam.tracking.projection_search import search_landmarks
from mgslam.types import Camera
from mgslam.utils import StageTimer

logger = logging.getLogger(__name__)

#: Search radius (pixels) of the candidate side's landmarks projected into the query's neighbourhood.
PROJECTION_RADIUS_PX = 8.0


@dataclass(frozen=True)
class LoopEvent:
    """A closed loop: the query and candidate keyframe ids, the verified ``candidate_from_query``
    (4×4), its 3D-3D inliers, the projection matches, and the pose graph's cost before and after."""

    query_id: int
    candidate_id: int
    candidate_from_query: np.ndarray
    n_inliers: int
    n_projected: int
    initial_cost: float
    final_cost: float


@dataclass(frozen=True)
class _Verified:
    candidate: Keyframe
    candidate_from_query: np.ndarray
    n_inliers: int
    landmarks: np.ndarray  # the candidate side's point landmarks (ids) the search used
    n_projected: int


class LoopCloser:
    """Detects, verifies and corrects loops on the tracker's map; see the module docstring.

    Args:
        world_map: the map; camera: the frames' intrinsics.
        places: the keyframe database (the tracker adds every keyframe to it).
        config: loop settings (``enabled`` False: parents are recorded, no loop is searched).
        tracking: the tracker's settings (descriptor matching, projection search).
    """

    def __init__(
        self,
        world_map: Map,
        camera: Camera,
        places: PlaceRecognition,
        config: LoopConfig,
        tracking: TrackingConfig,
    ) -> None:
        self.map = world_map
        self.camera = camera
        self.places = places
        self.config = config
        self.tracking = tracking
        self.timer = StageTimer()
        self.loops: list[LoopEvent] = []
        self._parent: dict[int, int | None] = {}
        self._consistency = LoopConsistency(config.candidates.consistent_detections)
        self._corrections: dict[int, np.ndarray] = {}

    # ---- public ----

    def process(self, kf: Keyframe) -> dict[int, np.ndarray]:
        """One keyframe after its local mapping; returns ``{kf_id: world_from_cam}`` of every keyframe
        a loop correction moved (empty when no loop was closed)."""
        self.record_parent(kf)
        if not self.config.enabled or kf.bad:
            return {}
        with self.timer.stage("detect"):
            candidates = self.places.loop_candidates(kf)
            with self.map.lock:
                accepted = self._consistency.update(
                    [c.id for c in candidates], lambda k: tuple(self.map.keyframes[k].covisible)
                )
        for cand_id in accepted:
            with self.timer.stage("verify"):
                verified = self._verify(kf, self.map.keyframes[cand_id])
            if verified is not None:
                with self.timer.stage("correct"):
                    return self._correct(kf, verified)
        return {}

    def record_parent(self, kf: Keyframe) -> None:
        """Records ``kf``'s spanning-tree parent: the older keyframe it shares most landmarks with."""
        with self.map.lock:
            older = {k: n for k, n in kf.covisible.items() if k < kf.id}
            self._parent[kf.id] = min(older, key=lambda k: (-older[k], k)) if older else None

    def pop_corrections(self) -> dict[int, np.ndarray]:
        """``{kf_id: world_new_from_world_old}`` (4×4) of the keyframes moved since the last call."""
        with self.map.lock:
            out, self._corrections = self._corrections, {}
        return out

    # ---- verification ----

    def _verify(self, kf: Keyframe, cand: Keyframe) -> _Verified | None:
        c = self.tracking
        qp, cp = kf.features.points, cand.features.points
        with self.map.lock:
            if cand.bad:
                return None
            q_sel = np.flatnonzero(qp.has_depth)
            c_sel = np.flatnonzero(cp.has_depth & (cand.point_lm >= 0))
            group = [cand.id, *cand.best_covisible(self.config.candidates.group_size)]
            lms = np.unique(
                np.concatenate(
                    [self.map.keyframes[k].point_lm for k in group if not self.map.keyframes[k].bad]
                )
            )
            lms = lms[lms >= 0]
            lms = lms[self.map.points.alive[lms]]
            geometry = self.map.points.geometry[lms].copy()
            descriptors = self.map.points.descriptors[lms].copy()
            world_from_cand = cand.world_from_cam
        m = match_points(
            cp.descriptors[c_sel],
            qp.descriptors[q_sel],
            angle_a_deg=cp.angle_deg[c_sel],
            angle_b_deg=qp.angle_deg[q_sel],
            config=c.features.matching,
        )
        if len(m) < self.config.verification.min_inliers:
            return None
        check = verify_loop_candidate(
            qp.points_in_cam[q_sel[m.index_b]], cp.points_in_cam[c_sel[m.index_a]], self.config.verification
        )
        if not check.accepted:
            logger.debug("loop %d -> %d rejected: %d 3D-3D inliers", kf.id, cand.id, check.n_inliers)
            return None
        query_from_world = invert(world_from_cand @ check.candidate_from_query)
        found = self._search(kf, query_from_world, geometry, descriptors)
        if len(found) < self.config.min_projected_matches:
            logger.debug("loop %d -> %d rejected: %d projection matches", kf.id, cand.id, len(found))
            return None
        return _Verified(cand, check.candidate_from_query, check.n_inliers, lms, len(found))

    def _search(
        self, kf: Keyframe, cam_from_world: np.ndarray, geometry: np.ndarray, descriptors: np.ndarray
    ) -> Matches:
        """``geometry``'s landmarks (``index_a``) matched by projection to ``kf``'s keypoints
        (``index_b``) at ``cam_from_world``, any octave."""
        return search_landmarks(
            self.camera, self.tracking, kf.features.points, geometry, descriptors, cam_from_world,
            PROJECTION_RADIUS_PX,
        )  # fmt: skip

    # ---- correction ----

    def _graph(self) -> tuple[dict[int, np.ndarray], dict[int, int | None], dict[tuple[int, int], int]]:
        """Poses, spanning-tree parents (culled ones skipped) and covisibility weights of the live
        keyframes that local mapping has seen (map lock held)."""
        nodes = {k for k in self._parent if not self.map.keyframes[k].bad}
        poses = {k: self.map.keyframes[k].world_from_cam for k in nodes}
        parent_of: dict[int, int | None] = {}
        for k in nodes:
            p = self._parent[k]
            while p is not None and p not in nodes:
                p = self._parent.get(p)
            parent_of[k] = p
        weights = {
            (a, b): n
            for a in nodes
            for b, n in self.map.keyframes[a].covisible.items()
            if b in nodes and a < b
        }
        return poses, parent_of, weights

    def _correct(self, kf: Keyframe, loop: _Verified) -> dict[int, np.ndarray]:
        cand = loop.candidate
        with self.map.lock:
            old, parent_of, weights = self._graph()
            edges = essential_graph_edges(
                parent_of,
                weights,
                loop_edges=self._loop_edges(),
                min_covisibility_weight=self.config.min_covisibility_weight,
            )
            root = min(old)
            result = close_loop(
                old,
                edges,
                kf.id,
                cand.id,
                loop.candidate_from_query,
                query_group=[k for k in kf.covisible if k in old],
                fixed=[root] if root != cand.id else [],
                config=self.config.pose_graph,
            )
            new = dict(result.world_from_cam)
            # Keyframes local mapping has not reached yet (realtime) move with the query.
            delta_q = new[kf.id] @ invert(old[kf.id])
            for other in self.map.live_keyframes():
                if other.id not in new:
                    old[other.id] = other.world_from_cam
                    new[other.id] = delta_q @ old[other.id]
            for k, pose in new.items():
                self.map.keyframes[k].cam_from_world = invert(pose)
                self._corrections[k] = self._corrections.get(k, np.eye(4))
                self._corrections[k] = pose @ invert(old[k]) @ self._corrections[k]
            for kind in (POINT, LINE):
                self._move_landmarks(self.map.table(kind), old, new)
            self._fuse(kf, loop.landmarks)
            for k in {kf.id, cand.id, *kf.covisible, *cand.covisible}:
                if k in self.map.keyframes and not self.map.keyframes[k].bad:
                    self.map.update_covisibility(self.map.keyframes[k])
        self._consistency.reset()
        event = LoopEvent(
            kf.id,
            cand.id,
            loop.candidate_from_query,
            loop.n_inliers,
            loop.n_projected,
            result.stats.initial_cost,
            result.stats.final_cost,
        )
        self.loops.append(event)
        logger.info(
            "loop closed: keyframe %d -> %d (%d 3D-3D inliers, %d projection matches), pose graph of "
            "%d edges, cost %.3g -> %.3g",
            kf.id, cand.id, loop.n_inliers, loop.n_projected, len(result.edges),
            result.stats.initial_cost, result.stats.final_cost,
        )  # fmt: skip
        return new

    def _loop_edges(self) -> list[tuple[int, int]]:
        return [(e.candidate_id, e.query_id) for e in self.loops]

    def _move_landmarks(
        self, table: LandmarkTable, old: dict[int, np.ndarray], new: dict[int, np.ndarray]
    ) -> None:
        """Every live landmark moves rigidly with its reference keyframe (its creator, else its
        oldest live observer); map lock held."""
        ids = table.alive_ids()
        refs = table.first_kf[ids].copy()
        for i in np.flatnonzero(~np.isin(refs, list(new))):
            live = [k for k in table.observations[ids[i]] if k in new]
            refs[i] = min(live) if live else -1
        points = table.geometry[ids].reshape(-1, 3)
        per_point = np.repeat(refs, table.dim // 3)
        table.geometry[ids] = correct_points(points, per_point, old, new).reshape(len(ids), table.dim)

    def _fuse(self, kf: Keyframe, landmarks: np.ndarray) -> None:
        """The candidate side's ``landmarks`` projected into the query and its covisible keyframes
        (corrected poses): a matched keypoint without a landmark observes it, one with another
        landmark has a duplicate, replaced by the candidate side's (map lock held)."""
        table = self.map.points
        for k in [kf.id, *kf.best_covisible(self.config.candidates.group_size)]:
            target = self.map.keyframes[k]
            ids = landmarks[table.alive[landmarks]]
            if target.bad or len(ids) == 0:
                continue
            found = self._search(target, target.cam_from_world, table.geometry[ids], table.descriptors[ids])
            for lm_id, kp_i in zip(ids[found.index_a], found.index_b, strict=True):
                existing = int(target.point_lm[kp_i])
                if not table.alive[lm_id] or existing == lm_id:
                    continue
                if existing >= 0 and table.alive[existing]:
                    self.map.replace_landmark(POINT, existing, int(lm_id))
                elif k not in table.observations[lm_id]:
                    self.map.add_observation(POINT, int(lm_id), target, int(kp_i))
