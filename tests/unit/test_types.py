"""Camera.pixel_rays: unit-z rays that project back onto their pixels."""

from __future__ import annotations

import numpy as np

from mgslam.types import Camera


def test_pixel_rays_project_back_to_their_pixels_at_any_step():
    camera = Camera(fx=120.0, fy=110.0, cx=40.3, cy=29.7, width=80, height=60)
    for step in (1, 3):
        rays = camera.pixel_rays(step)
        v, u = np.mgrid[0:60:step, 0:80:step]
        assert rays.shape == (*u.shape, 3) and rays.dtype == np.float32
        np.testing.assert_array_equal(rays[..., 2], 1.0)
        points = rays * 2.5  # any depth along the ray
        projected = (camera.K @ points.reshape(-1, 3).T).T
        np.testing.assert_allclose(
            projected[:, :2] / projected[:, 2:], np.column_stack([u.ravel(), v.ravel()]), atol=1e-4
        )
