"""SurfaceDepth: ray-cast depth of a mesh against closed forms; the true-depth column of a view."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.datasets.synthetic.ply import write_labelled_mesh_ply
from mgslam.errors import DatasetError
from mgslam.eval.image import evaluate_view
from mgslam.eval.surface_depth import SurfaceDepth
from mgslam.geometry import exp_se3
from mgslam.types import Camera

CAMERA = Camera(fx=50.0, fy=50.0, cx=31.5, cy=23.5, width=64, height=48)


@pytest.fixture
def wall(tmp_path):
    """A 20 m square wall in the plane z = 3 (world), two triangles."""
    v = np.array([[-10, -10, 3], [10, -10, 3], [10, 10, 3], [-10, 10, 3]], float)
    path = tmp_path / "mesh.ply"
    write_labelled_mesh_ply(
        path, v, np.array([[0, 1, 2], [0, 2, 3]]), np.array([3, 3]), np.zeros((2, 3), int)
    )
    return SurfaceDepth(path)


def test_a_fronto_parallel_wall_has_constant_depth(wall):
    np.testing.assert_allclose(wall.depth(CAMERA, np.eye(4)), 3.0, rtol=1e-6)
    back = np.eye(4)
    back[2, 3] = -1.0  # one metre further back
    np.testing.assert_allclose(wall.depth(CAMERA, back), 4.0, rtol=1e-6)


def test_a_tilted_camera_sees_the_plane_at_the_closed_form_depth(wall):
    world_from_cam = exp_se3(np.array([0.2, -0.1, 0.5, 0.1, -0.2, 0.05]))
    depth = wall.depth(CAMERA, world_from_cam)
    v, u = np.mgrid[0:48, 0:64].astype(float)
    rays = np.stack([(u - CAMERA.cx) / CAMERA.fx, (v - CAMERA.cy) / CAMERA.fy, np.ones_like(u)], -1)
    rays_world_z = rays @ world_from_cam[2, :3]
    expected = (3.0 - world_from_cam[2, 3]) / rays_world_z  # z-depth of the hit along a unit-z ray
    np.testing.assert_allclose(depth, expected, rtol=1e-5)


def test_no_surface_is_zero_and_a_bad_file_is_named(wall, tmp_path):
    turned = np.diag([-1.0, 1.0, -1.0, 1.0])  # looking away from the wall
    assert np.all(wall.depth(CAMERA, turned) == 0)
    bad = tmp_path / "bad.ply"
    bad.write_text("not a mesh")
    with pytest.raises(DatasetError, match=r"bad\.ply"):
        SurfaceDepth(bad)


def test_true_depth_l1_is_taken_on_the_pixels_where_the_capture_has_depth():
    rgb = np.full((4, 4, 3), 0.5)
    truth = np.full((4, 4), 2.0)
    captured = truth + 0.01  # 1 cm sensor bias
    captured[0] = 0.0  # no capture in the first row
    rendered = truth.copy()
    rendered[0] = 9.0  # wrong, but where nothing was captured
    metrics = evaluate_view(
        rgb, rgb, rendered_depth_m=rendered, reference_depth_m=captured, true_depth_m=truth
    )
    assert metrics.depth_l1_cm == pytest.approx(1.0)
    assert metrics.true_depth_l1_cm == pytest.approx(0.0, abs=1e-9)
    assert (
        evaluate_view(rgb, rgb, rendered_depth_m=rendered, reference_depth_m=captured).true_depth_l1_cm
        is None
    )
