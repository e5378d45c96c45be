"""ROS 1 / ROS 2 bags the bag tests write themselves with ``rosbags`` (no ROS install)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from mgslam.types import Camera


class BagBuilder:
    """Collects messages, then writes them (in bag-time order) as a ROS 1 ``.bag`` or ROS 2 folder.

    Args:
        path: the ``.bag`` file (ROS 1) or the bag folder to create (ROS 2).
        ros2: write ROS 2 instead of ROS 1.
        mcap: ROS 2 storage is MCAP instead of sqlite3.
    """

    def __init__(self, path: Path, ros2: bool, mcap: bool = False) -> None:
        self.path, self.ros2, self.mcap = Path(path), ros2, mcap
        self.store = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
        self.types = self.store.types
        self.messages: list[tuple[str, str, int, object]] = []  # topic, msgtype, bag time ns, msg

    def _header(self, stamp_s: float, frame_id: str = "camera_color_optical_frame"):
        ns = round(stamp_s * 1e9)
        stamp = self.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        if self.ros2:
            return self.types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)
        return self.types["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame_id)

    def add(self, topic: str, msg: object, stamp_s: float) -> None:
        self.messages.append((topic, msg.__msgtype__, round(stamp_s * 1e9), msg))

    def image(
        self, topic: str, stamp_s: float, array: np.ndarray, encoding: str, bigendian: bool = False
    ) -> None:
        array = np.ascontiguousarray(array)
        if bigendian:
            array = array.astype(array.dtype.newbyteorder(">"))
        height, width = array.shape[:2]
        data = np.frombuffer(array.tobytes(), dtype=np.uint8)
        msg = self.types["sensor_msgs/msg/Image"](
            header=self._header(stamp_s),
            height=height,
            width=width,
            encoding=encoding,
            is_bigendian=int(bigendian),
            step=data.size // height,
            data=data,
        )
        self.add(topic, msg, stamp_s)

    def compressed(self, topic: str, stamp_s: float, payload: bytes, fmt: str) -> None:
        msg = self.types["sensor_msgs/msg/CompressedImage"](
            header=self._header(stamp_s), format=fmt, data=np.frombuffer(payload, dtype=np.uint8)
        )
        self.add(topic, msg, stamp_s)

    def camera_info(
        self,
        topic: str,
        stamp_s: float,
        camera: Camera,
        model: str = "plumb_bob",
        projection: Camera | None = None,
    ) -> None:
        """CameraInfo of ``camera``; P holds ``projection`` (the rectified camera) when given, else K."""
        d = np.array(camera.distortion or (0.0,) * 5, dtype=np.float64)
        k = camera.K.reshape(-1)
        p = np.hstack([(projection or camera).K, np.zeros((3, 1))]).reshape(-1)
        fields = dict(
            header=self._header(stamp_s),
            height=camera.height,
            width=camera.width,
            distortion_model=model,
            binning_x=0,
            binning_y=0,
            roi=self.types["sensor_msgs/msg/RegionOfInterest"](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
            ),
        )
        names = ("d", "k", "r", "p") if self.ros2 else ("D", "K", "R", "P")
        fields.update(zip(names, (d, k, np.eye(3).reshape(-1), p), strict=True))
        self.add(topic, self.types["sensor_msgs/msg/CameraInfo"](**fields), stamp_s)

    def _pose(self, world_from_cam: np.ndarray):
        t = self.types
        x, y, z, w = Rotation.from_matrix(world_from_cam[:3, :3]).as_quat()
        return t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](*world_from_cam[:3, 3]),
            orientation=t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
        )

    def odometry(self, topic: str, stamp_s: float, world_from_cam: np.ndarray) -> None:
        t = self.types
        covariance = np.zeros(36)
        msg = t["nav_msgs/msg/Odometry"](
            header=self._header(stamp_s, "world"),
            child_frame_id="camera",
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=self._pose(world_from_cam), covariance=covariance
            ),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](
                    linear=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                    angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                ),
                covariance=covariance,
            ),
        )
        self.add(topic, msg, stamp_s)

    def pose(self, topic: str, stamp_s: float, world_from_cam: np.ndarray) -> None:
        t = self.types
        pose = self._pose(world_from_cam)
        self.add(
            topic,
            t["geometry_msgs/msg/PoseStamped"](header=self._header(stamp_s, "world"), pose=pose),
            stamp_s,
        )

    def float32(self, topic: str, stamp_s: float, value: float) -> None:
        self.add(topic, self.types["std_msgs/msg/Float32"](data=value), stamp_s)

    def write(self) -> Path:
        storage = StoragePlugin.MCAP if self.mcap else StoragePlugin.SQLITE3
        writer = Writer2(self.path, version=9, storage_plugin=storage) if self.ros2 else Writer1(self.path)
        serialize = self.store.serialize_cdr if self.ros2 else self.store.serialize_ros1
        with writer:
            connections = {}
            for topic, msgtype, ns, msg in sorted(self.messages, key=lambda m: m[2]):
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, msgtype, typestore=self.store)
                writer.write(connections[topic], ns, serialize(msg, msgtype))
        return self.path


def write_sequence_bag(sequence, path: Path, *, ros2: bool = True, prefix: str = "/camera") -> Path:
    """The frames of a loaded sequence as a bag: rgb8 colour, 32FC1 depth (metres), CameraInfo and
    (when the frames have one) a PoseStamped ground-truth topic, all stamped with the frame times."""
    bag = BagBuilder(path, ros2)
    bag.camera_info(f"{prefix}/color/camera_info", float(sequence.timestamps[0]), sequence.camera)
    for frame in sequence:
        bag.image(f"{prefix}/color/image_raw", frame.timestamp, frame.rgb, "rgb8")
        bag.image(f"{prefix}/depth/image_rect_raw", frame.timestamp, frame.depth.astype(np.float32), "32FC1")
        if frame.world_from_cam is not None:
            bag.pose("/ground_truth/pose", frame.timestamp, frame.world_from_cam)
    return bag.write()


def png_bytes(image: np.ndarray) -> bytes:
    ok, encoded = cv2.imencode(".png", image)
    assert ok
    return encoded.tobytes()
