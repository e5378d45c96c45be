"""Relocalisation after tracking is lost: which keyframes to try, and a coarse pose against one.

Two ways in, tried in this order by the tracker:

- points (ORB-SLAM2): the keyframe database proposes the keyframes whose bag of words resembles
  the lost frame's (:class:`~mgslam.tracking.place_recognition.PlaceRecognition`); ORB descriptor
  matching against each one's landmarks, then EPnP-RANSAC (``cv2.solvePnPRansac``) gives a coarse
  pose and its inliers, and the tracker refines it with the point + line pose optimisation (the
  candidate's line landmarks matched by descriptor join the points);
- depth (where points are scarce): the keyframes nearest the last tracked pose, each pose tried
  as the start of the combined point + line + depth alignment.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from mgslam.config.tracking import TrackingConfig
from mgslam.features import FrameFeatures, match_lines, match_points
from mgslam.tracking.map import Keyframe, Map
from mgslam.tracking.place_recognition import PlaceRecognition
from mgslam.types import Camera

#: EPnP-RANSAC settings (ORB-SLAM2's PnPsolver uses similar ones).
PNP_ITERATIONS = 200
PNP_REPROJECTION_PX = 5.0
PNP_CONFIDENCE = 0.99


@dataclass(frozen=True)
class PnPCandidate:
    """A coarse pose from one keyframe: ``cam_from_world`` 4×4, the EPnP inlier matches (keypoint
    index of the frame, point landmark id) and the descriptor matches of the keyframe's line
    landmarks (segment index of the frame, line landmark id) for the pose optimisation."""

    keyframe: Keyframe
    cam_from_world: np.ndarray
    keypoint_index: np.ndarray
    landmark_id: np.ndarray
    segment_index: np.ndarray
    line_landmark_id: np.ndarray


class Relocaliser:
    """Keyframe candidates and EPnP poses for a lost frame.

    Args:
        world_map: the tracker's map; camera: the frames' intrinsics; config: the tracker's
        settings (``relocalisation_candidates`` keyframes are tried per frame).
        places: the keyframe database the candidates come from.
    """

    def __init__(
        self, world_map: Map, camera: Camera, config: TrackingConfig, places: PlaceRecognition
    ) -> None:
        self.map = world_map
        self.camera = camera
        self.config = config
        self.places = places

    def candidates(self, features: FrameFeatures) -> list[Keyframe]:
        """Up to ``relocalisation_candidates`` live keyframes whose bag of words resembles the lost
        frame's, best covisibility group first (empty when no keyframe shares a word)."""
        bow = self.places.bow(features.points.descriptors)
        return self.places.relocalisation_candidates(bow, self.config.relocalisation_candidates)

    def pnp(self, kf: Keyframe, features: FrameFeatures) -> PnPCandidate | None:
        """Descriptor matches to ``kf``'s live landmarks, then EPnP-RANSAC; None when too few."""
        c = self.config
        points = features.points
        with self.map.lock:
            sel = np.flatnonzero(kf.point_lm >= 0)
            sel = sel[self.map.points.alive[kf.point_lm[sel]]]
            lms = kf.point_lm[sel].copy()
            geometry = self.map.points.geometry[lms].copy()
            lsel = np.flatnonzero(kf.line_lm >= 0)
            lsel = lsel[self.map.lines.alive[kf.line_lm[lsel]]]
            llms = kf.line_lm[lsel].copy()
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
        ml = match_lines(kf.features.lines.subset(lsel), features.lines, config=c.features.matching)
        return PnPCandidate(
            kf, pose, m.index_b[inliers], lms[m.index_a[inliers]], ml.index_b, llms[ml.index_a]
        )
