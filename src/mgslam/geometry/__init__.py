"""L1: rigid transforms, quaternions, projection and alignment (numpy, float64)."""

from mgslam.geometry.alignment import Similarity, pose_alignment, umeyama_alignment
from mgslam.geometry.se3 import (
    exp_se3,
    invert,
    log_se3,
    make_transform,
    matrix_to_quat_xyzw,
    quat_xyzw_to_matrix,
    transform_points,
)

__all__ = [
    "Similarity",
    "exp_se3",
    "invert",
    "log_se3",
    "make_transform",
    "matrix_to_quat_xyzw",
    "pose_alignment",
    "quat_xyzw_to_matrix",
    "transform_points",
    "umeyama_alignment",
]
