"""L3: point and line features for tracking (MG-SLAM §III-A).

Public API (all pixel coordinates are level-0 image pixels; 3D in the frame's OpenCV camera frame,
metres; see :mod:`mgslam.features.types` for every array's shape):

Extraction
    ``Extractor(config: FeatureConfig | None)`` — reusable, owns a 2-thread pool; use per stream.
    ``Extractor.extract(rgb, depth_m, camera) -> FrameFeatures``;
    ``extract(rgb, depth_m, camera, config=None) -> FrameFeatures`` (one-shot).
    ``FrameFeatures.points: PointFeatures`` — ``keypoints_px`` N×2 float32, ``octave`` N int32,
    ``response`` N, ``angle_deg`` N, ``descriptors`` N×32 uint8, ``depth_m`` N (0 = none),
    ``points_in_cam`` N×3 float32. ``FrameFeatures.lines: LineFeatures`` — ``endpoints_px`` M×4,
    ``octave`` M, ``descriptors`` M×32 uint8, ``endpoints_in_cam`` M×6, ``valid_3d`` M bool,
    ``endpoint_sigma_m`` M×2, ``inlier_ratio`` M. ``point_scale_factors`` / ``line_scale_factors``
    give each octave's scale (level-ℓ detection noise is ``scale_factors[ℓ]`` px).

Matching (``Matches``: ``index_a``, ``index_b``, ``distance`` K int32 arrays)
    ``match_points(desc_a, desc_b, *, angle_a_deg=None, angle_b_deg=None, config=MatchingConfig())``
    ``match_lines(lines_a, lines_b, *, config=...)``
    ``search_points_by_projection(points, points_in_world, descriptors_world, cam_from_world,
    camera, radius_px, *, landmark_octave=None, octave_window=1, scale_factors=None,
    landmark_angle_deg=None, config=...)`` — ``index_a`` = landmark, ``index_b`` = keypoint.
    ``search_lines_by_projection(lines, endpoints_in_world, descriptors_world, cam_from_world,
    camera, radius_px, *, config=...)`` — ``index_a`` = landmark, ``index_b`` = segment.

Building blocks: ``fuse_segments`` (line fusion), ``associate_point_depth`` / ``lift_lines``
(depth association), ``hamming`` / ``hamming_matrix``.

Configuration: :class:`mgslam.config.features.FeatureConfig` (presets via ``feature_preset``).
Bad input raises :class:`FeatureInputError` (an ``MgslamError``) naming the problem.
"""

from mgslam.features.depth import associate_point_depth, lift_lines
from mgslam.features.extractor import Extractor, extract
from mgslam.features.fusion import fuse_segments
from mgslam.features.matching import (
    hamming,
    hamming_matrix,
    match_lines,
    match_points,
    project_points,
    search_lines_by_projection,
    search_points_by_projection,
)
from mgslam.features.types import FeatureInputError, FrameFeatures, LineFeatures, Matches, PointFeatures

__all__ = [
    "Extractor",
    "FeatureInputError",
    "FrameFeatures",
    "LineFeatures",
    "Matches",
    "PointFeatures",
    "associate_point_depth",
    "extract",
    "fuse_segments",
    "hamming",
    "hamming_matrix",
    "lift_lines",
    "match_lines",
    "match_points",
    "project_points",
    "search_lines_by_projection",
    "search_points_by_projection",
]
