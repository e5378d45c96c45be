"""Camera calibration files and the check that intrinsics fit the images they are used with.

``intrinsics.json`` (JSON) and ``camera.yaml`` (flat YAML) hold ``fx fy cx cy`` (pixels),
``width height`` (whole pixels), optionally ``depth_scale`` (stored units per metre) and the lens
distortion: either ``distortion`` — a list of 4, 5, 8, 12 or 14 OpenCV coefficients
(``k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]]``), or ``null`` / ``[]`` for none — or the
separate keys ``k1 k2 p1 p2 k3`` (absent ones are zero). Numbers may be written as strings
(``"1e-3"``: PyYAML reads ``1e-3`` as a string); booleans, dates and other values are refused.
"""

from __future__ import annotations

import datetime
import json
import math
from pathlib import Path

import yaml

from mgslam.errors import DatasetError
from mgslam.io.input_file import read_text_file
from mgslam.types import Camera

_DISTORTION_KEYS = ("k1", "k2", "p1", "p2", "k3")
#: Coefficient counts OpenCV's distortion model accepts.
OPENCV_DISTORTION_COUNTS = (4, 5, 8, 12, 14)
#: Largest accepted image side, pixels (remap tables are allocated from the size).
MAX_IMAGE_SIDE_PX = 65536


def describe_value(value: object) -> str:
    """How a parsed value reads in an error message: "the string 'none'", "a list", "true"."""
    if isinstance(value, bool):
        return str(value).lower()
    if value is None:
        return "null"
    if isinstance(value, str):
        return f"the string {value[:40]!r}"
    if isinstance(value, (datetime.date, datetime.datetime)):
        return f"a date ({value})"
    if isinstance(value, (int, float)):
        return repr(value)
    return f"a {type(value).__name__}"


def _number(value: object, key: str, source: Path) -> float:
    """``value`` as a finite float, or a :class:`DatasetError` naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise DatasetError(f"{source}: {key} must be a number, got {describe_value(value)}")
    try:
        number = float(value)
    except ValueError:
        raise DatasetError(f"{source}: {key} must be a number, got {describe_value(value)}") from None
    except OverflowError:
        raise DatasetError(f"{source}: {key} is too large ({str(value)[:40]})") from None
    if not math.isfinite(number):
        raise DatasetError(f"{source}: {key} is NaN or infinite")
    return number


def _size(value: object, key: str, source: Path) -> int:
    number = _number(value, key, source)
    if not number.is_integer():
        raise DatasetError(f"{source}: {key} must be a whole number of pixels, got {number:g}")
    if not 1 <= number <= MAX_IMAGE_SIDE_PX:
        raise DatasetError(f"{source}: {key} must be 1..{MAX_IMAGE_SIDE_PX} pixels, got {number:.0f}")
    return int(number)


def _distortion(values: dict, source: Path) -> tuple[float, ...]:
    if "distortion" not in values:
        if not any(k in values for k in _DISTORTION_KEYS):
            return ()
        return tuple(_number(values.get(k, 0.0), k, source) for k in _DISTORTION_KEYS)
    listed = values["distortion"]
    expected = (
        f"a list of {', '.join(map(str, OPENCV_DISTORTION_COUNTS[:-1]))} or {OPENCV_DISTORTION_COUNTS[-1]} "
        "numbers (OpenCV k1 k2 p1 p2 [k3 ...]) or null for none"
    )
    if listed is None:
        return ()
    if not isinstance(listed, (list, tuple)):
        raise DatasetError(f"{source}: distortion must be {expected}, got {describe_value(listed)}")
    if listed and len(listed) not in OPENCV_DISTORTION_COUNTS:
        raise DatasetError(f"{source}: distortion must be {expected}, got {len(listed)} numbers")
    return tuple(_number(c, f"distortion[{i}]", source) for i, c in enumerate(listed))


def camera_from_mapping(values: dict, source: Path) -> tuple[Camera, float | None]:
    """Camera and depth scale from ``fx fy cx cy width height [depth_scale] [distortion | k1..k3]``.

    Args:
        values: the parsed ``intrinsics.json`` or ``camera.yaml``.
        source: the file they came from (named in errors).

    Returns:
        ``(camera, depth_scale)``; ``depth_scale`` is ``None`` when the file does not give one.

    Raises:
        DatasetError: one sentence naming ``source``, the entry and the problem.
    """
    missing = [k for k in ("fx", "fy", "cx", "cy", "width", "height") if k not in values]
    if missing:
        raise DatasetError(f"{source}: missing calibration entries {', '.join(missing)}")
    fx, fy, cx, cy = (_number(values[k], k, source) for k in ("fx", "fy", "cx", "cy"))
    width, height = _size(values["width"], "width", source), _size(values["height"], "height", source)
    distortion = _distortion(values, source)
    depth_scale = None
    if values.get("depth_scale") is not None:
        depth_scale = _number(values["depth_scale"], "depth_scale", source)
        if depth_scale <= 0:
            raise DatasetError(f"{source}: depth_scale must be positive, got {depth_scale:g}")
    if fx <= 0 or fy <= 0:
        raise DatasetError(f"{source}: focal lengths must be positive (fx={fx:g}, fy={fy:g})")
    return Camera(fx, fy, cx, cy, width, height, distortion or None), depth_scale


_YAML_TAG = "tag:yaml.org,2002:"


class _CalibrationLoader(yaml.SafeLoader):
    """Safe YAML whose value errors (``!!float 481,2``, ``!!timestamp x``) carry their line."""

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep)
        except yaml.YAMLError:
            raise
        except Exception:  # PyYAML's constructors fail in many ways on bad tagged values (!!bool 0.0)
            tag = node.tag.replace(_YAML_TAG, "!!")
            value = f" {node.value[:40]!r}" if isinstance(node.value, str) else ""
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read the {tag} value{value}", node.start_mark
            ) from None


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """One line: ``at line L, column C: problem`` (PyYAML's own text spans several lines)."""
    if isinstance(exc, yaml.MarkedYAMLError):
        mark = exc.problem_mark or exc.context_mark
        problem = " ".join(str(exc.problem or exc.context or "syntax error").split())
        return f" at line {mark.line + 1}, column {mark.column + 1}: {problem}" if mark else f": {problem}"
    if isinstance(exc, yaml.reader.ReaderError):
        return f" at character {exc.position}: {exc.reason} (character code {exc.character!r})"
    return f": {' '.join(str(exc).split())}"


def parse_calibration_text(text: str, path: Path) -> object:
    """The JSON (``.json``) or YAML (other suffixes) value of ``text``, read from ``path``."""
    try:
        if path.suffix == ".json":
            return json.loads(text)
        return yaml.load(text, Loader=_CalibrationLoader)
    except json.JSONDecodeError as exc:
        raise DatasetError(
            f"{path}: JSON syntax error at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from None
    except yaml.YAMLError as exc:
        raise DatasetError(f"{path}: YAML error{_yaml_problem(exc)}") from None
    except RecursionError:
        raise DatasetError(f"{path}: the calibration file is nested too deeply") from None


def read_calibration_file(path: Path) -> tuple[Camera, float | None]:
    """Reads ``intrinsics.json`` (JSON) or ``camera.yaml`` (flat YAML): see :func:`camera_from_mapping`."""
    path = Path(path)
    values = parse_calibration_text(read_text_file(path, "calibration file", strict_utf8=True), path)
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
