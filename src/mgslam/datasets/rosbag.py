"""ROS 1 ``.bag`` files, ROS 2 bag folders (``metadata.yaml`` + ``.db3`` / ``.mcap``) and RealSense
``.bag`` recordings as a :class:`~mgslam.datasets.base.Sequence`, read with ``rosbags`` (no ROS
install; the optional extra ``mgslam[bags]``).

Topics: colour is a ``sensor_msgs/Image`` (rgb8, bgr8, mono8, rgba8, bgra8) or ``CompressedImage``
topic, depth an ``Image`` (16UC1 / mono16 in millimetres, 32FC1 in metres) or PNG
``CompressedImage``, registered to colour; intrinsics and distortion come from the
``CameraInfo`` topic nearest the colour topic. Each is autodetected when not named; several
candidates are an error that lists them. Colour and depth are associated by header stamp (nearest
unique pairs within 0.02 s); a frame's timestamp is its colour stamp. Ground truth is a TUM file
given by the caller, else a ``PoseStamped`` / ``Odometry`` topic, taken as the colour camera's
``world_from_cam``. A RealSense recording (``/device_0/...`` topics) gives its depth units on
``.../option/Depth_Units/value``. The bag stays open while the sequence lives; frames are read
on access.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mgslam.datasets import bag_messages as bm
from mgslam.datasets.base import Sequence
from mgslam.datasets.calibration import check_camera_fits
from mgslam.datasets.file_sequence import PLAUSIBLE_MEDIAN_DEPTH_M, resolve_depth_scale
from mgslam.datasets.ground_truth import poses_at
from mgslam.datasets.undistort import Undistorter
from mgslam.errors import DatasetError
from mgslam.io.association import DEFAULT_MAX_DT_S, associate_timestamps
from mgslam.io.trajectory import read_tum_trajectory
from mgslam.types import Camera, Frame

logger = logging.getLogger(__name__)

MISSING_ROSBAGS = "reading ROS bags needs the optional package rosbags: pip install 'mgslam[bags]'"
_REALSENSE_PREFIX = "/device_0/"
_DEPTH_UNITS_SUFFIX = "/option/Depth_Units/value"


@dataclass(frozen=True)
class BagOptions:
    """Topic choices for a bag (``None``: autodetect) and an optional TUM ground-truth file."""

    rgb_topic: str | None = None
    depth_topic: str | None = None
    camera_info_topic: str | None = None
    pose_topic: str | None = None
    ground_truth: Path | None = None


def is_bag(path: str | Path) -> bool:
    """A ROS 1 / RealSense ``.bag`` file, or a ROS 2 bag folder."""
    path = Path(path)
    if path.is_file():
        return path.suffix == ".bag"
    return (path / "metadata.yaml").is_file() and any(p.suffix in (".db3", ".mcap") for p in path.iterdir())


@dataclass(frozen=True)
class _Message:
    connection: object
    bag_time_ns: int
    stamp_s: float


class BagSequence(Sequence):
    """Frames read lazily from a ROS bag.

    Attributes (beyond :class:`Sequence`, and as :class:`FileSequence` has them):
        raw_camera, camera_source, timestamp_source, undistorting: see :class:`FileSequence`.
        topics: ``{"rgb": ..., "depth": ..., "camera_info": ..., "pose": ...}`` topics in use.
    """

    def __init__(
        self,
        path: Path,
        reader: object,
        options: BagOptions,
        depth_scale: float | None,
        camera: Camera | None,
        undistort: bool,
    ) -> None:
        """Reads the topics of the open ``reader`` (a rosbags ``AnyReader``); see :func:`open_bag`."""
        self._reader = reader
        self._where = str(path)
        self.format_name = (
            "realsense"
            if any(c.topic.startswith(_REALSENSE_PREFIX) for c in reader.connections)
            else ("rosbag2" if reader.is2 else "rosbag1")
        )
        kinds = self._image_topic_kinds()
        rgb_topic = _pick(path, "colour", "--rgb-topic", options.rgb_topic, kinds, "colour")
        depth_topic = _pick(path, "depth", "--depth-topic", options.depth_topic, kinds, "depth")
        rgb = self._scan(rgb_topic)
        depth = self._scan(depth_topic)
        rgb_i, depth_i = associate_timestamps(
            np.array([m.stamp_s for m in rgb]),
            np.array([m.stamp_s for m in depth]),
            max_dt_s=DEFAULT_MAX_DT_S,
        )
        if len(rgb_i) == 0:
            raise DatasetError(
                f"{path}: no colour message on {rgb_topic} has a depth message on {depth_topic} within "
                f"{DEFAULT_MAX_DT_S} s of its header stamp"
            )
        if len(rgb_i) < len(rgb):
            logger.info(
                "%s: %d of %d colour frames have no depth within %g s; skipped",
                path,
                len(rgb) - len(rgb_i),
                len(rgb),
                DEFAULT_MAX_DT_S,
            )
        self._pairs = [(rgb[i], depth[j]) for i, j in zip(rgb_i, depth_i, strict=True)]
        self._rgb_type = self._topic_type(rgb_topic)
        self._depth_type = self._topic_type(depth_topic)
        first_depth = self._deserialize(self._pairs[0][1], depth_topic)
        default_scale = self._realsense_depth_scale(depth_topic) or bm.depth_units_per_m(
            self._depth_type, first_depth
        )
        info_topic = None
        if camera is None:
            info_topic = self._pick_camera_info(options.camera_info_topic, rgb_topic)
            info = self._first(info_topic)
            camera = bm.camera_from_info(info, f"{path} {info_topic}", rectified="rect" in rgb_topic)
            self.camera_source = f"CameraInfo on {info_topic}"
            self._check_depth_registered(depth_topic, info_topic, camera)
        else:
            self.camera_source = "the camera override"
        self._undistorter = Undistorter(camera) if undistort and camera.distortion is not None else None
        super().__init__(
            Path(path),
            self._undistorter.camera if self._undistorter else camera,
            resolve_depth_scale(depth_scale, default_scale),
        )
        self.raw_camera = camera
        self.undistorting = self._undistorter is not None
        self.timestamp_source = f"header stamps on {rgb_topic}"
        self._timestamps = np.array([p[0].stamp_s for p in self._pairs], dtype=np.float64)
        self._ground_truth, pose_topic = self._read_ground_truth(options)
        self._frame_poses = (
            None if self._ground_truth is None else poses_at(*self._ground_truth, self._timestamps)
        )
        self.topics = {"rgb": rgb_topic, "depth": depth_topic, "camera_info": info_topic, "pose": pose_topic}
        logger.info(
            "%s: colour %s, depth %s, camera %s%s",
            path,
            rgb_topic,
            depth_topic,
            self.camera_source,
            f", ground truth {pose_topic}" if pose_topic else "",
        )
        self._check_depth_scale(self._load(0))

    # -- reading -------------------------------------------------------------------------------

    def close(self) -> None:
        """Closes the bag (frames can no longer be read)."""
        if getattr(self._reader, "stack", None):
            self._reader.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: rosbags may be gone already
            pass

    @property
    def name(self) -> str:
        return self.path.stem if self.path.suffix == ".bag" else self.path.name

    def __len__(self) -> int:
        return len(self._pairs)

    @property
    def timestamps(self) -> np.ndarray:
        return self._timestamps.copy()

    def ground_truth(self) -> tuple[np.ndarray, np.ndarray] | None:
        return None if self._ground_truth is None else tuple(a.copy() for a in self._ground_truth)

    def frames_with_ground_truth(self) -> int:
        """How many frames carry a ground-truth pose."""
        return sum(p is not None for p in self._frame_poses or ())

    def _load(self, index: int) -> Frame:
        rgb_msg, depth_msg = self._pairs[index]
        rgb_where = f"{self._where} {self.topics['rgb']} at {rgb_msg.stamp_s:.6f} s"
        depth_where = f"{self._where} {self.topics['depth']} at {depth_msg.stamp_s:.6f} s"
        rgb = bm.decode_colour(self._rgb_type, self._deserialize(rgb_msg, rgb_where), rgb_where)
        stored = bm.decode_depth(self._depth_type, self._deserialize(depth_msg, depth_where), depth_where)
        depth = bm.depth_metres(stored, self.depth_scale)
        if rgb.shape[:2] != depth.shape:
            raise DatasetError(
                f"{depth_where}: depth image is {depth.shape[1]}x{depth.shape[0]} but the colour image is "
                f"{rgb.shape[1]}x{rgb.shape[0]}; depth must be registered to colour (record the aligned "
                "depth topic)"
            )
        check_camera_fits(self.raw_camera, *depth.shape, self.camera_source, Path(rgb_where))
        pose = None if self._frame_poses is None else self._frame_poses[index]
        frame = Frame(
            index=index,
            timestamp=float(self._timestamps[index]),
            rgb=rgb,
            depth=depth,
            world_from_cam=None if pose is None else pose.copy(),
            extras={"bag": self.path, "rgb_topic": self.topics["rgb"], "depth_topic": self.topics["depth"]},
        )
        return frame if self._undistorter is None else self._undistorter.frame(frame)

    def _deserialize(self, message: _Message, where: str) -> object:
        try:
            for connection, bag_time, raw in self._reader.messages(
                [message.connection], start=message.bag_time_ns, stop=message.bag_time_ns + 1
            ):
                msg = self._reader.deserialize(raw, connection.msgtype)
                if _stamp_or_bag_time(msg, bag_time) == message.stamp_s:
                    return msg
        except _bag_errors() as exc:
            raise DatasetError(f"{where}: cannot read the message from the bag ({exc})") from exc
        raise DatasetError(f"{where}: the message is no longer in the bag")

    # -- topics --------------------------------------------------------------------------------

    def _topic_type(self, topic: str) -> str:
        return self._reader.topics[topic].msgtype

    def _connections(self, topic: str) -> list:
        return [c for c in self._reader.connections if c.topic == topic]

    def _first(self, topic: str) -> object:
        for connection, _, raw in self._reader.messages(self._connections(topic)):
            return self._reader.deserialize(raw, connection.msgtype)
        raise DatasetError(f"{self._where}: topic {topic} has no messages")

    def _image_topic_kinds(self) -> dict[str, tuple[str | None, str, str]]:
        """``{topic: (kind, encoding, msgtype)}`` for every Image / CompressedImage topic."""
        kinds = {}
        for topic, info in sorted(self._reader.topics.items()):
            if info.msgtype in (bm.IMAGE, bm.COMPRESSED) and info.msgcount:
                msg = self._first(topic)
                kinds[topic] = (
                    bm.image_kind(info.msgtype, msg),
                    bm.encoding_name(info.msgtype, msg),
                    info.msgtype,
                )
        return kinds

    def _scan(self, topic: str) -> list[_Message]:
        """Every message of ``topic`` with its header stamp, in stamp order."""
        out = []
        for connection, bag_time, raw in self._reader.messages(self._connections(topic)):
            msg = self._reader.deserialize(raw, connection.msgtype)
            out.append(_Message(connection, bag_time, _stamp_or_bag_time(msg, bag_time)))
        out.sort(key=lambda m: m.stamp_s)
        return out

    def _pick_camera_info(self, requested: str | None, rgb_topic: str) -> str:
        infos = [t for t, i in self._reader.topics.items() if i.msgtype == bm.CAMERA_INFO and i.msgcount]
        if requested is not None:
            if requested not in infos:
                raise DatasetError(
                    f"{self._where}: --camera-info-topic {requested} is not a CameraInfo topic with "
                    f"messages; CameraInfo topics: {', '.join(sorted(infos)) or 'none'}"
                )
            return requested
        if not infos:
            raise DatasetError(
                f"{self._where}: the bag has no sensor_msgs/CameraInfo topic to take the intrinsics from"
            )
        closest = _closest_topics(rgb_topic, infos)
        if len(closest) > 1:
            raise DatasetError(
                f"{self._where}: several CameraInfo topics fit the colour topic {rgb_topic}: "
                f"{', '.join(closest)}; choose one with --camera-info-topic"
            )
        return closest[0]

    def _check_depth_registered(self, depth_topic: str, colour_info_topic: str, camera: Camera) -> None:
        """Refuses depth whose own CameraInfo (the one nearest its topic) is not the colour camera's."""
        infos = [t for t, i in self._reader.topics.items() if i.msgtype == bm.CAMERA_INFO and i.msgcount]
        closest = _closest_topics(depth_topic, infos)
        if len(closest) != 1 or closest[0] == colour_info_topic:
            return
        depth_camera = bm.camera_from_info(self._first(closest[0]), f"{self._where} {closest[0]}")
        own = np.array([depth_camera.fx, depth_camera.fy, depth_camera.cx, depth_camera.cy])
        colour = np.array([camera.fx, camera.fy, camera.cx, camera.cy])
        same_size = (depth_camera.width, depth_camera.height) == (camera.width, camera.height)
        if not (same_size and np.allclose(own, colour, rtol=1e-4, atol=1e-3)):
            raise DatasetError(
                f"{self._where}: depth on {depth_topic} is not registered to colour ({closest[0]} gives "
                f"fx {depth_camera.fx:g} cx {depth_camera.cx:g} {depth_camera.width}x{depth_camera.height}, "
                f"the colour camera fx {camera.fx:g} cx {camera.cx:g} {camera.width}x{camera.height}); "
                "record depth aligned to colour (RealSense: align to colour; ROS: aligned_depth_to_color)"
            )

    def _realsense_depth_scale(self, depth_topic: str) -> float | None:
        """Units per metre from the RealSense depth sensor's Depth_Units option, when recorded."""
        sensor = "/".join(depth_topic.split("/")[:3])
        topic = sensor + _DEPTH_UNITS_SUFFIX
        if topic not in self._reader.topics:
            return None
        metres_per_unit = float(self._first(topic).data)
        if not metres_per_unit > 0:
            raise DatasetError(f"{self._where}: {topic} gives depth units of {metres_per_unit} m")
        return 1.0 / metres_per_unit

    def _read_ground_truth(
        self, options: BagOptions
    ) -> tuple[tuple[np.ndarray, np.ndarray] | None, str | None]:
        if options.ground_truth is not None:
            stamps, poses = read_tum_trajectory(options.ground_truth)
            order = np.argsort(stamps, kind="stable")
            return (stamps[order], poses[order]), str(options.ground_truth)
        poses_topics = sorted(
            t for t, i in self._reader.topics.items() if i.msgtype in bm.POSE_TYPES and i.msgcount
        )
        topic = options.pose_topic
        if topic is not None and topic not in poses_topics:
            raise DatasetError(
                f"{self._where}: --pose-topic {topic} is not a PoseStamped/Odometry topic with messages; "
                f"pose topics: {', '.join(poses_topics) or 'none'}"
            )
        if topic is None:
            if len(poses_topics) > 1:
                logger.warning(
                    "%s: several pose topics (%s); no ground truth unless --pose-topic names one",
                    self._where,
                    ", ".join(poses_topics),
                )
            if len(poses_topics) != 1:
                return None, None
            topic = poses_topics[0]
        stamps, poses = [], []
        for connection, bag_time, raw in self._reader.messages(self._connections(topic)):
            msg = self._reader.deserialize(raw, connection.msgtype)
            stamps.append(_stamp_or_bag_time(msg, bag_time))
            poses.append(bm.pose_matrix(connection.msgtype, msg))
        order = np.argsort(stamps, kind="stable")
        return (np.asarray(stamps)[order], np.stack(poses)[order]), topic

    def topics_in_use(self) -> str:
        """``rgb /a, depth /b, camera_info /c[, pose /d]``."""
        return ", ".join(f"{role} {topic}" for role, topic in self.topics.items() if topic)

    def topic_table(self) -> tuple[tuple[str, str, int, float | None], ...]:
        """``(topic, message type, count, rate_hz)`` for every topic (reads the whole bag once)."""
        return tuple(
            (topic, info.msgtype, int(info.msgcount), self._rate_hz(topic, info.msgcount))
            for topic, info in sorted(self._reader.topics.items())
        )

    def _rate_hz(self, topic: str, count: int) -> float | None:
        if count < 2:
            return None
        times = [t for _, t, _ in self._reader.messages(self._connections(topic))]
        span = (max(times) - min(times)) * 1e-9
        return (count - 1) / span if span > 0 else None

    def _check_depth_scale(self, frame: Frame) -> None:
        valid = frame.depth[frame.depth > 0]
        if valid.size == 0:
            logger.warning("%s: the first depth image has no valid pixels", self._where)
            return
        median, (low, high) = float(np.median(valid)), PLAUSIBLE_MEDIAN_DEPTH_M
        if not low <= median <= high:
            raise DatasetError(
                f"{self._where}: median depth on {self.topics['depth']} is {median:.4g} m with "
                f"{self.depth_scale:g} units per metre, outside {low:g}..{high:g} m; the depth units look "
                "wrong (override them with --depth-scale)"
            )


def _stamp_or_bag_time(msg: object, bag_time_ns: int) -> float:
    stamp = bm.stamp_s(msg) if hasattr(msg, "header") else 0.0
    return stamp if stamp > 0 else bag_time_ns * 1e-9


def _closest_topics(topic: str, candidates: list[str]) -> list[str]:
    """The candidates sharing the most leading path components with ``topic``, sorted."""
    shared = {t: _shared_prefix(t, topic) for t in candidates}
    best = max(shared.values())
    return sorted(t for t, n in shared.items() if n == best)


def _shared_prefix(a: str, b: str) -> int:
    n = 0
    for x, y in zip(a.strip("/").split("/"), b.strip("/").split("/"), strict=False):
        if x != y:
            break
        n += 1
    return n


def _pick(
    path: Path,
    what: str,
    flag: str,
    requested: str | None,
    kinds: dict[str, tuple[str | None, str, str]],
    kind: str,
) -> str:
    """The ``kind`` image topic: ``requested`` (checked), else the one candidate."""
    listing = "; ".join(f"{t} ({enc})" for t, (_, enc, _) in kinds.items()) or "none"
    if requested is not None:
        if requested not in kinds:
            raise DatasetError(
                f"{path}: {flag} {requested} is not an image topic with messages; image topics: {listing}"
            )
        found, encoding, _ = kinds[requested]
        if found != kind:
            raise DatasetError(
                f"{path}: {flag} {requested} has encoding {encoding}, which is not a {what} "
                "encoding this reader handles (colour: rgb8 bgr8 mono8 rgba8 bgra8, jpeg/png; "
                "depth: 16UC1 mono16 32FC1, 16-bit png)"
            )
        return requested
    candidates = [t for t, (k, _, _) in kinds.items() if k == kind]
    raw = [t for t in candidates if kinds[t][2] == bm.IMAGE]
    if len(raw) >= 1 and len(candidates) > len(raw):
        candidates = raw  # the raw Image over its compressed republication
    if len(candidates) == 1:
        return candidates[0]
    if not candidates:
        raise DatasetError(f"{path}: no {what} image topic found; image topics: {listing}")
    raise DatasetError(
        f"{path}: several {what} image topics: {', '.join(candidates)}; choose one with {flag}"
    )


def _bag_errors() -> tuple[type[BaseException], ...]:
    """What rosbags raises on a damaged or truncated bag (its own errors, and lower-level ones)."""
    import struct

    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.serde import SerdeError

    return (
        AnyReaderError,
        Reader1Error,
        Reader2Error,
        SerdeError,
        struct.error,
        EOFError,
        OSError,
        ValueError,
        KeyError,
        IndexError,
    )


def _open_reader(path: Path):
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise DatasetError(f"{path}: {MISSING_ROSBAGS}") from None
    path = Path(path)
    store = Stores.ROS1_NOETIC if path.suffix == ".bag" else Stores.ROS2_HUMBLE
    try:
        reader = AnyReader([path], default_typestore=get_typestore(store))
        reader.open()
    except _bag_errors() as exc:
        raise DatasetError(f"{path}: cannot read the bag ({type(exc).__name__}: {exc})") from exc
    return reader


def open_bag(
    path: str | Path,
    *,
    depth_scale: float | None = None,
    camera: Camera | None = None,
    undistort: bool = True,
    options: BagOptions | None = None,
) -> BagSequence:
    """Opens a ROS 1 / RealSense ``.bag`` file or a ROS 2 bag folder (see the module docstring).

    Args:
        depth_scale: depth units per metre, overriding the encoding's (1000 for 16UC1, 1 for 32FC1)
            or the RealSense Depth_Units option.
        camera: intrinsics (and distortion) overriding the CameraInfo topic.
        undistort: undistort frames when the camera has distortion coefficients.
        options: topic choices and ground truth.

    Raises:
        DatasetError: rosbags is missing, the bag is unreadable, a topic is missing, ambiguous or of
            an unsupported encoding, or the first frame fails the checks.
    """
    path = Path(path)
    if not path.exists():
        raise DatasetError(f"{path}: bag not found")
    reader = _open_reader(path)
    try:
        return BagSequence(path, reader, options or BagOptions(), depth_scale, camera, undistort)
    except DatasetError:
        reader.close()
        raise
    except _bag_errors() as exc:  # a bag that opens but whose records are damaged
        reader.close()
        raise DatasetError(f"{path}: cannot read the bag ({type(exc).__name__}: {exc})") from exc
