"""The sparse map: keyframes, point and line landmarks, observations and the covisibility graph.

Every mutation happens under :attr:`Map.lock` (a re-entrant lock): the tracking thread adds
keyframes and new landmarks, the local-mapping thread adds observations, moves landmarks and
poses after bundle adjustment and culls. Readers that need a consistent view take the lock too.
"""

from __future__ import annotations

import threading
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from mgslam.features import FrameFeatures
from mgslam.geometry import invert
from mgslam.tracking.landmarks import LandmarkTable
from mgslam.tracking.observations import FrameObservations

POINT, LINE = "point", "line"

#: Landmarks shared by two keyframes for a covisibility edge (ORB-SLAM's threshold).
COVISIBILITY_MIN_SHARED = 15


@dataclass
class Keyframe:
    """A keyframe: its features, pose and which landmark each feature observes.

    Attributes:
        id: keyframe id (0, 1, ...; never reused).
        frame_index, timestamp: the frame it was made from (index in the stream, seconds).
        cam_from_world: 4×4 float64, updated by bundle adjustment.
        features: the frame's points and lines.
        obs: the measurement rows of its features (pose optimisation / BA residuals).
        point_lm, line_lm: N and M int64 landmark id per keypoint / segment, -1 = none.
        covisible: ``{kf_id: shared landmarks}`` (edges with >= 15 shared, or the best one).
        bad: True once culled.
        held: its features alone leave its pose undetermined (tracked by depth alignment): bundle
            adjustment, which has no depth term, holds it fixed (left free, a few points drag it
            centimetres along a plain wall and its depth map then disagrees with its neighbours').
    """

    id: int
    frame_index: int
    timestamp: float
    cam_from_world: np.ndarray
    features: FrameFeatures
    obs: FrameObservations
    point_lm: np.ndarray
    line_lm: np.ndarray
    covisible: dict[int, int] = field(default_factory=dict)
    bad: bool = False
    held: bool = False
    _tree: cKDTree | None = field(default=None, repr=False, compare=False)

    def keypoint_tree(self) -> cKDTree:
        """k-d tree of the keypoints (pixels), built on first use."""
        if self._tree is None:
            self._tree = cKDTree(self.features.points.keypoints_px.astype(np.float64))
        return self._tree

    @property
    def world_from_cam(self) -> np.ndarray:
        return invert(self.cam_from_world)

    @property
    def center_in_world(self) -> np.ndarray:
        return self.world_from_cam[:3, 3]

    def best_covisible(self, n: int) -> list[int]:
        """Up to ``n`` covisible keyframe ids, most shared landmarks first."""
        return [k for k, _ in sorted(self.covisible.items(), key=lambda kv: (-kv[1], kv[0]))[:n]]


class Map:
    """Keyframes and landmarks of one tracking session."""

    def __init__(self) -> None:
        self.lock = threading.RLock()
        self.points = LandmarkTable(3)
        self.lines = LandmarkTable(6)
        self.keyframes: dict[int, Keyframe] = {}
        self._next_kf_id = 0

    def table(self, kind: str) -> LandmarkTable:
        return self.points if kind == POINT else self.lines

    def new_keyframe_id(self) -> int:
        with self.lock:
            kf_id = self._next_kf_id
            self._next_kf_id += 1
            return kf_id

    def reserve_keyframe_ids(self, next_id: int) -> None:
        """New keyframes get ids from ``next_id`` on (after a saved map was loaded)."""
        with self.lock:
            self._next_kf_id = max(self._next_kf_id, int(next_id))

    def add_keyframe(self, kf: Keyframe) -> None:
        with self.lock:
            self.keyframes[kf.id] = kf

    def live_keyframes(self) -> list[Keyframe]:
        with self.lock:
            return [kf for kf in self.keyframes.values() if not kf.bad]

    # ---- observations ----

    def add_observation(self, kind: str, lm: int, kf: Keyframe, index: int) -> None:
        """Links feature ``index`` of ``kf`` to landmark ``lm`` (replacing an older link of it)."""
        with self.lock:
            table = self.table(kind)
            feature_lm = kf.point_lm if kind == POINT else kf.line_lm
            old = int(feature_lm[index])
            if old >= 0 and old != lm:
                table.unlink(old, kf.id)
            previous = table.observations[lm].get(kf.id)
            if previous is not None and previous != index:
                feature_lm[previous] = -1
            table.link(lm, kf.id, index)
            feature_lm[index] = lm

    def erase_observation(self, kind: str, lm: int, kf: Keyframe) -> None:
        with self.lock:
            table = self.table(kind)
            index = table.unlink(lm, kf.id)
            feature_lm = kf.point_lm if kind == POINT else kf.line_lm
            if index is not None and feature_lm[index] == lm:
                feature_lm[index] = -1

    def kill_landmark(self, kind: str, lm: int) -> None:
        with self.lock:
            table = self.table(kind)
            for kf_id, index in table.kill(lm).items():
                kf = self.keyframes.get(kf_id)
                if kf is None:
                    continue
                feature_lm = kf.point_lm if kind == POINT else kf.line_lm
                if feature_lm[index] == lm:
                    feature_lm[index] = -1

    def replace_landmark(self, kind: str, old: int, new: int) -> None:
        """Fuses duplicate ``old`` into ``new``: its observations move to ``new``, ``old`` dies."""
        with self.lock:
            table = self.table(kind)
            if old == new or not table.alive[old] or not table.alive[new]:
                return
            moved = table.kill(old)
            for kf_id, index in moved.items():
                kf = self.keyframes.get(kf_id)
                if kf is None:
                    continue
                feature_lm = kf.point_lm if kind == POINT else kf.line_lm
                if kf_id in table.observations[new]:
                    feature_lm[index] = -1
                else:
                    table.link(new, kf_id, index)
                    feature_lm[index] = new
            table.n_visible[new] += table.n_visible[old]
            table.n_found[new] += table.n_found[old]

    # ---- covisibility ----

    def update_covisibility(self, kf: Keyframe) -> None:
        """Recomputes the edges of ``kf`` from shared point and line landmarks (both directions)."""
        with self.lock:
            counts: Counter[int] = Counter()
            for kind, lms in ((POINT, kf.point_lm), (LINE, kf.line_lm)):
                table = self.table(kind)
                for lm in lms[lms >= 0]:
                    counts.update(table.observations[lm].keys())
            counts.pop(kf.id, None)
            for other in list(kf.covisible):
                if other not in counts and other in self.keyframes:
                    self.keyframes[other].covisible.pop(kf.id, None)
            edges = {
                k: n for k, n in counts.items() if n >= COVISIBILITY_MIN_SHARED and not self.keyframes[k].bad
            }
            if not edges and counts:
                best = max(
                    (k for k in counts if not self.keyframes[k].bad), key=lambda k: counts[k], default=None
                )
                if best is not None:
                    edges = {best: counts[best]}
            kf.covisible = edges
            for k, n in edges.items():
                self.keyframes[k].covisible[kf.id] = n

    def remove_keyframe(self, kf: Keyframe) -> None:
        """Culls ``kf``: unlinks its observations and covisibility edges (landmarks keep others)."""
        with self.lock:
            kf.bad = True
            for kind, lms in ((POINT, kf.point_lm), (LINE, kf.line_lm)):
                table = self.table(kind)
                for lm in lms[lms >= 0]:
                    table.unlink(lm, kf.id)
                    if table.n_obs[lm] == 0:
                        table.alive[lm] = False
            neighbours = list(kf.covisible)
            for k in neighbours:
                self.keyframes[k].covisible.pop(kf.id, None)
            kf.covisible = {}
            for k in neighbours:
                if not self.keyframes[k].bad:
                    self.update_covisibility(self.keyframes[k])
