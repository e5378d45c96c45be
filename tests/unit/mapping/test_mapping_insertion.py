from dataclasses import replace

import numpy as np
import pytest
import torch

from mgslam.config.mapping import MappingConfig
from mgslam.geometry import exp_se3, quat_xyzw_to_matrix, transform_points
from mgslam.io.ply_gaussians import SH_C0
from mgslam.mapping.insertion import new_gaussians, uncovered_mask
from mgslam.ops.pointcloud import backproject_depth
from mgslam.types import Camera

CAMERA = Camera(fx=50.0, fy=52.0, cx=31.5, cy=23.5, width=64, height=48)


def scene(rng):
    depth = (1.0 + rng.random((48, 64))).astype(np.float32)
    depth[5:9, 10:20] = 0.0
    rgb = rng.random((48, 64, 3)).astype(np.float32)
    return torch.from_numpy(rgb), torch.from_numpy(depth)


def test_means_lie_on_the_back_projected_depth(rng):
    rgb, depth = scene(rng)
    cfg = replace(MappingConfig(), downsample_ratio=1, depth_jitter=0.0, fill_invalid_depth=False)
    pose = exp_se3(np.array([0.1, -0.3, 0.2, 0.05, -0.1, 0.2]))
    rows = new_gaussians(rgb, depth, None, torch.ones(48, 64, dtype=torch.bool), CAMERA, pose, cfg,
                         torch.Generator().manual_seed(0))
    points, _, n_valid = backproject_depth(depth.numpy(), CAMERA.fx, CAMERA.fy, CAMERA.cx, CAMERA.cy)
    valid = depth.numpy() > 0
    expected = transform_points(pose, points[valid].astype(np.float64))
    assert rows["means"].shape == (n_valid, 3)
    np.testing.assert_allclose(rows["means"].numpy(), expected, atol=2e-6)
    np.testing.assert_allclose(rows["sh_dc"].numpy() * SH_C0 + 0.5, rgb.numpy()[valid], atol=1e-6)
    z = depth.numpy()[valid]
    np.testing.assert_allclose(np.exp(rows["log_scales"].numpy()), np.repeat(
        (cfg.init_scale_factor * z / 51.0)[:, None], 3, axis=1), rtol=1e-5)
    np.testing.assert_allclose(torch.sigmoid(rows["opacity_logits"]).numpy(), cfg.init_opacity, rtol=1e-6)
    assert torch.equal(rows["quats_xyzw"], torch.tensor([[0.0, 0, 0, 1]]).expand(n_valid, 4))
    assert rows["semantics"].shape == (n_valid, 3) and not rows["semantics"].any()


def test_downsample_ratio_jitter_and_invalid_fill(rng):
    rgb, depth = scene(rng)
    cfg = MappingConfig()  # r_d = 8, jitter 0.2 * 1% of D, invalid pixels filled
    rows = new_gaussians(rgb, depth, None, torch.ones(48, 64, dtype=torch.bool), CAMERA, np.eye(4), cfg,
                         torch.Generator().manual_seed(1))
    n = 48 * 64
    assert abs(rows["means"].shape[0] - n / 8) < 4 * np.sqrt(n / 8)
    # Each mean lies on a pixel ray; depth noise is ~0.2% of the depth.
    z = rows["means"][:, 2].numpy()
    u = rows["means"][:, 0].numpy() / z * CAMERA.fx + CAMERA.cx
    v = rows["means"][:, 1].numpy() / z * CAMERA.fy + CAMERA.cy
    np.testing.assert_allclose(u, np.rint(u), atol=1e-3)
    np.testing.assert_allclose(v, np.rint(v), atol=1e-3)
    ui, vi = np.rint(u).astype(int), np.rint(v).astype(int)
    observed = depth.numpy()[vi, ui]
    ok = observed > 0
    rel = z[ok] / observed[ok] - 1
    assert 0.0005 < rel.std() < 0.004
    valid_depth = depth.numpy()[depth.numpy() > 0]
    filled = z[~ok]
    assert len(filled) > 0
    assert np.all(np.abs(filled - valid_depth.mean()) < 5 * 0.5 * valid_depth.std())
    # Same generator seed, same Gaussians.
    again = new_gaussians(rgb, depth, None, torch.ones(48, 64, dtype=torch.bool), CAMERA, np.eye(4), cfg,
                          torch.Generator().manual_seed(1))
    assert torch.equal(again["means"], rows["means"])


def test_uncovered_mask():
    cfg = MappingConfig()
    depth = torch.tensor([[1.0, 1.0, 1.0, 0.0]])
    alpha = torch.tensor([[0.2, 0.9, 0.9, 0.9]])
    rendered = torch.tensor([[0.2, 0.9, 1.8, 0.9]])  # surfaces at 1.0, 1.0, 2.0 (behind the observation), 1.0
    assert uncovered_mask(depth, alpha, rendered, cfg).tolist() == [[True, False, True, False]]
    assert uncovered_mask(depth, None, None, cfg).all()


@pytest.mark.parametrize("ratio", [1, 4])
def test_only_uncovered_pixels_receive_gaussians(rng, ratio):
    rgb, depth = scene(rng)
    mask = torch.zeros(48, 64, dtype=torch.bool)
    mask[20:30, 40:50] = True
    cfg = replace(MappingConfig(), downsample_ratio=ratio, depth_jitter=0.0)
    rows = new_gaussians(rgb, depth, None, mask, CAMERA, np.eye(4), cfg, torch.Generator().manual_seed(2))
    u = rows["means"][:, 0] / rows["means"][:, 2] * CAMERA.fx + CAMERA.cx
    v = rows["means"][:, 1] / rows["means"][:, 2] * CAMERA.fy + CAMERA.cy
    assert torch.all((u > 39.5) & (u < 49.5) & (v > 19.5) & (v < 29.5))
    assert (rows["means"].shape[0] == 100) == (ratio == 1)


def test_gaussians_are_flat_along_the_surface_normal(rng):
    rgb, depth = scene(rng)
    normals = rng.normal(size=(48, 64, 3))
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    normals[0] = 0.0  # unknown normal: isotropic
    pose = exp_se3(np.array([0.1, -0.3, 0.2, 0.5, -0.1, 0.2]))
    cfg = replace(MappingConfig(), downsample_ratio=1, depth_jitter=0.0, fill_invalid_depth=False)
    rows = new_gaussians(rgb, depth, None, torch.ones(48, 64, dtype=torch.bool), CAMERA, pose, cfg,
                         torch.Generator().manual_seed(0), normals_in_cam=torch.from_numpy(normals).float())
    valid = depth.numpy() > 0
    n_world = normals[valid] @ pose[:3, :3].T
    axes = quat_xyzw_to_matrix(rows["quats_xyzw"].double().numpy())
    known = np.abs(normals[valid]).sum(axis=1) > 0
    cos = np.abs(np.einsum("ni,ni->n", axes[known, :, 2], n_world[known]))
    np.testing.assert_allclose(cos, 1.0, atol=1e-5)
    ratio = torch.exp(rows["log_scales"][:, 2] - rows["log_scales"][:, 0]).numpy()
    np.testing.assert_allclose(ratio[known], cfg.init_flatness, rtol=1e-5)
    np.testing.assert_allclose(ratio[~known], 1.0, rtol=1e-6)
    np.testing.assert_allclose(axes[~known], np.broadcast_to(pose[:3, :3], axes[~known].shape), atol=1e-6)
