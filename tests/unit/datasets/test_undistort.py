"""Undistortion on loading: straight lines become straight, depth stays registered to colour."""

import cv2
import numpy as np
import pytest
from tests.unit.datasets.writers import write_common, write_rgb

from mgslam.datasets import open_sequence
from mgslam.io.images import read_depth, read_rgb
from mgslam.types import Camera

DISTORTED = Camera(100.0, 100.0, 79.5, 59.5, 160, 120, (-0.25, 0.05, 0.0, 0.0, 0.0))


def line_image(camera: Camera) -> np.ndarray:
    """The image of the 3D line x = 0.6 z (z = 1 m, y in ±0.55 m) seen through ``camera``."""
    y = np.linspace(-0.55, 0.55, 400)
    points = np.stack([np.full_like(y, 0.6), y, np.ones_like(y)], -1)
    dist = np.zeros(5) if camera.distortion is None else np.array(camera.distortion)
    pixels, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), camera.K, dist)
    image = np.zeros((camera.height, camera.width, 3), np.uint8)
    cv2.polylines(image, [np.round(pixels * 16).astype(np.int32)], False, (255, 255, 255), 1, cv2.LINE_AA, 4)
    return image


def line_deviation_px(rgb: np.ndarray) -> tuple[float, float]:
    """(max distance of the per-row line centroids from their best straight line, mean column)."""
    grey = rgb[..., 0].astype(np.float64)
    rows = np.flatnonzero(grey.sum(axis=1) > 200)[5:-5]  # away from the ends
    cols = np.arange(grey.shape[1])
    centroids = np.array([(grey[r] * cols).sum() / grey[r].sum() for r in rows])
    fit = np.polyval(np.polyfit(rows, centroids, 1), rows)
    return float(np.abs(centroids - fit).max()), float(centroids.mean())


def test_a_straight_line_is_straight_after_undistortion(tmp_path):
    root = write_common(tmp_path / "s", n=1, camera=DISTORTED)
    write_rgb(root / "rgb" / "000000.png", line_image(DISTORTED))
    raw = open_sequence(root, undistort=False)
    assert raw.camera == DISTORTED and not raw.undistorting
    bent, _ = line_deviation_px(raw[0].rgb)
    seq = open_sequence(root)
    assert seq.undistorting and seq.camera == DISTORTED.undistorted() and seq.camera.distortion is None
    straight, column = line_deviation_px(seq[0].rgb)
    assert bent > 1.5, bent  # measured 1.9 px (sagitta of the bent line)
    assert straight < 0.3, straight  # measured 0.07 px
    assert column == pytest.approx(79.5 + 100 * 0.6, abs=0.3)  # where the ideal pinhole puts it


def edge_alignment(rgb: np.ndarray, depth: np.ndarray) -> float:
    """Colour gradient at depth edges relative to the image mean: high when depth fits colour."""
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    gradient = np.hypot(cv2.Sobel(grey, cv2.CV_32F, 1, 0), cv2.Sobel(grey, cv2.CV_32F, 0, 1))
    depth_gradient = np.hypot(cv2.Sobel(depth, cv2.CV_32F, 1, 0), cv2.Sobel(depth, cv2.CV_32F, 0, 1))
    valid = cv2.erode((depth > 0).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w]
    outer = np.hypot((u - w / 2) / (w / 2), (v - h / 2) / (h / 2)) > 0.6  # where distortion is large
    edges = (depth_gradient > 0.3) & valid & outer
    return float(gradient[edges].mean() / gradient[valid & outer].mean())


@pytest.mark.shared_data
def test_tum_colour_changes_and_depth_stays_registered(shared_sequence):
    path = shared_sequence("tum_fr1_rpy")
    seq = open_sequence(path)
    scores = {"both": [], "colour only": []}
    for index in (0, 150, 285):
        frame = seq[index]
        raw_rgb = read_rgb(frame.extras["rgb_path"])
        raw_depth = read_depth(frame.extras["depth_path"], seq.depth_scale)
        assert np.abs(frame.rgb.astype(int) - raw_rgb).mean() > 5  # the image did change
        scores["both"].append(edge_alignment(frame.rgb, frame.depth))
        scores["colour only"].append(edge_alignment(frame.rgb, raw_depth))
    # measured 2.2 (both undistorted, as loaded) against 1.6 (colour undistorted, raw depth)
    assert np.mean(scores["both"]) > np.mean(scores["colour only"]) + 0.3, scores
    kept = open_sequence(path, undistort=False)
    np.testing.assert_array_equal(kept[0].rgb, read_rgb(kept[0].extras["rgb_path"]))
