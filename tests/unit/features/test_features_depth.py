"""Depth association: keypoint depth checks and robust 3D line fits (closed-form scenes + ICL)."""

import feature_scenes as fs
import numpy as np
import pytest

from mgslam.config.features import DepthAssociationConfig
from mgslam.datasets import open_sequence
from mgslam.features import LineFeatures, PointFeatures, associate_point_depth, extract, lift_lines
from mgslam.types import Camera

CAM = Camera(fx=500.0, fy=500.0, cx=319.5, cy=239.5, width=640, height=480)
CONFIG = DepthAssociationConfig()


def _points_at(xy) -> PointFeatures:
    xy = np.asarray(xy, np.float32).reshape(-1, 2)
    n = len(xy)
    return PointFeatures(
        keypoints_px=xy,
        octave=np.zeros(n, np.int32),
        response=np.ones(n, np.float32),
        angle_deg=np.zeros(n, np.float32),
        descriptors=np.zeros((n, 32), np.uint8),
        depth_m=np.zeros(n, np.float32),
        points_in_cam=np.zeros((n, 3), np.float32),
    )


def _lines_at(segs) -> LineFeatures:
    segs = np.asarray(segs, np.float32).reshape(-1, 4)
    return LineFeatures.from_segments(
        segs, np.zeros(len(segs), np.int32), np.zeros((len(segs), 32), np.uint8)
    )


def _tilted_plane_depth(a_deg: float = 30.0, d: float = 2.0) -> np.ndarray:
    """Depth of the plane n·X = d, n = (0, -sin a, cos a): z = d / (cos a − sin a · y_n)."""
    a = np.radians(a_deg)
    v, _ = np.mgrid[0:480, 0:640].astype(np.float64)
    y_n = (v - CAM.cy) / CAM.fy
    return (d / (np.cos(a) - np.sin(a) * y_n)).astype(np.float32)


def test_point_depth_closed_form_and_validity_checks():
    depth = _tilted_plane_depth()
    depth[:, 400:] = 6.0  # a far wall: discontinuity at column 400
    depth[300:, :100] = 0.0  # a hole
    depth[:50, 200:300] = 12.0  # beyond max_depth_m
    pts = _points_at([[100, 100], [320, 240], [399.6, 200], [50, 350], [250, 20], [500, 200]])
    associate_point_depth(pts, depth, CAM, CONFIG)
    z = pts.depth_m
    assert z[0] == pytest.approx(depth[100, 100]) and z[1] == pytest.approx(depth[240, 320])
    assert z[2] == 0  # 3×3 neighbourhood straddles the discontinuity
    assert z[3] == 0 and z[4] == 0  # hole, out of range
    assert z[5] == pytest.approx(6.0)
    x = (100 - CAM.cx) / CAM.fx * z[0]
    np.testing.assert_allclose(pts.points_in_cam[0], [x, (100 - CAM.cy) / CAM.fy * z[0], z[0]], rtol=1e-6)
    np.testing.assert_array_equal(pts.points_in_cam[2], 0)


def test_line_on_a_plane_is_exact():
    depth = _tilted_plane_depth()
    lines = _lines_at([[100, 50, 500, 400], [600, 30, 40, 60]])
    lift_lines(lines, depth, CAM, CONFIG)
    assert lines.valid_3d.all()
    for i, (x0, y0, x1, y1) in enumerate(lines.endpoints_px):
        for (u, v), p in [
            ((x0, y0), lines.endpoints_in_cam[i, :3]),
            ((x1, y1), lines.endpoints_in_cam[i, 3:]),
        ]:
            z = 2.0 / (np.cos(np.radians(30)) - np.sin(np.radians(30)) * (v - CAM.cy) / CAM.fy)
            np.testing.assert_allclose(
                p, [(u - CAM.cx) / CAM.fx * z, (v - CAM.cy) / CAM.fy * z, z], atol=2e-3
            )
    assert np.all(lines.endpoint_sigma_m > 0) and np.all(lines.endpoint_sigma_m < 0.01)
    np.testing.assert_allclose(lines.inlier_ratio, 1.0)


def test_samples_across_a_depth_discontinuity_are_rejected():
    depth = np.full((480, 640), 2.0, np.float32)
    depth[:, 380:] = 3.5  # the segment's right 40 % sees the background
    lines = _lines_at([[100, 240, 567, 240]])
    lift_lines(lines, depth, CAM, CONFIG)
    assert lines.valid_3d[0]
    assert lines.inlier_ratio[0] == pytest.approx(0.6, abs=0.05)
    np.testing.assert_allclose(lines.endpoints_in_cam[0, [2, 5]], [2.0, 2.0], atol=1e-4)
    # Three surfaces of a third each: no majority line → no 3D.
    depth[:, 256:411] = 2.7
    lift_lines(lines, depth, CAM, CONFIG)
    assert not lines.valid_3d[0] and np.all(lines.endpoints_in_cam[0] == 0)


def test_all_zero_depth_gives_no_3d():
    lines = _lines_at([[100, 240, 500, 240]])
    lift_lines(lines, np.zeros((480, 640), np.float32), CAM, CONFIG)
    assert not lines.valid_3d.any() and lines.inlier_ratio[0] == 0


def test_uncertainty_tracks_depth_noise(rng):
    # Plane z = 2 with 1 cm depth noise: the reported endpoint σ matches the observed scatter.
    errors, sigmas = [], []
    for _ in range(40):
        depth = (2.0 + rng.normal(0, 0.01, (480, 640))).astype(np.float32)
        lines = _lines_at([[100, 200, 500, 260]])
        lift_lines(lines, depth, CAM, DepthAssociationConfig(line_inlier_m=0.02))
        assert lines.valid_3d[0]
        errors.append(lines.endpoints_in_cam[0, 2] - 2.0)
        sigmas.append(lines.endpoint_sigma_m[0, 0])
    ratio = np.std(errors) / np.median(sigmas)
    assert 0.5 < ratio < 2.0


@pytest.mark.parametrize("yaw_deg, position", [(0.0, (0.0, 0.0, 0.0)), (12.0, (0.3, -0.2, 0.4))])
def test_line_endpoints_on_a_noise_free_plane_scene(yaw_deg, position):
    scene = fs.office_scene()
    pose = fs.look_pose(yaw_deg, position)
    rgb, depth = fs.render(scene, pose)
    lines = extract(rgb, depth, fs.CAMERA).lines
    assert len(lines) >= 20
    assert lines.valid_3d.mean() >= 0.8
    v = lines.valid_3d
    ends = np.concatenate([lines.endpoints_px[v, 0:2], lines.endpoints_px[v, 2:4]])
    z_fit = np.concatenate([lines.endpoints_in_cam[v, 2], lines.endpoints_in_cam[v, 5]])
    # Ground truth: the surfaces the endpoint's ray meets (either side of an occluding edge counts).
    z_true = fs.surface_depths(scene, pose, ends.astype(np.float64))
    ray_len = np.hypot(np.hypot((ends[:, 0] - 319.5) / 500, (ends[:, 1] - 239.5) / 500), 1.0)
    err_m = np.min(np.abs(z_true - z_fit[:, None]), axis=1) * ray_len
    print(
        f"plane scene yaw {yaw_deg}: {len(lines)} lines, "
        f"median endpoint error {np.median(err_m) * 1e3:.2f} mm"
    )
    assert np.median(err_m) < 0.01
    assert np.percentile(err_m, 80) < 0.02


def test_icl_lines_agree_with_depth_along_the_segment(shared_sequence):
    seq = open_sequence(shared_sequence("icl_office_kt0"))
    frame = seq[60]
    lines = extract(frame.rgb, frame.depth, seq.camera).lines
    assert lines.valid_3d.mean() > 0.8
    cam = seq.camera
    dists = []
    for i in np.flatnonzero(lines.valid_3d):
        p0, p1 = lines.endpoints_in_cam[i, :3].astype(float), lines.endpoints_in_cam[i, 3:].astype(float)
        t = np.linspace(0.1, 0.9, 9)
        px = lines.endpoints_px[i, :2] + t[:, None] * (lines.endpoints_px[i, 2:] - lines.endpoints_px[i, :2])
        z = frame.depth[np.rint(px[:, 1]).astype(int), np.rint(px[:, 0]).astype(int)]
        x = np.stack([(px[:, 0] - cam.cx) / cam.fx * z, (px[:, 1] - cam.cy) / cam.fy * z, z], axis=1)
        d = np.linalg.norm(np.cross(x - p0, x - p1), axis=1) / np.linalg.norm(p1 - p0)
        dists.append(np.median(d[z > 0]))
    print(
        "icl frame 60: median distance of depth samples to the fitted 3D line "
        f"{np.median(dists) * 1e3:.2f} mm"
    )
    assert np.median(dists) < 0.01
