"""L_sdf and L_normal: closed forms on planes, gradients against finite differences (float64)."""

import numpy as np
import torch

from mgslam.mesh.losses import floor_normal_loss, sample_depth, sdf_loss, sdf_residuals
from mgslam.types import Camera

CAM = Camera(50.0, 50.0, 15.5, 11.5, 32, 24)


def _plane_depth(z_m: float) -> torch.Tensor:
    return torch.full((CAM.height, CAM.width), z_m, dtype=torch.float64)


def test_sample_depth_is_bilinear_at_pixel_centres():
    image = torch.arange(12, dtype=torch.float64).reshape(3, 4)
    u = torch.tensor([0.0, 3.0, 1.5, 2.0], dtype=torch.float64)
    v = torch.tensor([0.0, 2.0, 0.5, 1.0], dtype=torch.float64)
    expected = torch.tensor([0.0, 11.0, (1 + 2 + 5 + 6) / 4, 6.0], dtype=torch.float64)
    assert torch.allclose(sample_depth(image, u, v), expected)


def test_sdf_residual_of_a_point_in_front_of_a_fronto_parallel_surface():
    # The camera looks along +z at a surface 2 m away; a sample on its Gaussian's plane 10 cm in
    # front of that surface has estimated SDF +0.1 m and ideal SDF 0: residual 0.1.
    points = torch.tensor([[0.0, 0.0, 1.9], [0.05, -0.02, 2.0]], dtype=torch.float64)
    normals = torch.tensor([[0.0, 0.0, -1.0]] * 2, dtype=torch.float64)
    residual, valid = sdf_residuals(
        points, points.clone(), normals, _plane_depth(2.0), torch.eye(4, dtype=torch.float64), CAM, band_m=0.2
    )
    assert valid.all()
    assert torch.allclose(residual, torch.tensor([0.1, 0.0], dtype=torch.float64), atol=1e-12)
    # Off its Gaussian's plane by 3 cm towards the camera: ideal SDF +0.03 cancels the estimate.
    means = points + torch.tensor([[0.0, 0.0, 0.03], [0.0, 0.0, 0.0]], dtype=torch.float64)
    residual, _ = sdf_residuals(
        points, means, normals, _plane_depth(2.0), torch.eye(4, dtype=torch.float64), CAM, band_m=0.2
    )
    assert abs(float(residual[0]) - 0.07) < 1e-12


def test_sdf_samples_outside_the_band_or_the_image_do_not_count():
    points = torch.tensor([[0.0, 0.0, 1.5], [10.0, 0.0, 2.0], [0.0, 0.0, -1.0]], dtype=torch.float64)
    normals = torch.tensor([[0.0, 0.0, -1.0]] * 3, dtype=torch.float64)
    residual, valid = sdf_residuals(
        points, points, normals, _plane_depth(2.0), torch.eye(4, dtype=torch.float64), CAM, band_m=0.2
    )
    assert not valid.any()
    assert float(sdf_loss(residual, valid)) == 0.0


def test_sdf_loss_gradients_match_finite_differences():
    gen = torch.Generator().manual_seed(0)
    depth = (
        2.0 + 0.1 * torch.rand(CAM.height, CAM.width, generator=gen, dtype=torch.float64)
    ).requires_grad_()
    points = (
        (torch.tensor([0.0, 0.0, 2.0]) + 0.2 * torch.randn(8, 3, generator=gen)).double().requires_grad_()
    )
    means = (points.detach() + 0.01 * torch.randn(8, 3, generator=gen).double()).requires_grad_()
    normals = torch.nn.functional.normalize(torch.randn(8, 3, generator=gen).double(), dim=1).requires_grad_()
    view = torch.eye(4, dtype=torch.float64)

    def loss(p, m, n, d):
        residual, valid = sdf_residuals(p, m, n, d, view, CAM, band_m=1.0)
        return sdf_loss(residual, valid)

    assert torch.autograd.gradcheck(loss, (points, means, normals, depth), eps=1e-6, atol=1e-6)


def test_floor_normal_loss_is_zero_for_up_normals_and_has_the_closed_form_tilt():
    up = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    mask = torch.zeros(4, 5, dtype=torch.bool)
    mask[1:3, 1:4] = True
    normals = torch.zeros(4, 5, 3, dtype=torch.float64)
    normals[..., 2] = 0.8  # blended normals shorter than one are normalised first
    assert float(floor_normal_loss(normals, mask, up)) == 0.0
    tilt = np.radians(10.0)
    normals[..., 0], normals[..., 2] = np.sin(tilt), np.cos(tilt)
    normals[0, 0] = torch.tensor([1.0, 0.0, 0.0])  # not a floor pixel: ignored
    assert abs(float(floor_normal_loss(normals, mask, up)) - (1 - np.cos(tilt))) < 1e-12


def test_floor_normal_loss_gradients_match_finite_differences():
    gen = torch.Generator().manual_seed(1)
    normals = torch.randn(3, 4, 3, generator=gen, dtype=torch.float64).requires_grad_()
    mask = torch.rand(3, 4, generator=gen) > 0.4
    up = torch.nn.functional.normalize(torch.tensor([0.1, 0.2, 1.0], dtype=torch.float64), dim=0)
    assert torch.autograd.gradcheck(lambda n: floor_normal_loss(n, mask, up), (normals,), eps=1e-6, atol=1e-6)
