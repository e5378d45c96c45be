"""Map calibration (paper Algorithm 1): the Manhattan frame of a run from its 3D lines.

Lines longer than ``T_l`` vote with their directions (weight: length × observing keyframes);
when too few exist, the normals of flat Gaussians vote instead. The three axes
(:func:`~mgslam.structure.axes.fit_manhattan_axes`) are then ordered so that Manhattan z is *up*:
the axis closest to the cameras' mean up direction (-y of the OpenCV camera), signed so the floor
lies below the camera path. Manhattan x is the remaining axis closest to world x (signed along
it), y completes a right-handed frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.config.structure import StructureConfig
from mgslam.errors import MgslamError
from mgslam.io.line_landmarks import LineLandmarks
from mgslam.io.ply_gaussians import GaussianArrays
from mgslam.structure.axes import fit_manhattan_axes
from mgslam.structure.frame import to_manhattan

UP_AXIS = 2


class CalibrationError(MgslamError):
    """Neither the lines nor the Gaussians define three Manhattan axes."""


@dataclass(frozen=True)
class Calibration:
    """``R_world_from_manhattan`` (3×3, columns x, y, up in world) and how it was found."""

    R_world_from_manhattan: np.ndarray
    source: str  # "lines" or "gaussian_normals"
    n_votes: int
    n_inliers: int


def flat_gaussian_normals(gaussians: GaussianArrays, flat_ratio: float) -> np.ndarray:
    """Unit normals (world, K×3) of the flat Gaussians (thinnest axis < ``flat_ratio`` × middle axis)."""
    world = to_manhattan(gaussians, np.eye(3), flat_ratio)
    return world.normals[world.flat]


def orient_axes(R: np.ndarray, up_hint_in_world: np.ndarray) -> np.ndarray:
    """Reorders / re-signs the columns of rotation ``R`` so column 2 is up (see the module docstring)."""
    up_hint = np.asarray(up_hint_in_world, dtype=np.float64)
    cosines = R.T @ up_hint
    k_up = int(np.argmax(np.abs(cosines)))
    up = R[:, k_up] * np.sign(cosines[k_up] or 1.0)
    rest = [k for k in range(3) if k != k_up]
    k_x = max(rest, key=lambda k: abs(R[0, k]))
    x = R[:, k_x] * np.sign(R[0, k_x] or 1.0)
    return np.stack([x, np.cross(up, x), up], axis=1)


def camera_up_hint(world_from_cam: np.ndarray) -> np.ndarray:
    """The cameras' mean up direction in world (−y of the OpenCV camera axes), unit (3,)."""
    up = -np.asarray(world_from_cam, dtype=np.float64)[:, :3, 1].mean(axis=0)
    norm = np.linalg.norm(up)
    if norm < 1e-6:
        raise CalibrationError("the trajectory's cameras have no common up direction")
    return up / norm


def calibrate(
    lines: LineLandmarks,
    gaussians: GaussianArrays,
    world_from_cam: np.ndarray,
    config: StructureConfig,
) -> Calibration:
    """The Manhattan frame of a run.

    Args:
        lines: the tracker's 3D line landmarks (world frame).
        gaussians: the map (for the fallback on flat-Gaussian normals).
        world_from_cam: N×4×4 camera poses of the trajectory (for the up direction).
        config: thresholds (``min_line_length_m`` = T_l, ``min_lines``, ``axis_inlier_deg``).

    Raises:
        CalibrationError: fewer than ``min_lines`` long lines and fewer flat Gaussians.
    """
    long = lines.lengths_m > config.min_line_length_m
    if long.sum() >= config.min_lines:
        segments = lines.endpoints_in_world[long]
        directions = segments[:, 1] - segments[:, 0]
        weights = lines.lengths_m[long] * np.maximum(lines.n_obs[long], 1)
        source = "lines"
    else:
        directions = flat_gaussian_normals(gaussians, config.flat_ratio)
        weights = None
        source = "gaussian_normals"
        if len(directions) < config.min_lines:
            raise CalibrationError(
                f"only {int(long.sum())} 3D lines longer than {config.min_line_length_m} m and "
                f"{len(directions)} flat Gaussians: too few to find the Manhattan axes"
            )
    R, inliers = fit_manhattan_axes(directions, weights, inlier_deg=config.axis_inlier_deg, seed=config.seed)
    R = orient_axes(R, camera_up_hint(world_from_cam))
    return Calibration(R, source, len(directions), int(inliers.sum()))
