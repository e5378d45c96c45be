"""ROS 1 / ROS 2 / RealSense bags written by the tests: frames, intrinsics, depth units, association,
distortion, topic autodetection and ambiguity, ground truth, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from tests.unit.datasets.bag_writers import BagBuilder, png_bytes
from tests.unit.datasets.writers import CAMERA, plane_depth, poses, random_rgb

from mgslam.cli import main
from mgslam.datasets import open_sequence
from mgslam.datasets.rosbag import BagOptions, is_bag
from mgslam.datasets.undistort import Undistorter
from mgslam.errors import DatasetError
from mgslam.io.trajectory import write_tum_trajectory
from mgslam.types import Camera

N = 4
STAMPS = 100.0 + np.arange(N) / 30.0


def _scene(rng):
    world_from_cam = poses(N)
    return world_from_cam, [random_rgb(rng) for _ in range(N)], [plane_depth(p) for p in world_from_cam]


def _bag_path(tmp_path, ros2):
    return tmp_path / ("bag2" if ros2 else "scene.bag")


def _write_basic(
    tmp_path,
    rng,
    *,
    ros2=True,
    mcap=False,
    depth="16UC1",
    colour="rgb8",
    camera=CAMERA,
    pose=True,
    depth_dt=0.0,
    prefix="/camera",
):
    world_from_cam, rgbs, depths = _scene(rng)
    bag = BagBuilder(_bag_path(tmp_path, ros2), ros2, mcap)
    bag.camera_info(f"{prefix}/color/camera_info", STAMPS[0], camera)
    for t, pose_i, rgb, d in zip(STAMPS, world_from_cam, rgbs, depths, strict=True):
        if colour == "bgr8":
            bag.image(f"{prefix}/color/image_raw", t, rgb[:, :, ::-1], "bgr8")
        elif colour == "mono8":
            bag.image(f"{prefix}/color/image_raw", t, rgb[:, :, 0], "mono8")
        elif colour == "rgba8":
            bag.image(
                f"{prefix}/color/image_raw", t, np.dstack([rgb, np.full(rgb.shape[:2], 7, np.uint8)]), "rgba8"
            )
        else:
            bag.image(f"{prefix}/color/image_raw", t, rgb, colour)
        if depth == "16UC1":
            bag.image(
                f"{prefix}/depth/image_raw", t + depth_dt, np.round(d * 1000).astype(np.uint16), "16UC1"
            )
        else:
            bag.image(f"{prefix}/depth/image_raw", t + depth_dt, d, "32FC1")
        if pose:
            bag.pose("/vicon/camera", t, pose_i)
    return bag.write(), world_from_cam, rgbs, depths


@pytest.mark.parametrize(("ros2", "mcap"), [(False, False), (True, False), (True, True)])
def test_bag_frames_intrinsics_depth_and_ground_truth(tmp_path, rng, ros2, mcap):
    path, world_from_cam, rgbs, depths = _write_basic(tmp_path, rng, ros2=ros2, mcap=mcap)
    assert any(p.suffix == (".mcap" if mcap else ".db3") for p in path.iterdir()) if ros2 else path.is_file()
    assert is_bag(path)
    seq = open_sequence(path)
    assert seq.format_name == ("rosbag2" if ros2 else "rosbag1")
    assert len(seq) == N and seq.depth_scale == 1000.0
    assert seq.camera == CAMERA and seq.camera_source == "CameraInfo on /camera/color/camera_info"
    assert seq.topics == {
        "rgb": "/camera/color/image_raw",
        "depth": "/camera/depth/image_raw",
        "camera_info": "/camera/color/camera_info",
        "pose": "/vicon/camera",
    }
    np.testing.assert_allclose(seq.timestamps, STAMPS, atol=1e-9)
    for i, frame in enumerate(seq):
        np.testing.assert_array_equal(frame.rgb, rgbs[i])
        assert frame.depth.dtype == np.float32
        np.testing.assert_allclose(frame.depth, depths[i], atol=0.5e-3 + 1e-6)  # mm quantisation
        np.testing.assert_allclose(frame.world_from_cam, world_from_cam[i], atol=1e-9)
    gt_stamps, gt = seq.ground_truth()
    np.testing.assert_allclose(gt_stamps, STAMPS, atol=1e-9)
    np.testing.assert_allclose(gt, world_from_cam, atol=1e-9)
    assert seq.name == ("bag2" if ros2 else "scene")


@pytest.mark.parametrize("colour", ["bgr8", "mono8", "rgba8"])
def test_colour_encodings(tmp_path, rng, colour):
    path, _, rgbs, _ = _write_basic(tmp_path, rng, colour=colour)
    frame = open_sequence(path)[1]
    expected = np.repeat(rgbs[1][:, :, :1], 3, axis=2) if colour == "mono8" else rgbs[1]
    np.testing.assert_array_equal(frame.rgb, expected)


def test_depth_32fc1_in_metres_with_nan_as_invalid_and_big_endian_16uc1(tmp_path, rng):
    depth = plane_depth(poses(1)[0])
    holed = depth.copy()
    holed[3, 4] = np.nan
    bag = BagBuilder(tmp_path / "b", True)
    bag.camera_info("/cam/camera_info", STAMPS[0], CAMERA)
    bag.image("/cam/image", STAMPS[0], random_rgb(rng), "rgb8")
    bag.image("/cam/depth", STAMPS[0], holed, "32FC1")
    seq = open_sequence(bag.write())
    frame = seq[0]
    assert seq.depth_scale == 1.0 and frame.depth[3, 4] == 0.0
    ok = np.isfinite(holed)
    np.testing.assert_array_equal(frame.depth[ok], depth[ok])  # float metres pass through exactly

    bag = BagBuilder(tmp_path / "be", True)
    bag.camera_info("/cam/camera_info", STAMPS[0], CAMERA)
    bag.image("/cam/image", STAMPS[0], random_rgb(rng), "rgb8")
    bag.image("/cam/depth", STAMPS[0], np.full(depth.shape, 1234, np.uint16), "16UC1", bigendian=True)
    np.testing.assert_allclose(open_sequence(bag.write())[0].depth, 1.234, rtol=1e-6)


def test_depth_scale_override_and_compressed_images(tmp_path, rng):
    rgb = random_rgb(rng)
    bag = BagBuilder(tmp_path / "c", True)
    bag.camera_info("/cam/camera_info", STAMPS[0], CAMERA)
    bag.compressed(
        "/cam/image/compressed", STAMPS[0], png_bytes(rgb[:, :, ::-1]), "rgb8; png compressed bgr8"
    )
    depth_png = png_bytes(np.full((CAMERA.height, CAMERA.width), 2000, np.uint16))
    header = b"\x00" * 12  # compressed_depth_image_transport's ConfigHeader
    bag.compressed("/cam/depth/compressedDepth", STAMPS[0], header + depth_png, "16UC1; compressedDepth png")
    path = bag.write()
    frame = open_sequence(path)[0]
    np.testing.assert_array_equal(frame.rgb, rgb)
    np.testing.assert_allclose(frame.depth, 2.0)
    assert np.allclose(open_sequence(path, depth_scale=4000.0)[0].depth, 0.5)


def test_association_by_header_stamp(tmp_path, rng):
    bag = BagBuilder(tmp_path / "a", True)
    bag.camera_info("/cam/camera_info", 0.0, CAMERA)
    colour_t = [1.0, 1.1, 1.2, 1.3]
    depth_t = [1.005, 1.116, 1.19, 1.25, 1.6]  # 1.3 has no depth within 0.02 s; 1.25 is 0.05 away
    for k, t in enumerate(colour_t):
        bag.image("/cam/image", t, np.full((CAMERA.height, CAMERA.width, 3), k, np.uint8), "rgb8")
    for k, t in enumerate(depth_t):
        bag.image("/cam/depth", t, np.full((CAMERA.height, CAMERA.width), 1000 + 100 * k, np.uint16), "16UC1")
    seq = open_sequence(bag.write())
    np.testing.assert_allclose(seq.timestamps, [1.0, 1.1, 1.2])
    assert [int(seq[i].rgb[0, 0, 0]) for i in range(3)] == [0, 1, 2]
    np.testing.assert_allclose([seq[i].depth[0, 0] for i in range(3)], [1.0, 1.1, 1.2], rtol=1e-6)


def test_camera_info_distortion_is_undistorted_like_the_file_loaders(tmp_path, rng):
    distorted = Camera(
        CAMERA.fx,
        CAMERA.fy,
        CAMERA.cx,
        CAMERA.cy,
        CAMERA.width,
        CAMERA.height,
        (0.1, -0.05, 0.001, 0.002, 0.0),
    )
    path, _, rgbs, depths = _write_basic(tmp_path, rng, camera=distorted, depth="32FC1")
    seq = open_sequence(path)
    assert seq.raw_camera.distortion == distorted.distortion and seq.camera.distortion is None
    assert seq.undistorting
    undistorter = Undistorter(distorted)
    np.testing.assert_array_equal(seq[2].rgb, undistorter.rgb(rgbs[2]))
    np.testing.assert_array_equal(seq[2].depth, undistorter.nearest(depths[2]))
    kept = open_sequence(path, undistort=False)
    np.testing.assert_array_equal(kept[2].rgb, rgbs[2])
    bag = BagBuilder(tmp_path / "fisheye", True)
    bag.camera_info("/cam/camera_info", STAMPS[0], distorted, model="equidistant")
    bag.image("/cam/image", STAMPS[0], rgbs[0], "rgb8")
    bag.image("/cam/depth", STAMPS[0], depths[0], "32FC1")
    with pytest.raises(DatasetError, match="distortion model 'equidistant' is not supported"):
        open_sequence(bag.write())


def _two_camera_bag(tmp_path, rng, compressed_only=False):
    bag = BagBuilder(tmp_path / "two", True)
    rgb = random_rgb(rng)
    for cam in ("/left", "/right"):
        bag.camera_info(f"{cam}/camera_info", STAMPS[0], CAMERA)
        if not compressed_only or cam == "/left":
            bag.image(f"{cam}/image_raw", STAMPS[0], rgb, "rgb8")
    bag.compressed("/left/image_raw/compressed", STAMPS[0], png_bytes(rgb), "png")
    bag.image("/left/depth", STAMPS[0], np.full(rgb.shape[:2], 1500, np.uint16), "16UC1")
    return bag.write()


def test_topic_autodetection_ambiguity_and_choice(tmp_path, rng):
    path = _two_camera_bag(tmp_path, rng)
    with pytest.raises(
        DatasetError,
        match=r"several colour image topics: /left/image_raw, /right/image_raw; "
        r"choose one with --rgb-topic",
    ):
        open_sequence(path)
    seq = open_sequence(path, bag=BagOptions(rgb_topic="/right/image_raw"))
    assert seq.topics["rgb"] == "/right/image_raw" and seq.topics["camera_info"] == "/right/camera_info"
    with pytest.raises(DatasetError, match="--rgb-topic /left/depth has encoding 16UC1"):
        open_sequence(path, bag=BagOptions(rgb_topic="/left/depth"))
    with pytest.raises(DatasetError, match="--camera-info-topic /nope is not a CameraInfo topic"):
        open_sequence(path, bag=BagOptions(rgb_topic="/left/image_raw", camera_info_topic="/nope"))
    # the raw Image is preferred over its compressed republication
    seq = open_sequence(_two_camera_bag(tmp_path / "x", rng, compressed_only=True))
    assert seq.topics["rgb"] == "/left/image_raw" and seq.topics["camera_info"] == "/left/camera_info"


def test_ground_truth_from_a_tum_file(tmp_path, rng):
    path, world_from_cam, *_ = _write_basic(tmp_path, rng, pose=False)
    assert open_sequence(path).ground_truth() is None
    gt_file = tmp_path / "groundtruth.txt"
    write_tum_trajectory(gt_file, STAMPS, world_from_cam)
    seq = open_sequence(path, bag=BagOptions(ground_truth=gt_file))
    np.testing.assert_allclose(seq[3].world_from_cam, world_from_cam[3], atol=1e-6)
    assert seq.frames_with_ground_truth() == N


def test_ground_truth_from_an_odometry_topic(tmp_path, rng):
    path, world_from_cam, rgbs, depths = _write_basic(tmp_path, rng, pose=False)
    bag = BagBuilder(tmp_path / "odom", True)
    bag.camera_info("/cam/camera_info", STAMPS[0], CAMERA)
    for t, pose_i, rgb, d in zip(STAMPS, world_from_cam, rgbs, depths, strict=True):
        bag.image("/cam/image", t, rgb, "rgb8")
        bag.image("/cam/depth", t, d, "32FC1")
        bag.odometry("/odom", t, pose_i)
        bag.odometry("/odom_filtered", t, pose_i)
    path = bag.write()
    assert open_sequence(path).ground_truth() is None  # two pose topics: none unless one is chosen
    seq = open_sequence(path, bag=BagOptions(pose_topic="/odom"))
    np.testing.assert_allclose(seq[2].world_from_cam, world_from_cam[2], atol=1e-9)
    with pytest.raises(DatasetError, match="--pose-topic /cam/image is not a PoseStamped/Odometry topic"):
        open_sequence(path, bag=BagOptions(pose_topic="/cam/image"))


def test_rectified_topic_uses_the_projection_matrix(tmp_path, rng):
    raw = Camera(30.0, 30.0, 15.5, 11.5, CAMERA.width, CAMERA.height, (0.1, -0.05, 0.0, 0.0, 0.0))
    rectified = Camera(28.0, 28.5, 15.0, 11.0, CAMERA.width, CAMERA.height)
    bag = BagBuilder(tmp_path / "rect", True)
    bag.camera_info("/cam/camera_info", 0.0, raw, projection=rectified)
    bag.image("/cam/image_rect_color", 1.0, random_rgb(rng), "rgb8")
    bag.image("/cam/depth", 1.0, np.full((CAMERA.height, CAMERA.width), 1500, np.uint16), "16UC1")
    seq = open_sequence(bag.write())
    assert seq.camera == rectified and not seq.undistorting


def test_realsense_bag_topics_and_depth_units(tmp_path, rng):
    """A RealSense recording is a ROS 1 bag with /device_0/... topics and a Depth_Units option."""
    _, rgbs, depths = _scene(rng)
    bag = BagBuilder(tmp_path / "d435.bag", ros2=False)
    colour, depth = "/device_0/sensor_1/Color_0", "/device_0/sensor_0/Depth_0"
    bag.float32("/device_0/sensor_0/option/Depth_Units/value", 0.0, 0.0001)  # 0.1 mm units
    bag.camera_info(f"{colour}/info/camera_info", 0.0, CAMERA, model="Brown Conrady")
    bag.camera_info(f"{depth}/info/camera_info", 0.0, CAMERA, model="Brown Conrady")
    for t, rgb, d in zip(STAMPS, rgbs, depths, strict=True):
        bag.image(f"{colour}/image/data", t, rgb, "rgb8")
        bag.image(f"{depth}/image/data", t, np.round(d * 10000).astype(np.uint16), "mono16")
    seq = open_sequence(bag.write())
    assert seq.format_name == "realsense" and seq.depth_scale == pytest.approx(10000.0)
    assert seq.topics["camera_info"] == f"{colour}/info/camera_info"
    np.testing.assert_allclose(seq[1].depth, depths[1], atol=0.6e-4)
    np.testing.assert_array_equal(seq[1].rgb, rgbs[1])


def test_depth_not_registered_to_colour_is_refused(tmp_path, rng):
    """Raw RealSense depth has its own intrinsics: using it with the colour camera would be wrong."""
    bag = BagBuilder(tmp_path / "raw.bag", ros2=False)
    colour, depth = "/device_0/sensor_1/Color_0", "/device_0/sensor_0/Depth_0"
    bag.camera_info(f"{colour}/info/camera_info", 0.0, CAMERA)
    depth_camera = Camera(28.0, 28.0, 15.9, 11.2, CAMERA.width, CAMERA.height)
    bag.camera_info(f"{depth}/info/camera_info", 0.0, depth_camera)
    bag.image(f"{colour}/image/data", 1.0, random_rgb(rng), "rgb8")
    bag.image(f"{depth}/image/data", 1.0, np.full((CAMERA.height, CAMERA.width), 1500, np.uint16), "16UC1")
    with pytest.raises(
        DatasetError, match=rf"raw.bag: depth on {depth}/image/data is not registered to colour"
    ):
        open_sequence(bag.write())


def test_bad_bags_name_the_file(tmp_path, rng):
    bag = BagBuilder(tmp_path / "noimage", True)
    bag.camera_info("/cam/camera_info", 0.0, CAMERA)
    with pytest.raises(DatasetError, match=r"noimage: no colour image topic found; image topics: none"):
        open_sequence(bag.write())
    bag = BagBuilder(tmp_path / "yuv", True)
    bag.camera_info("/cam/camera_info", 0.0, CAMERA)
    bag.image("/cam/image", 0.0, np.zeros((CAMERA.height, CAMERA.width * 2), np.uint8), "yuv422")
    bag.image("/cam/depth", 0.0, np.full((CAMERA.height, CAMERA.width), 1500, np.uint16), "16UC1")
    path = bag.write()
    with pytest.raises(
        DatasetError,
        match=r"no colour image topic found; image topics: /cam/depth \(16UC1\); "
        r"/cam/image \(yuv422\)",
    ):
        open_sequence(path)
    with pytest.raises(DatasetError, match="--rgb-topic /cam/image has encoding yuv422"):
        open_sequence(path, bag=BagOptions(rgb_topic="/cam/image"))


def test_corrupt_bag_is_one_line_and_exit_2(tmp_path, rng, capsys):
    good, *_ = _write_basic(tmp_path, rng, ros2=False)
    data = good.read_bytes()
    for name, content in (("garbage.bag", b"not a bag at all\n" * 10), ("cut.bag", data[: len(data) // 2])):
        bad = tmp_path / name
        bad.write_bytes(content)
        with pytest.raises(DatasetError, match=f"{bad}: cannot read the bag"):
            open_sequence(bad)
        assert main(["info", str(bad)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and err.startswith("mgslam info: error: ") and str(bad) in err


def test_info_describes_a_bag(tmp_path, rng, capsys):
    path, *_ = _write_basic(tmp_path, rng, ros2=True)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    flat = " ".join(out.split())
    for expected in (
        "format rosbag2",
        "frames 4",
        "fx 30 fy 30 cx 15.5 cy 11.5 (CameraInfo on /camera/color/camera_info)",
        "depth scale 1000 units per metre",
        "0.10 s, 30.0 Hz (timestamps from header stamps on /camera/color/image_raw)",
        "ground truth 4 poses, 4 of 4 frames have one",
        "topics in use rgb /camera/color/image_raw, depth /camera/depth/image_raw, "
        "camera_info /camera/color/camera_info, pose /vicon/camera",
        "topic /camera/color/image_raw sensor_msgs/msg/Image 4 messages, 30.0 Hz",
        "topic /camera/color/camera_info sensor_msgs/msg/CameraInfo 1 message",
    ):
        assert expected in flat, (expected, out)
    depth_median = float(out.split("depth range")[1].split("/")[1])
    assert 1.8 < depth_median < 2.3
    assert main(["info", str(path), "--rgb-topic", "/nope"]) == 2
    assert "--rgb-topic /nope is not an image topic" in capsys.readouterr().err


def test_missing_rosbags_is_one_sentence(tmp_path, monkeypatch, rng):
    import builtins

    path, *_ = _write_basic(tmp_path, rng)
    real_import = builtins.__import__

    def no_rosbags(name, *args, **kwargs):
        if name.startswith("rosbags"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_rosbags)
    with pytest.raises(
        DatasetError,
        match=r"bag2: reading ROS bags needs the optional package rosbags: "
        r"pip install 'mgslam\[bags\]'",
    ):
        open_sequence(path)


def test_compressed_colour_that_does_not_decode(tmp_path, rng):
    bag = BagBuilder(tmp_path / "badjpeg", True)
    bag.camera_info("/cam/camera_info", 0.0, CAMERA)
    bag.compressed("/cam/image/compressed", 1.0, b"\xff\xd8 broken", "jpeg")
    bag.image("/cam/depth", 1.0, np.full((CAMERA.height, CAMERA.width), 1500, np.uint16), "16UC1")
    with pytest.raises(DatasetError, match=r"badjpeg /cam/image/compressed at 1.000000 s: cannot decode"):
        open_sequence(bag.write())
