"""Camera calibration files and the check that intrinsics fit the images they are used with."""

from __future__ import annotations

import json
import math
from pathlib import Path

import yaml

from mgslam.errors import DatasetError
from mgslam.types import Camera

_DISTORTION_KEYS = ("k1", "k2", "p1", "p2", "k3")


def camera_from_mapping(values: dict, source: Path) -> tuple[Camera, float | None]:
    """Camera and depth scale from ``fx fy cx cy width height [depth_scale] [distortion | k1..k3]``.

    Args:
        values: the parsed ``intrinsics.json`` or ``camera.yaml``.
        source: the file they came from (named in errors).

    Returns:
        ``(camera, depth_scale)``; ``depth_scale`` is ``None`` when the file does not give one.
    """
    missing = [k for k in ("fx", "fy", "cx", "cy", "width", "height") if k not in values]
    if missing:
        raise DatasetError(f"{source}: missing calibration entries {', '.join(missing)}")
    try:
        fx, fy, cx, cy = (float(values[k]) for k in ("fx", "fy", "cx", "cy"))
        width, height = int(values["width"]), int(values["height"])
        if "distortion" in values:
            distortion = tuple(float(c) for c in values["distortion"] or ())
        else:
            distortion = tuple(float(values[k]) for k in _DISTORTION_KEYS if k in values)
        depth_scale = float(values["depth_scale"]) if values.get("depth_scale") is not None else None
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"{source}: calibration entry is not a number ({exc})") from exc
    numbers = (fx, fy, cx, cy, *distortion) + ((depth_scale,) if depth_scale is not None else ())
    if not all(math.isfinite(v) for v in numbers):
        raise DatasetError(f"{source}: calibration contains NaN or infinite values")
    if fx <= 0 or fy <= 0 or width <= 0 or height <= 0:
        raise DatasetError(
            f"{source}: focal lengths and image size must be positive (fx={fx}, fy={fy}, {width}x{height})"
        )
    if depth_scale is not None and depth_scale <= 0:
        raise DatasetError(f"{source}: depth_scale must be positive, got {depth_scale}")
    return Camera(fx, fy, cx, cy, width, height, distortion or None), depth_scale


def read_calibration_file(path: Path) -> tuple[Camera, float | None]:
    """Reads ``intrinsics.json`` (JSON) or ``camera.yaml`` (flat YAML): see :func:`camera_from_mapping`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        values = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except FileNotFoundError:
        raise DatasetError(f"{path}: calibration file not found") from None
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise DatasetError(f"{path}: cannot parse the calibration file ({exc})") from exc
    if not isinstance(values, dict):
        raise DatasetError(f"{path}: calibration file must hold a mapping of fx, fy, cx, cy, width, height")
    return camera_from_mapping(values, path)


def check_camera_fits(camera: Camera, height: int, width: int, camera_source: str, image: Path) -> None:
    """Raises :class:`DatasetError` when ``camera`` cannot describe an image of ``width``×``height``.

    The size must match exactly and the principal point must lie in the central half of the image
    (intrinsics of another resolution, e.g. ScanNet's colour calibration used on depth-sized
    images, put it far off).

    Args:
        camera_source: where the camera came from, for the message (a file, "the camera override").
        image: the image the size was read from.
    """
    if (camera.width, camera.height) != (width, height):
        raise DatasetError(
            f"{camera_source}: intrinsics are for {camera.width}x{camera.height} images but {image} is "
            f"{width}x{height}"
        )
    if abs(camera.cx - (width - 1) / 2) > width / 4 or abs(camera.cy - (height - 1) / 2) > height / 4:
        raise DatasetError(
            f"{camera_source}: principal point ({camera.cx:g}, {camera.cy:g}) is far from the centre of the "
            f"{width}x{height} image {image} (intrinsics of another resolution?)"
        )
