"""Reading colour and depth images with one clear error per bad file."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from mgslam.errors import DatasetError
from mgslam.utils.atomic import atomic_write_bytes


def read_rgb(path: str | Path) -> np.ndarray:
    """Reads a colour image as H×W×3 uint8 RGB (grey images are expanded to 3 channels)."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: colour image not found")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None or image.size == 0:
        raise DatasetError(f"{path}: cannot decode the colour image (corrupt or not an image)")
    if image.dtype != np.uint8:
        if image.dtype == np.uint16:
            image = (image >> 8).astype(np.uint8)
        else:
            raise DatasetError(f"{path}: colour image has unsupported type {image.dtype}")
    if image.ndim == 2:
        return np.repeat(image[..., None], 3, axis=2)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def read_depth(path: str | Path, depth_scale: float) -> np.ndarray:
    """Reads a 16-bit (or float) depth image as H×W float32 metres; 0 = invalid.

    Args:
        depth_scale: stored units per metre (5000 for TUM, 1000 for mm, 6553.5 for Replica).
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: depth image not found")
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None or raw.size == 0:
        raise DatasetError(f"{path}: cannot decode the depth image (corrupt or not an image)")
    if raw.ndim != 2:
        raise DatasetError(f"{path}: depth image must have one channel, it has {raw.shape[2]}")
    if raw.dtype == np.uint8:
        raise DatasetError(f"{path}: depth image is 8-bit; expected 16-bit depth (wrong file?)")
    depth = raw.astype(np.float32) / np.float32(depth_scale)
    depth[~np.isfinite(depth) | (depth < 0)] = 0.0
    return depth


def write_depth_png(path: str | Path, depth_m: np.ndarray, depth_scale: float) -> None:
    """Writes H×W metres as a 16-bit PNG in ``depth_scale`` units (values beyond 16 bits → 0)."""
    scaled = np.round(np.nan_to_num(depth_m, nan=0.0) * depth_scale)
    scaled[(scaled < 0) | (scaled > 65535)] = 0
    _write_image(path, scaled.astype(np.uint16))


def write_rgb(path: str | Path, rgb: np.ndarray, jpeg_quality: int = 95) -> None:
    """Writes H×W×3 uint8 RGB; the format follows the suffix (.png, .jpg)."""
    is_jpeg = Path(path).suffix.lower() in (".jpg", ".jpeg")
    params = [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality] if is_jpeg else [cv2.IMWRITE_PNG_COMPRESSION, 1]
    _write_image(path, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), params)


def _write_image(path: str | Path, image: np.ndarray, params: list[int] | None = None) -> None:
    path = Path(path)
    ok, buffer = cv2.imencode(path.suffix or ".png", image, params or [])
    if not ok:
        raise DatasetError(f"{path}: could not encode image")
    atomic_write_bytes(path, buffer.tobytes())
