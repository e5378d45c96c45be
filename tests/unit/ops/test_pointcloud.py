import numpy as np
import pytest

from mgslam.ops.native import build_info
from mgslam.ops.pointcloud import backproject_depth, backproject_depth_reference

FX, FY, CX, CY = 500.0, 480.0, 319.5, 239.5


def test_build_info_names_the_simd_baseline():
    info = build_info()
    assert info["simd_baseline"] in ("x86-64-v3", "generic")
    assert int(info["openmp"]) > 0


def test_plane_backprojects_to_closed_form(rng):
    # Fronto-parallel plane z = 2 m: every point has z = 2 and normal (0, 0, -1).
    depth = np.full((48, 64), 2.0, np.float32)
    points, normals, n_valid = backproject_depth(depth, FX, FY, 31.5, 23.5)
    assert n_valid == 48 * 64
    np.testing.assert_allclose(points[..., 2], 2.0)
    np.testing.assert_allclose(points[10, 40, 0], (40 - 31.5) / FX * 2.0, rtol=1e-6)
    np.testing.assert_allclose(points[10, 40, 1], (10 - 23.5) / FY * 2.0, rtol=1e-6)
    np.testing.assert_allclose(normals[1:-1, 1:-1], np.broadcast_to([0, 0, -1], (46, 62, 3)), atol=1e-6)
    assert np.all(normals[0] == 0) and np.all(normals[:, -1] == 0)


def test_tilted_plane_normal_matches_closed_form():
    # Plane n . X = d with n = (0, -sin a, -cos a) facing the camera; depth along each ray.
    a = np.deg2rad(30)
    n = np.array([0.0, -np.sin(a), -np.cos(a)])
    d = -2.0
    v, u = np.mgrid[0:480, 0:640]
    rays = np.stack([(u - CX) / FX, (v - CY) / FY, np.ones_like(u, float)], -1)
    depth = (d / (rays @ n)).astype(np.float32)
    _, normals, _ = backproject_depth(depth, FX, FY, CX, CY)
    np.testing.assert_allclose(normals[240, 320], n, atol=1e-4)


def test_native_matches_numpy_twin_with_invalid_pixels(rng):
    depth = rng.uniform(0.5, 4.0, (120, 160)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.1] = 0.0
    depth[3, 7] = np.nan
    native = backproject_depth(depth, FX, FY, CX, CY, max_rel_jump=0.5)
    ref = backproject_depth_reference(depth, FX, FY, CX, CY, max_rel_jump=0.5)
    np.testing.assert_allclose(native[0], ref[0], atol=1e-6)
    np.testing.assert_allclose(native[1], ref[1], atol=1e-4)
    assert native[2] == ref[2] == int(np.sum(np.nan_to_num(depth) > 0))
    assert np.all(native[0][3, 7] == 0)


def test_rejects_non_2d_depth():
    with pytest.raises(ValueError, match="H×W"):
        backproject_depth(np.zeros((4, 4, 1), np.float32), FX, FY, CX, CY)
