"""Depth association: keypoints and line segments become 3D in the camera frame.

Keypoints read the depth at their (rounded) pixel; the depth is rejected outside
``[min_depth_m, max_depth_m]`` and on discontinuities (the 3×3 neighbourhood spans more than
``max_rel_jump`` of the depth).

Segments: for a 3D line seen through a pinhole camera, inverse depth is an *affine* function of the
position along the image segment. Depth is sampled at ``line_samples`` points along each segment
and ``1/z = a + b·t`` (t in [0, 1] from endpoint 0 to endpoint 1) is fitted robustly — RANSAC over
two-sample hypotheses with a depth-dependent inlier band, then least squares on the inliers — so
samples that fall on another surface across a depth discontinuity are rejected. The 3D endpoints
are the back-projections of the two image endpoints at the fitted depth. All segments are
processed at once (vectorised over segments × hypotheses × samples).
"""

from __future__ import annotations

import numpy as np

from mgslam.config.features import DepthAssociationConfig
from mgslam.features.types import LineFeatures, PointFeatures
from mgslam.types import Camera


def associate_point_depth(
    points: PointFeatures, depth_m: np.ndarray, camera: Camera, config: DepthAssociationConfig
) -> None:
    """Fills ``points.depth_m`` and ``points.points_in_cam`` in place (0 where invalid)."""
    n = len(points)
    if n == 0:
        return
    h, w = depth_m.shape
    u = np.clip(np.rint(points.keypoints_px[:, 0]).astype(np.int64), 1, w - 2)
    v = np.clip(np.rint(points.keypoints_px[:, 1]).astype(np.int64), 1, h - 2)
    dv, du = np.mgrid[-1:2, -1:2]
    patch = depth_m[v[:, None] + dv.ravel()[None, :], u[:, None] + du.ravel()[None, :]]  # N×9
    z = patch[:, 4]
    in_range = (z >= config.min_depth_m) & (z <= config.max_depth_m) & np.isfinite(z)
    patch_valid = np.all(patch > 0, axis=1)
    spread = patch.max(axis=1) - patch.min(axis=1)
    ok = in_range & patch_valid & (spread <= config.max_rel_jump * z)
    z = np.where(ok, z, 0).astype(np.float32)
    points.depth_m[:] = z
    x = (points.keypoints_px[:, 0] - camera.cx) / camera.fx
    y = (points.keypoints_px[:, 1] - camera.cy) / camera.fy
    points.points_in_cam[:] = np.stack([x * z, y * z, z], axis=1)


def _sample_segments(
    endpoints_px: np.ndarray, depth_m: np.ndarray, n_samples: int
) -> tuple[np.ndarray, np.ndarray]:
    """Depth at ``n_samples`` evenly spaced points of each segment: (t S, z M×S; 0 = no depth)."""
    h, w = depth_m.shape
    t = (np.arange(n_samples, dtype=np.float64) + 0.5) / n_samples
    p0 = endpoints_px[:, None, 0:2].astype(np.float64)
    p1 = endpoints_px[:, None, 2:4].astype(np.float64)
    p = p0 + (p1 - p0) * t[None, :, None]
    u = np.rint(p[..., 0]).astype(np.int64)
    v = np.rint(p[..., 1]).astype(np.int64)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    z = np.where(inside, depth_m[np.clip(v, 0, h - 1), np.clip(u, 0, w - 1)], 0.0)
    return t, np.where(np.isfinite(z), z, 0.0)


def _affine_fit(t: np.ndarray, y: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted least squares ``y ≈ a + b·t`` per row (t S, y and weight M×S) → (a M, b M)."""
    sw = weight.sum(axis=1)
    st = (weight * t).sum(axis=1)
    sy = (weight * y).sum(axis=1)
    stt = (weight * t * t).sum(axis=1)
    sty = (weight * t * y).sum(axis=1)
    det = sw * stt - st * st
    safe = np.abs(det) > 1e-12
    det = np.where(safe, det, 1.0)
    b = np.where(safe, (sw * sty - st * sy) / det, 0.0)
    a = np.where(safe, (sy - b * st) / np.where(sw > 0, sw, 1.0), 0.0)
    return a, b


def lift_lines(
    lines: LineFeatures, depth_m: np.ndarray, camera: Camera, config: DepthAssociationConfig
) -> None:
    """Fills the 3D fields of ``lines`` in place from ``depth_m`` (H×W float32 metres, 0 = none)."""
    m = len(lines)
    if m == 0:
        return
    c = config
    t, z = _sample_segments(lines.endpoints_px, depth_m, c.line_samples)
    valid = (z >= c.min_depth_m) & (z <= c.max_depth_m)
    inv = np.where(valid, 1.0 / np.where(valid, z, 1.0), 0.0)  # M×S inverse depth
    n_samples = t.shape[0]

    # Inlier band in inverse depth: |Δz| < line_inlier_m·z²  ⇔  |Δ(1/z)| ≲ line_inlier_m.
    band = c.line_inlier_m
    rng = np.random.default_rng(c.seed)
    n_hyp = c.line_ransac_iters
    # Two distinct sample indices per hypothesis, drawn among each segment's valid samples.
    n_valid = valid.sum(axis=1)
    valid_idx = np.argsort(~valid, axis=1, kind="stable")  # valid sample indices first
    r = rng.random((m, n_hyp, 2))
    k = np.minimum((r * n_valid[:, None, None]).astype(np.int64), np.maximum(n_valid[:, None, None] - 1, 0))
    k[..., 1] = np.where(k[..., 1] == k[..., 0], (k[..., 1] + 1) % np.maximum(n_valid[:, None], 1), k[..., 1])
    idx = np.take_along_axis(valid_idx[:, None, :].repeat(n_hyp, axis=1), k, axis=2)  # M×H×2
    t_h = t[idx]
    y_h = np.take_along_axis(inv[:, None, :].repeat(n_hyp, axis=1), idx, axis=2)
    dt = t_h[..., 1] - t_h[..., 0]
    dt = np.where(np.abs(dt) > 1e-9, dt, 1e-9)
    b_h = (y_h[..., 1] - y_h[..., 0]) / dt
    a_h = y_h[..., 0] - b_h * t_h[..., 0]
    pred = a_h[..., None] + b_h[..., None] * t[None, None, :]  # M×H×S
    inl = (np.abs(pred - inv[:, None, :]) < band) & valid[:, None, :]
    best = np.argmax(inl.sum(axis=2), axis=1)
    inliers = inl[np.arange(m), best]

    # Refine by least squares on the inliers, then recompute the inliers once.
    a, b = _affine_fit(t, inv, inliers.astype(np.float64))
    inliers = valid & (np.abs(a[:, None] + b[:, None] * t[None, :] - inv) < band)
    a, b = _affine_fit(t, inv, inliers.astype(np.float64))
    n_in = inliers.sum(axis=1)

    inv0, inv1 = a, a + b  # inverse depth at t = 0 and t = 1 (the image endpoints)
    z_min_ok = 1.0 / c.max_depth_m
    ok = (
        (n_in >= c.line_min_inliers)
        & (n_in >= c.line_min_inlier_ratio * n_samples)
        & (np.minimum(inv0, inv1) >= z_min_ok)
        & (np.maximum(inv0, inv1) <= (1.0 / c.min_depth_m if c.min_depth_m > 0 else np.inf))
    )
    z0 = np.where(ok, 1.0 / np.where(ok, inv0, 1.0), 0.0)
    z1 = np.where(ok, 1.0 / np.where(ok, inv1, 1.0), 0.0)
    e = lines.endpoints_px.astype(np.float64)

    def ray(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.stack([(x - camera.cx) / camera.fx, (y - camera.cy) / camera.fy, np.ones_like(x)], 1)

    p0 = ray(e[:, 0], e[:, 1]) * z0[:, None]
    p1 = ray(e[:, 2], e[:, 3]) * z1[:, None]

    # Endpoint uncertainty: residual scatter (or the sensor model, whichever is larger) propagated
    # through the affine fit to t = 0 and t = 1, converted from inverse depth to metres along the ray.
    w_in = inliers.astype(np.float64)
    resid = (a[:, None] + b[:, None] * t[None, :] - inv) * w_in
    dof = np.maximum(n_in - 2, 1)
    var_inv = (resid**2).sum(axis=1) / dof
    z_mid = np.where(ok, 2.0 / np.where(ok, inv0 + inv1, 1.0), 1.0)
    sensor_var_inv = (c.depth_sigma_m * np.ones_like(z_mid)) ** 2  # σ_z = σ·z² ⇒ σ_(1/z) = σ
    var_inv = np.maximum(var_inv, sensor_var_inv)
    t_mean = (w_in * t).sum(axis=1) / np.maximum(n_in, 1)
    stt = (w_in * (t[None, :] - t_mean[:, None]) ** 2).sum(axis=1)
    stt = np.maximum(stt, 1e-9)
    lever0 = 1.0 / np.maximum(n_in, 1) + t_mean**2 / stt
    lever1 = 1.0 / np.maximum(n_in, 1) + (1.0 - t_mean) ** 2 / stt
    ray_len0 = np.linalg.norm(p0, axis=1) / np.maximum(z0, 1e-9)
    ray_len1 = np.linalg.norm(p1, axis=1) / np.maximum(z1, 1e-9)
    sigma0 = np.sqrt(var_inv * lever0) * z0**2 * ray_len0
    sigma1 = np.sqrt(var_inv * lever1) * z1**2 * ray_len1

    lines.endpoints_in_cam[:] = np.where(ok[:, None], np.concatenate([p0, p1], axis=1), 0.0)
    lines.valid_3d[:] = ok
    lines.endpoint_sigma_m[:] = np.where(ok[:, None], np.stack([sigma0, sigma1], axis=1), 0.0)
    lines.inlier_ratio[:] = n_in / n_samples
