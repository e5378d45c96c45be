"""The current frame as the live viewer shows it: resized, with the tracked points and lines drawn."""

from __future__ import annotations

import cv2
import numpy as np

#: Colours (RGB): keypoints matched to map points, fused line segments.
POINT_RGB = (40, 230, 60)
LINE_RGB = (255, 40, 200)


def tracking_overlay(
    rgb: np.ndarray,
    points_px: np.ndarray | None,
    segments_px: np.ndarray | None,
    width_px: int,
) -> np.ndarray:
    """``rgb`` (H×W×3 uint8) resized to ``width_px`` wide (never enlarged), with each tracked point
    (M×2 ``x, y`` pixels of the full image) as a small circle and each line segment (L×4
    ``x0, y0, x1, y1`` pixels) drawn over it; returns a new uint8 image."""
    height, width = rgb.shape[:2]
    factor = min(1.0, width_px / width)
    size = (max(1, round(width * factor)), max(1, round(height * factor)))
    image = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA) if factor < 1.0 else rgb.copy()
    image = np.ascontiguousarray(image)
    shift = 4  # cv2 draws at 1/16-pixel precision with shift=4
    if segments_px is not None and len(segments_px):
        ends = np.round(np.asarray(segments_px, np.float64) * factor * (1 << shift)).astype(np.int64)
        for x0, y0, x1, y1 in ends:
            cv2.line(image, (x0, y0), (x1, y1), LINE_RGB, 1, cv2.LINE_AA, shift)
    if points_px is not None and len(points_px):
        centres = np.round(np.asarray(points_px, np.float64) * factor * (1 << shift)).astype(np.int64)
        for x, y in centres:
            cv2.circle(image, (x, y), 2 << shift, POINT_RGB, 1, cv2.LINE_AA, shift)
    return image
