"""The first keyframe that saw each Gaussian (the time slider of mgslam view)."""

import numpy as np
from scipy.spatial.transform import Rotation

from mgslam.geometry import make_transform
from mgslam.types import Camera
from mgslam.viewer.timeline import first_seen_keyframe

CAMERA = Camera(100.0, 100.0, 49.5, 39.5, 100, 80)
LOOK_PLUS_Z = np.eye(4)
LOOK_MINUS_Z = make_transform(Rotation.from_euler("y", 180, degrees=True).as_matrix(), np.zeros(3))


def test_points_go_to_the_first_keyframe_that_sees_them():
    points = np.array([
        [0.0, 0.0, 2.0],    # in front of keyframe 0
        [0.0, 0.0, -2.0],   # behind keyframe 0, in front of keyframe 1
        [1.5, 0.0, 2.0],    # in front of keyframe 0 but outside its image (u = 124.5 px)
        [0.0, 0.0, 9.0],    # in front, but beyond the 8 m range
        [0.3, 0.2, 1.0],    # u = 79.5, v = 59.5: inside keyframe 0's image
    ])
    first = first_seen_keyframe(points, np.stack([LOOK_PLUS_Z, LOOK_MINUS_Z, LOOK_PLUS_Z]), CAMERA)
    # unseen points appear with the last keyframe (index 2)
    np.testing.assert_array_equal(first, [0, 1, 2, 2, 0])


def test_image_border_is_half_a_pixel_outside_the_pixel_centres():
    z = 1.0
    inside = (CAMERA.width - 0.51 - CAMERA.cx) / CAMERA.fx * z
    outside = (CAMERA.width - 0.49 - CAMERA.cx) / CAMERA.fx * z
    points = np.array([[inside, 0, z], [outside, 0, z]])
    first = first_seen_keyframe(points, np.stack([LOOK_PLUS_Z, LOOK_MINUS_Z]), CAMERA)
    np.testing.assert_array_equal(first, [0, 1])


def test_without_camera_or_keyframes_everything_is_first():
    points = np.random.default_rng(0).normal(size=(20, 3))
    np.testing.assert_array_equal(first_seen_keyframe(points, np.stack([LOOK_PLUS_Z]), None), np.zeros(20))
    np.testing.assert_array_equal(first_seen_keyframe(points, np.zeros((0, 4, 4)), CAMERA), np.zeros(20))
