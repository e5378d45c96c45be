"""Decoding ROS ``sensor_msgs`` messages (as deserialised by ``rosbags``) into mgslam arrays.

Colour comes out as H×W×3 uint8 RGB, depth as H×W stored units (uint16 for ``16UC1`` / ``mono16``
and PNG depth, float32 for ``32FC1``), cameras as :class:`~mgslam.types.Camera`. ROS 1 and ROS 2
spell the CameraInfo fields differently (``K``/``D`` and ``k``/``d``); both are read.
"""

from __future__ import annotations

import cv2
import numpy as np

from mgslam.errors import DatasetError
from mgslam.types import Camera

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
POSE_TYPES = ("geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Odometry")

#: Image encodings read as colour / as depth, and depth units per metre of each depth encoding.
COLOUR_ENCODINGS = ("rgb8", "bgr8", "mono8", "rgba8", "bgra8")
DEPTH_UNITS_PER_M = {"16uc1": 1000.0, "mono16": 1000.0, "32fc1": 1.0}
#: CameraInfo distortion models whose coefficients are OpenCV's (k1 k2 p1 p2 k3 [k4 k5 k6]).
OPENCV_MODELS = ("plumb_bob", "rational_polynomial", "brown conrady", "")
#: ``compressed_depth_image_transport`` prepends a 12-byte header (format + 2 floats) to its PNG.
_COMPRESSED_DEPTH_HEADER = 12


def image_kind(msgtype: str, msg: object) -> str | None:
    """``"colour"``, ``"depth"`` or ``None`` (an encoding this reader does not handle)."""
    if msgtype == IMAGE:
        encoding = msg.encoding.lower()
        if encoding in COLOUR_ENCODINGS:
            return "colour"
        return "depth" if encoding in DEPTH_UNITS_PER_M else None
    fmt = msg.format.lower()
    if "compresseddepth" in fmt or "16uc1" in fmt or "mono16" in fmt:
        return "depth"
    return "colour" if any(name in fmt for name in ("jpeg", "jpg", "png", "rgb8", "bgr8")) else None


def encoding_name(msgtype: str, msg: object) -> str:
    """The encoding (Image) or format (CompressedImage) string, for messages."""
    return msg.encoding if msgtype == IMAGE else f"compressed {msg.format!r}"


def depth_units_per_m(msgtype: str, msg: object) -> float:
    """Stored depth units per metre implied by the encoding (millimetres unless 32FC1 metres)."""
    return DEPTH_UNITS_PER_M.get(msg.encoding.lower(), 1000.0) if msgtype == IMAGE else 1000.0


def stamp_s(msg: object) -> float:
    """The header stamp in seconds (0.0 when the publisher left it unset)."""
    stamp = msg.header.stamp
    return stamp.sec + stamp.nanosec * 1e-9


def _raw_image(msg: object, channels: int, dtype: np.dtype, where: str) -> np.ndarray:
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    itemsize = np.dtype(dtype).itemsize
    data = np.asarray(msg.data, dtype=np.uint8)
    if step < width * channels * itemsize or data.size < step * height:
        raise DatasetError(
            f"{where}: image data holds {data.size} bytes, too few for {width}x{height} {msg.encoding} "
            f"with row step {step}"
        )
    rows = data[: step * height].reshape(height, step)[:, : width * channels * itemsize]
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    image = np.ascontiguousarray(rows).view(dt).reshape(height, width, channels)
    return image.astype(np.dtype(dtype).newbyteorder("="), copy=False)


def decode_colour(msgtype: str, msg: object, where: str) -> np.ndarray:
    """H×W×3 uint8 RGB from an Image (rgb8/bgr8/mono8/rgba8/bgra8) or CompressedImage.

    Args:
        where: the bag and topic, named in errors.
    """
    if msgtype == COMPRESSED:
        decoded = cv2.imdecode(np.asarray(msg.data, dtype=np.uint8), cv2.IMREAD_COLOR)
        if decoded is None:
            raise DatasetError(f"{where}: cannot decode the compressed colour image ({msg.format!r})")
        return cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB)
    encoding = msg.encoding.lower()
    if encoding not in COLOUR_ENCODINGS:
        raise DatasetError(
            f"{where}: colour encoding {msg.encoding!r} is not supported (use {', '.join(COLOUR_ENCODINGS)})"
        )
    channels = 1 if encoding == "mono8" else len(encoding) - 1
    image = _raw_image(msg, channels, np.uint8, where)
    if encoding == "mono8":
        return np.repeat(image, 3, axis=2)
    if encoding.startswith("bgr"):
        image = image[:, :, 2::-1]
    return np.ascontiguousarray(image[:, :, :3])


def decode_depth(msgtype: str, msg: object, where: str) -> np.ndarray:
    """H×W stored depth units from an Image (16UC1, mono16, 32FC1) or a PNG CompressedImage."""
    if msgtype == COMPRESSED:
        data = np.asarray(msg.data, dtype=np.uint8)
        if "compresseddepth" in msg.format.lower():
            data = data[_COMPRESSED_DEPTH_HEADER:]
        decoded = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
        if decoded is None or decoded.dtype != np.uint16 or decoded.ndim != 2:
            raise DatasetError(
                f"{where}: cannot decode the compressed depth as a 16-bit PNG ({msg.format!r})"
            )
        return decoded
    encoding = msg.encoding.lower()
    if encoding not in DEPTH_UNITS_PER_M:
        raise DatasetError(
            f"{where}: depth encoding {msg.encoding!r} is not supported (use 16UC1, mono16 or 32FC1)"
        )
    dtype = np.float32 if encoding == "32fc1" else np.uint16
    return _raw_image(msg, 1, dtype, where)[:, :, 0]


def depth_metres(stored: np.ndarray, units_per_m: float) -> np.ndarray:
    """float32 metres; NaN, infinite and non-positive values (ROS's invalid depth) become 0."""
    depth = stored.astype(np.float32) / np.float32(units_per_m)
    depth[~np.isfinite(depth) | (depth < 0)] = 0.0
    return depth


def _field(msg: object, name: str) -> object:
    value = getattr(msg, name, None)
    return getattr(msg, name.upper()) if value is None else value


def camera_from_info(msg: object, where: str, rectified: bool = False) -> Camera:
    """The camera of a CameraInfo message.

    Args:
        where: the bag and topic, named in errors.
        rectified: the images are ROS ``image_rect`` ones: the projection matrix P gives the
            intrinsics and there is no distortion.
    """
    K = np.asarray(_field(msg, "k"), dtype=np.float64).reshape(-1)
    P = np.asarray(_field(msg, "p"), dtype=np.float64).reshape(-1)
    D = tuple(float(c) for c in np.asarray(_field(msg, "d"), dtype=np.float64).reshape(-1))
    if rectified and P.size == 12 and P[0] > 0:
        fx, cx, fy, cy, D = P[0], P[2], P[5], P[6], ()
    elif K.size == 9:
        fx, cx, fy, cy = K[0], K[2], K[4], K[5]
    else:
        raise DatasetError(f"{where}: CameraInfo has {K.size} K entries, expected 9")
    model = msg.distortion_model.lower()
    if any(D) and model not in OPENCV_MODELS:
        raise DatasetError(
            f"{where}: distortion model {msg.distortion_model!r} is not supported "
            "(plumb_bob, rational_polynomial)"
        )
    if not all(np.isfinite([fx, fy, cx, cy, *D])):
        raise DatasetError(f"{where}: CameraInfo contains NaN or infinite values")
    try:
        return Camera(float(fx), float(fy), float(cx), float(cy), int(msg.width), int(msg.height), D or None)
    except ValueError as exc:
        raise DatasetError(f"{where}: CameraInfo is not a usable camera ({exc})") from exc


def pose_matrix(msgtype: str, msg: object) -> np.ndarray:
    """4×4 float64 transform of a PoseStamped or Odometry message (its pose, as recorded)."""
    from scipy.spatial.transform import Rotation

    pose = msg.pose if msgtype == POSE_TYPES[0] else msg.pose.pose
    p, q = pose.position, pose.orientation
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    out[:3, 3] = (p.x, p.y, p.z)
    return out
