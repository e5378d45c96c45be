"""The live viewer's current frame: resized, tracked points and line segments drawn at their pixels."""

import numpy as np

from mgslam.viewer.overlay import LINE_RGB, POINT_RGB, tracking_overlay


def test_points_and_lines_are_drawn_where_they_are_after_resizing():
    rgb = np.zeros((100, 200, 3), np.uint8)
    segment = np.array([[0.0, 90.0, 198.0, 90.0]])
    image = tracking_overlay(rgb, np.array([[100.0, 50.0]]), segment, width_px=100)
    assert image.shape == (50, 100, 3)
    # the point (100, 50) lands at (50, 25), drawn as a circle of radius 2 px
    assert np.abs(image[25, 52].astype(int) - POINT_RGB).max() < 80
    assert image[25, 50].max() == 0  # the circle is hollow
    # the segment y = 90 px -> y = 45 px, x from 0 to 99
    row = image[45, 5:95]
    assert (np.abs(row.astype(int) - LINE_RGB).max(axis=1) < 80).mean() > 0.9
    assert image[10:20, 10:20].max() == 0
    assert rgb.max() == 0  # the input is not modified


def test_small_images_are_not_enlarged_and_none_is_nothing():
    rgb = np.full((30, 40, 3), 7, np.uint8)
    image = tracking_overlay(rgb, None, np.zeros((0, 4)), width_px=320)
    assert image.shape == rgb.shape and image is not rgb
    np.testing.assert_array_equal(image, rgb)
