"""Per-frame measurement arrays of the optimisation residuals, computed once per frame.

Point rows ``(u, v, u_r)`` with ORB-SLAM2's RGB-D stereo coordinate ``u_r = u - bf / z`` for close
points (``z < close_depth``, when ``use_stereo_coordinate``) and ``-1`` otherwise, information
``1 / scale^(2 octave)``; line rows:
the normalised image line with information ``1 / line_scale^(2 octave)`` and the back-projected
3D segment with information ``1 / sigma²``, sigma from the feature fit, floored by
``line_sigma_3d_floor_m z²``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.config.tracking import TrackingConfig
from mgslam.features import FrameFeatures
from mgslam.ops.optim import LineObservations, PointObservations, SolverSettings, image_lines
from mgslam.types import Camera


@dataclass
class FrameObservations:
    """Measurement rows of one frame (row i = keypoint / segment i of its features).

    Attributes:
        point_obs: N×3 ``(u, v, u_r)`` pixels; point_info: N.
        line_2d: M×3 normalised image lines; line_info_2d: M (0 when 2D lines are disabled).
        line_3d: M×6 back-projected endpoints in the camera frame, NaN without 3D;
        line_info_3d: M (0 without 3D or when 3D lines are disabled).
    """

    point_obs: np.ndarray
    point_info: np.ndarray
    line_2d: np.ndarray
    line_info_2d: np.ndarray
    line_3d: np.ndarray
    line_info_3d: np.ndarray


def bf_of(camera: Camera, config: TrackingConfig) -> float:
    """The stereo baseline times fx (pixels·metres)."""
    return config.stereo_baseline_m * camera.fx


def close_depth_m(config: TrackingConfig) -> float:
    return config.close_depth_baselines * config.stereo_baseline_m


def solver_settings(
    camera: Camera, config: TrackingConfig, *, bundle_adjustment: bool = False
) -> SolverSettings:
    """Pose-optimisation (or local-BA) settings for ``camera``."""
    return SolverSettings(
        fx=camera.fx,
        fy=camera.fy,
        cx=camera.cx,
        cy=camera.cy,
        bf=bf_of(camera, config),
        beta=config.line_beta,
        rounds=config.ba_rounds if bundle_adjustment else config.pose_rounds,
        iterations=config.ba_iterations if bundle_adjustment else config.pose_iterations,
        robust_rounds=1 if bundle_adjustment else 2,
        num_threads=config.ba_threads if bundle_adjustment else 1,
    )


def frame_observations(features: FrameFeatures, camera: Camera, config: TrackingConfig) -> FrameObservations:
    pts = features.points
    kp = pts.keypoints_px.astype(np.float64)
    depth = pts.depth_m.astype(np.float64)
    close = (depth > 0) & (depth < close_depth_m(config)) & config.use_stereo_coordinate
    ur = np.where(close, kp[:, 0] - bf_of(camera, config) / np.where(close, depth, 1.0), -1.0)
    scale = features.point_scale_factors.astype(np.float64)[pts.octave]
    point_obs = np.concatenate([kp, ur[:, None]], axis=1)
    point_info = 1.0 / scale**2

    lines = features.lines
    ends = lines.endpoints_px.astype(np.float64)
    line_2d = image_lines(ends[:, :2], ends[:, 2:])
    line_scale = features.line_scale_factors.astype(np.float64)[lines.octave] if len(lines) else np.zeros(0)
    line_info_2d = 1.0 / line_scale**2 if config.use_line_reprojection else np.zeros(len(lines))
    valid = lines.valid_3d.astype(bool)
    line_3d = np.where(valid[:, None], lines.endpoints_in_cam.astype(np.float64), np.nan)
    z = 0.5 * (line_3d[:, 2] + line_3d[:, 5])
    sigma = np.maximum(
        lines.endpoint_sigma_m.astype(np.float64).mean(axis=1),
        config.line_sigma_3d_floor_m * np.nan_to_num(z) ** 2,
    )
    use_3d = valid & config.use_line_backprojection & (sigma > 0)
    line_info_3d = np.where(use_3d, 1.0 / np.where(sigma > 0, sigma, 1.0) ** 2, 0.0)
    return FrameObservations(point_obs, point_info, line_2d, line_info_2d, line_3d, line_info_3d)


def orient_segments(obs_3d: np.ndarray, lines_in_world: np.ndarray, cam_from_world: np.ndarray) -> np.ndarray:
    """Swaps the observed 3D endpoints ``(a, b)`` where ``b`` lies nearer the landmark's P than ``a``.

    The e_P term pairs observed endpoint a with landmark endpoint P and b with Q; a segment may be
    detected in either direction.
    """
    R, t = cam_from_world[:3, :3], cam_from_world[:3, 3]
    p = lines_in_world[:, :3] @ R.T + t
    q = lines_in_world[:, 3:] @ R.T + t
    a, b = obs_3d[:, :3], obs_3d[:, 3:]
    straight = np.linalg.norm(p - a, axis=1) + np.linalg.norm(q - b, axis=1)
    crossed = np.linalg.norm(p - b, axis=1) + np.linalg.norm(q - a, axis=1)
    swap = crossed < straight
    out = obs_3d.copy()
    out[swap] = np.concatenate([b[swap], a[swap]], axis=1)
    return out


def point_rows(obs: FrameObservations, index: np.ndarray) -> PointObservations:
    return PointObservations(obs.point_obs[index], obs.point_info[index])


def line_rows(
    obs: FrameObservations, index: np.ndarray, lines_in_world: np.ndarray, cam_from_world: np.ndarray
) -> LineObservations:
    return LineObservations(
        obs.line_2d[index],
        obs.line_info_2d[index],
        orient_segments(obs.line_3d[index], lines_in_world, cam_from_world),
        obs.line_info_3d[index],
    )
