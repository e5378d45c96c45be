"""Relocalisation after tracking is lost: which keyframes to try, and a coarse pose against one.

Two ways in, tried in this order by the tracker:

- points: ORB descriptor matching against a candidate keyframe's landmarks, then EPnP-RANSAC
  (ORB-SLAM2 without the bag of words; candidates in round-robin, newest first);
- depth (where points are scarce): the keyframes nearest the last tracked pose, each pose tried
  as the start of the combined point + line + depth alignment.

:meth:`Relocaliser.candidates` is the seam for place recognition ([loop]): a recogniser can
rank the keyframes instead of the round-robin.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from mgslam.config.tracking import TrackingConfig
from mgslam.features import PointFeatures, match_points
from mgslam.tracking.map import Keyframe, Map
from mgslam.types import Camera

#: EPnP-RANSAC settings (ORB-SLAM2's PnPsolver uses similar ones).
PNP_ITERATIONS = 200
PNP_REPROJECTION_PX = 5.0
PNP_CONFIDENCE = 0.99


@dataclass(frozen=True)
class PnPCandidate:
    """A coarse pose from one keyframe: ``cam_from_world`` 4×4 and the inlier matches
    (keypoint index of the frame, landmark id)."""

    keyframe: Keyframe
    cam_from_world: np.ndarray
    keypoint_index: np.ndarray
    landmark_id: np.ndarray


class Relocaliser:
    """Keyframe candidates and EPnP poses for a lost frame."""

    def __init__(self, world_map: Map, camera: Camera, config: TrackingConfig) -> None:
        self.map = world_map
        self.camera = camera
        self.config = config
        self._cursor = 0

    def candidates(self) -> list[Keyframe]:
        """Up to ``relocalisation_candidates`` live keyframes, newest first, continuing where the
        last call stopped (so that a long loss eventually tries every keyframe)."""
        kfs = sorted(self.map.live_keyframes(), key=lambda k: -k.id)
        if not kfs:
            return []
        n = min(self.config.relocalisation_candidates, len(kfs))
        start = self._cursor % len(kfs)
        self._cursor += n
        return (kfs + kfs)[start : start + n]

    def pnp(self, kf: Keyframe, points: PointFeatures) -> PnPCandidate | None:
        """Descriptor matches to ``kf``'s live landmarks, then EPnP-RANSAC; None when too few."""
        c = self.config
        with self.map.lock:
            sel = np.flatnonzero(kf.point_lm >= 0)
            sel = sel[self.map.points.alive[kf.point_lm[sel]]]
            lms = kf.point_lm[sel].copy()
            geometry = self.map.points.geometry[lms].copy()
        kp = kf.features.points
        m = match_points(
            kp.descriptors[sel],
            points.descriptors,
            angle_a_deg=kp.angle_deg[sel],
            angle_b_deg=points.angle_deg,
            config=c.features.matching,
        )
        if len(m) < c.min_reference_matches:
            return None
        ok, rvec, tvec, inliers = cv2.solvePnPRansac(
            geometry[m.index_a],
            points.keypoints_px[m.index_b].astype(np.float64),
            self.camera.K,
            None,
            iterationsCount=PNP_ITERATIONS,
            reprojectionError=PNP_REPROJECTION_PX,
            confidence=PNP_CONFIDENCE,
            flags=cv2.SOLVEPNP_EPNP,
        )
        if not ok or inliers is None or len(inliers) < c.min_pose_inliers:
            return None
        inliers = inliers.reshape(-1)
        pose = np.eye(4)
        pose[:3, :3] = cv2.Rodrigues(rvec)[0]
        pose[:3, 3] = tvec.reshape(3)
        return PnPCandidate(kf, pose, m.index_b[inliers], lms[m.index_a[inliers]])
