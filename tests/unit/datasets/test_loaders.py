"""Each loader on tiny data sets written into tmp_path."""

import numpy as np
import pytest
from tests.unit.datasets.writers import (
    CAMERA,
    HEIGHT,
    WIDTH,
    median_reprojection_residual_m,
    plane_depth,
    poses,
    random_rgb,
    write_common,
    write_icl,
    write_replica,
    write_scannet,
    write_tum,
)

from mgslam.datasets import detect_format, open_sequence
from mgslam.errors import DatasetError
from mgslam.io.images import read_depth
from mgslam.types import Camera


def test_common_layout_frames_are_lazy_indexable_sized_and_consistent(tmp_path):
    root = write_common(tmp_path / "seq", n=4, semantics=True)
    seq = open_sequence(root)
    assert seq.format_name == "common" and len(seq) == 4 and seq.camera == CAMERA
    assert seq.has_semantics and seq.depth_scale == 5000.0
    frames = list(seq)
    assert [f.index for f in frames] == [0, 1, 2, 3]
    np.testing.assert_allclose(seq.timestamps, np.arange(4) / 30.0, atol=1e-6)
    last = seq[-1]
    assert last.index == 3 and last.rgb.shape == (HEIGHT, WIDTH, 3) and last.rgb.dtype == np.uint8
    assert last.depth.dtype == np.float32 and last.semantics.dtype == np.uint8
    assert np.all(last.semantics[:, 3] == 4) and np.all(last.semantics[-1, :3] == 1)
    np.testing.assert_allclose(last.world_from_cam, poses(4)[3], atol=1e-6)
    np.testing.assert_allclose(last.depth, plane_depth(poses(4)[3]), atol=1e-3)  # 0.2 mm units
    assert median_reprojection_residual_m(frames[0], frames[3], seq.camera) < 5e-3
    with pytest.raises(IndexError):
        seq[4]


def test_tum_association_picks_the_nearest_depth_within_20ms(tmp_path):
    rgb = np.array([0.000, 0.033, 0.066, 0.100])
    # rgb 0 has depth at +5 ms and +15 ms (nearest wins); rgb 2's only depth is 25 ms away (dropped).
    depth = np.array([0.005, 0.015, 0.040, 0.091, 0.116])
    root = write_tum(
        tmp_path / "rgbd_dataset_freiburg3_test", rgb, depth, gt_stamps=np.arange(-0.05, 0.2, 0.01)
    )
    seq = open_sequence(root, camera=CAMERA)
    assert seq.format_name == "tum" and len(seq) == 3
    np.testing.assert_allclose(seq.timestamps, [0.0, 0.033, 0.1])
    assert [fs.depth.name for fs in seq.files] == ["000000.png", "000002.png", "000003.png"]
    # depth k was written as 1 + 0.1 k metres
    np.testing.assert_allclose([seq[i].depth.mean() for i in range(3)], [1.0, 1.2, 1.3], atol=1e-3)
    # ground truth moves 0.1 m/s in x; interpolated at the colour timestamp 33 ms
    np.testing.assert_allclose(seq[1].world_from_cam[0, 3], 0.1 * (0.033 + 0.05), atol=1e-6)


def test_tum_uses_associations_txt_and_the_freiburg_calibration(tmp_path):
    root = write_tum(tmp_path / "rgbd_dataset_freiburg1_x", [0.0, 0.033], [0.001, 0.034])
    (root / "associations.txt").write_text("0.0 rgb/000001.png 0.034 depth/000000.png\n")
    with pytest.raises(DatasetError, match="intrinsics are for 640x480 images"):
        open_sequence(root)  # the fr1 calibration is for 640x480, the fixture is 32x24
    seq = open_sequence(root, camera=CAMERA)
    assert len(seq) == 1 and seq.files[0].rgb.name == "000001.png" and seq.files[0].depth.name == "000000.png"
    assert seq.timestamp_source == "associations.txt"


def test_replica_reads_cam_params_poses_and_depth_scale(tmp_path):
    root = write_replica(tmp_path / "Replica" / "room0", n=3)
    assert detect_format(root) == "replica"
    seq = open_sequence(root)
    assert (
        seq.format_name == "replica" and len(seq) == 3 and seq.camera == CAMERA and seq.depth_scale == 6553.5
    )
    np.testing.assert_allclose(seq[2].world_from_cam, poses(3)[2], atol=1e-8)
    np.testing.assert_allclose(seq[2].depth, plane_depth(poses(3)[2]), atol=2e-4)
    np.testing.assert_allclose(seq.timestamps, np.arange(3) / 30.0)


def test_replica_without_cam_params_uses_the_nice_slam_camera(tmp_path):
    root = write_replica(tmp_path / "room0", n=2, cam_params=False)
    with pytest.raises(DatasetError, match="intrinsics are for 1200x680 images"):
        open_sequence(root)
    assert open_sequence(root, camera=CAMERA).camera == CAMERA


def test_scannet_resizes_colour_to_depth_and_marks_invalid_poses(tmp_path):
    root = write_scannet(tmp_path / "scene0000_00", n=3, invalid_pose=1)
    seq = open_sequence(root)
    assert seq.format_name == "scannet" and seq.depth_scale == 1000.0 and seq.camera == CAMERA
    frame = seq[0]
    assert frame.rgb.shape == (HEIGHT, WIDTH, 3)
    np.testing.assert_allclose(frame.depth, plane_depth(poses(3)[0]), atol=1e-3)  # mm units
    assert seq[1].world_from_cam is None and seq[2].world_from_cam is not None
    stamps, gt = seq.ground_truth()
    np.testing.assert_allclose(stamps, [0.0, 2 / 30.0])
    np.testing.assert_allclose(gt[1], poses(3)[2], atol=1e-8)


def test_scannet_falls_back_to_scaled_colour_intrinsics(tmp_path):
    root = write_scannet(tmp_path / "scene", n=2)
    (root / "intrinsic" / "intrinsic_depth.txt").unlink()
    cam = open_sequence(root).camera
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == pytest.approx((CAMERA.fx, CAMERA.fy, CAMERA.cx, CAMERA.cy))


def test_icl_nuim_poses_are_converted_to_the_opencv_camera(tmp_path, rng):
    world_from_cam = poses(3)
    root = write_icl(
        tmp_path / "living_room_traj0_frei_png",
        world_from_cam,
        [plane_depth(T) for T in world_from_cam],
        [random_rgb(rng) for _ in world_from_cam],
    )
    seq = open_sequence(root, camera=CAMERA)
    assert seq.format_name == "icl-nuim" and len(seq) == 3 and seq.depth_scale == 5000.0
    np.testing.assert_allclose(seq.timestamps, np.array([1, 2, 3]) / 30.0)
    for i, frame in enumerate(seq):
        np.testing.assert_allclose(frame.world_from_cam, world_from_cam[i], atol=1e-6)
        assert np.linalg.det(frame.world_from_cam[:3, :3]) == pytest.approx(1.0)


def test_overrides_replace_depth_scale_and_intrinsics(tmp_path):
    root = write_common(tmp_path / "seq", n=2, depth_scale=1000.0)
    raw = read_depth(root / "depth" / "000000.png", 1.0)
    seq = open_sequence(root, depth_scale=500.0)
    np.testing.assert_allclose(seq[0].depth, raw / 500.0)
    other = Camera(28.0, 29.0, 16.0, 12.0, WIDTH, HEIGHT)
    assert open_sequence(root, camera=other).camera == other
