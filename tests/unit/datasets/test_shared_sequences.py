"""The three ../shared/data sequences: counts, intrinsics, and poses that agree with the depth."""

import numpy as np
import pytest
from tests.unit.datasets.writers import median_reprojection_residual_m, write_icl

from mgslam.datasets import open_sequence
from mgslam.datasets.icl_nuim import icl_to_opencv

pytestmark = pytest.mark.shared_data


def test_icl_office_kt0_opens_with_exact_ground_truth(shared_sequence):
    seq = open_sequence(shared_sequence("icl_office_kt0"))
    assert seq.format_name == "common" and len(seq) == 400 and not seq.undistorting
    cam = seq.camera
    assert (cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height) == (481.2, 480.0, 319.5, 239.5, 640, 480)
    assert seq.depth_scale == 5000.0 and seq.frames_with_ground_truth() == 400
    f0, f5 = seq[0], seq[5]
    np.testing.assert_allclose(f5.timestamp - f0.timestamp, 5 / 30.0, atol=1e-5)
    residual = median_reprojection_residual_m(f0, f5, cam)
    assert residual < 3e-3, residual  # README: 1.6 mm


def test_icl_nuim_raw_layout_needs_the_y_flip(shared_sequence, tmp_path):
    """Frames 0 and 5 of office kt0 written back in ICL-NUIM's own convention and read by its loader."""
    shared = open_sequence(shared_sequence("icl_office_kt0"))
    frames = [shared[0], shared[5]]
    poses = np.stack([f.world_from_cam for f in frames])
    root = write_icl(
        tmp_path / "office_traj0_frei_png", poses, [f.depth for f in frames], [f.rgb for f in frames]
    )
    seq = open_sequence(root)
    assert seq.format_name == "icl-nuim" and seq.camera == shared.camera
    good = median_reprojection_residual_m(seq[0], seq[1], seq.camera)
    assert good < 3e-3, good
    raw = [seq[0], seq[1]]
    for frame in raw:  # the ICL-NUIM poses as stored, without the conversion
        frame.world_from_cam = icl_to_opencv(frame.world_from_cam)
    wrong = median_reprojection_residual_m(raw[0], raw[1], seq.camera)
    assert wrong > 5 * good and wrong > 0.01, (good, wrong)


def test_tum_fr1_rpy_is_undistorted_with_interpolated_ground_truth(shared_sequence):
    seq = open_sequence(shared_sequence("tum_fr1_rpy"))
    assert len(seq) == 300 and seq.undistorting and seq.camera.distortion is None
    assert seq.raw_camera.distortion == pytest.approx((0.262383, -0.953104, -0.005358, 0.002628, 1.163314))
    assert seq.camera.fx == pytest.approx(517.306408) and seq.depth_scale == 5000.0
    assert seq.timestamp_source == "associations.txt"
    stamps, _ = seq.ground_truth()
    assert len(stamps) == 1197 and seq.frames_with_ground_truth() == 300
    residual = median_reprojection_residual_m(seq[0], seq[1], seq.camera)
    assert residual < 0.012, residual  # README: 4.1 mm median over the sequence for k = 1


def test_aicl_livingroom_has_no_ground_truth(shared_sequence):
    seq = open_sequence(shared_sequence("aicl_livingroom1_micro"))
    assert len(seq) == 211 and seq.depth_scale == 1000.0 and seq.camera.fx == 525.0
    assert seq.ground_truth() is None and seq[3].world_from_cam is None
