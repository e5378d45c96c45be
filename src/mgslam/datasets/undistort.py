"""Lens undistortion of frames: OpenCV remap tables computed once per sequence.

The undistorted images keep the size and the pinhole intrinsics (fx, fy, cx, cy) of the distorted
camera, so :meth:`Camera.undistorted` describes them. Depth (and labels) go through the same
tables with nearest-neighbour sampling, so depth stays registered to colour: TUM's Kinect depth is
registered to the *distorted* colour image (on tum_fr1_rpy, colour gradients at depth edges are
2.2× the image mean before undistortion, 1.6× when only colour is undistorted and 2.2× again when
both are) and interpolating across depth edges would invent surfaces.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from mgslam.types import Camera, Frame


class Undistorter:
    """Remaps images seen through ``camera`` (with distortion) to its undistorted pinhole."""

    def __init__(self, camera: Camera) -> None:
        if camera.distortion is None:
            raise ValueError("Undistorter needs a camera with distortion coefficients")
        self.camera = camera.undistorted()
        size = (camera.width, camera.height)
        K = camera.K
        dist = np.asarray(camera.distortion, dtype=np.float64)
        self._map_linear = cv2.initUndistortRectifyMap(K, dist, None, K, size, cv2.CV_16SC2)
        self._map_nearest = cv2.initUndistortRectifyMap(K, dist, None, K, size, cv2.CV_32FC1)

    def rgb(self, rgb: np.ndarray) -> np.ndarray:
        """H×W×3 uint8, bilinear."""
        return cv2.remap(rgb, *self._map_linear, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)

    def nearest(self, image: np.ndarray) -> np.ndarray:
        """Depth (float32 metres) or labels (uint8), nearest neighbour; outside pixels become 0."""
        return cv2.remap(image, *self._map_nearest, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)

    def frame(self, frame: Frame) -> Frame:
        """``frame`` with its colour, depth and labels (when present) undistorted; the rest kept."""
        return dataclasses.replace(
            frame,
            rgb=self.rgb(frame.rgb),
            depth=self.nearest(frame.depth),
            semantics=None if frame.semantics is None else self.nearest(frame.semantics),
        )
