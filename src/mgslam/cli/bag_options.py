"""The ROS bag options of ``mgslam run`` and ``mgslam info``: topic choices and ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_bag_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds ``--rgb-topic``, ``--depth-topic``, ``--camera-info-topic``, ``--pose-topic`` and
    ``--ground-truth``."""
    group = parser.add_argument_group(
        "ROS bag input", "for a .bag file (ROS 1, RealSense) or a ROS 2 bag folder; topics are autodetected"
    )
    group.add_argument(
        "--rgb-topic", metavar="TOPIC", help="colour sensor_msgs/Image or CompressedImage topic"
    )
    group.add_argument("--depth-topic", metavar="TOPIC", help="depth Image topic (16UC1 mm, 32FC1 m)")
    group.add_argument(
        "--camera-info-topic", metavar="TOPIC", help="sensor_msgs/CameraInfo of the colour camera"
    )
    group.add_argument("--pose-topic", metavar="TOPIC", help="ground-truth PoseStamped or Odometry topic")
    group.add_argument(
        "--ground-truth", type=Path, metavar="FILE", help="ground truth as a TUM trajectory file"
    )


def bag_options(args: argparse.Namespace):
    """The :class:`~mgslam.datasets.rosbag.BagOptions` the parsed arguments ask for."""
    from mgslam.datasets.rosbag import BagOptions

    return BagOptions(
        rgb_topic=args.rgb_topic,
        depth_topic=args.depth_topic,
        camera_info_topic=args.camera_info_topic,
        pose_topic=args.pose_topic,
        ground_truth=args.ground_truth,
    )


def topics_line(sequence) -> str | None:
    """``bag topics: ...`` naming the topics a bag sequence reads, ``None`` for other sequences."""
    describe = getattr(sequence, "topics_in_use", None)
    return None if describe is None else f"bag topics: {describe()}"
