"""Feature containers: structure-of-arrays numpy dataclasses with documented shapes.

All pixel coordinates are full-resolution (pyramid level 0) image pixels, pixel centres at integer
coordinates; 3D quantities are in the OpenCV camera frame of the frame they were extracted from, in
metres. Row ``i`` of every array of one container describes the same feature.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from mgslam.errors import MgslamError


class FeatureInputError(MgslamError):
    """The image, depth map or arrays given to feature extraction or matching are unusable."""


@dataclass
class PointFeatures:
    """N ORB keypoints.

    Attributes:
        keypoints_px: N×2 float32 (x, y) level-0 pixels.
        octave: N int32 pyramid level the keypoint was detected on (0 = full resolution).
        response: N float32 FAST score.
        angle_deg: N float32 orientation (intensity centroid), degrees in [0, 360).
        descriptors: N×32 uint8 rotated-BRIEF (ORB) descriptors.
        depth_m: N float32 depth at the keypoint, 0 = none (invalid, out of range or on a discontinuity).
        points_in_cam: N×3 float32 back-projected points, zeros where ``depth_m`` is 0.
    """

    keypoints_px: np.ndarray
    octave: np.ndarray
    response: np.ndarray
    angle_deg: np.ndarray
    descriptors: np.ndarray
    depth_m: np.ndarray
    points_in_cam: np.ndarray

    def __len__(self) -> int:
        return int(self.keypoints_px.shape[0])

    @property
    def has_depth(self) -> np.ndarray:
        """N bool: the keypoint has a valid 3D point."""
        return self.depth_m > 0

    @classmethod
    def empty(cls) -> PointFeatures:
        return cls(
            keypoints_px=np.zeros((0, 2), np.float32),
            octave=np.zeros(0, np.int32),
            response=np.zeros(0, np.float32),
            angle_deg=np.zeros(0, np.float32),
            descriptors=np.zeros((0, 32), np.uint8),
            depth_m=np.zeros(0, np.float32),
            points_in_cam=np.zeros((0, 3), np.float32),
        )

    def subset(self, index: np.ndarray) -> PointFeatures:
        """The features at ``index`` (bool mask or integer indices), same order."""
        return PointFeatures(**{f.name: getattr(self, f.name)[index] for f in fields(self)})


@dataclass
class LineFeatures:
    """M line segments.

    Attributes:
        endpoints_px: M×4 float32 (x0, y0, x1, y1) level-0 pixels.
        octave: M int32 line octave the segment was detected on (scale ``LineConfig.scale_factor**octave``).
        descriptors: M×32 uint8 LBD descriptors.
        endpoints_in_cam: M×6 float32 3D endpoints (X0 Y0 Z0 X1 Y1 Z1) in metres, the back-projection
            of ``endpoints_px`` onto the robustly fitted 3D line; zeros where ``valid_3d`` is False.
        valid_3d: M bool: the segment got a 3D line from depth.
        endpoint_sigma_m: M×2 float32 standard deviation (m) of each 3D endpoint from the fit residuals
            and the depth noise model; 0 where ``valid_3d`` is False.
        inlier_ratio: M float32 fraction of depth samples along the segment that support the 3D line.
    """

    endpoints_px: np.ndarray
    octave: np.ndarray
    descriptors: np.ndarray
    endpoints_in_cam: np.ndarray
    valid_3d: np.ndarray
    endpoint_sigma_m: np.ndarray
    inlier_ratio: np.ndarray

    def __len__(self) -> int:
        return int(self.endpoints_px.shape[0])

    @property
    def length_px(self) -> np.ndarray:
        """M float32 segment lengths in level-0 pixels."""
        d = self.endpoints_px[:, 2:4] - self.endpoints_px[:, 0:2]
        return np.hypot(d[:, 0], d[:, 1]).astype(np.float32)

    @classmethod
    def empty(cls) -> LineFeatures:
        return cls.from_segments(
            np.zeros((0, 4), np.float32), np.zeros(0, np.int32), np.zeros((0, 32), np.uint8)
        )

    @classmethod
    def from_segments(
        cls, endpoints_px: np.ndarray, octave: np.ndarray, descriptors: np.ndarray
    ) -> LineFeatures:
        """Segments without 3D yet (``valid_3d`` all False)."""
        m = int(endpoints_px.shape[0])
        return cls(
            endpoints_px=np.ascontiguousarray(endpoints_px, np.float32).reshape(m, 4),
            octave=np.ascontiguousarray(octave, np.int32).reshape(m),
            descriptors=np.ascontiguousarray(descriptors, np.uint8).reshape(m, 32),
            endpoints_in_cam=np.zeros((m, 6), np.float32),
            valid_3d=np.zeros(m, bool),
            endpoint_sigma_m=np.zeros((m, 2), np.float32),
            inlier_ratio=np.zeros(m, np.float32),
        )

    def subset(self, index: np.ndarray) -> LineFeatures:
        """The segments at ``index`` (bool mask or integer indices), same order."""
        return LineFeatures(**{f.name: getattr(self, f.name)[index] for f in fields(self)})


@dataclass
class FrameFeatures:
    """Points and lines of one RGB-D frame.

    Attributes:
        points: the ORB keypoints.
        lines: the fused line segments (empty when lines are disabled).
        width, height: image size in pixels.
        point_scale_factors: per ORB level, the level-0 / level pixel ratio (``scale_factor**level``);
            the detection noise of a level-``o`` keypoint is ``point_scale_factors[o]`` pixels (1 σ).
        line_scale_factors: the same for line octaves.
        timings_ms: wall-clock ms per stage (``points``, ``point_depth``, ``line_detect``,
            ``line_fusion`` (with selection), ``line_describe``, ``line_depth``, ``total``), CPU ms
            per thread share (``points_cpu``: ORB + point depth; ``lines_2d_cpu``: detection to LBD;
            ``line_depth_cpu``) and ``n_raw_lines`` (segments before fusion).
    """

    points: PointFeatures
    lines: LineFeatures
    width: int
    height: int
    point_scale_factors: np.ndarray
    line_scale_factors: np.ndarray
    timings_ms: dict


@dataclass
class Matches:
    """K correspondences between two feature sets ``a`` and ``b``.

    Attributes:
        index_a: K int32 row in set ``a`` (for projection search: the landmark index).
        index_b: K int32 row in set ``b`` (for projection search: the feature of the current frame).
        distance: K int32 Hamming distance of the two descriptors (0..256).
    """

    index_a: np.ndarray
    index_b: np.ndarray
    distance: np.ndarray

    def __len__(self) -> int:
        return int(self.index_a.shape[0])

    @classmethod
    def empty(cls) -> Matches:
        return cls(np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0, np.int32))

    def subset(self, index: np.ndarray) -> Matches:
        return Matches(self.index_a[index], self.index_b[index], self.distance[index])
