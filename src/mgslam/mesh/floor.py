"""The floor plane and up axis the floor-normal term aligns to (paper: n^ = the vertical axis).

In order of preference: ``structure.json`` (the calibrated Manhattan up axis and floor plane);
the Gaussians whose semantic feature decodes to *floor* (a plane fit); without either, the
dominant plane below the camera path whose normal is within ``_MAX_TILT_DEG`` of the cameras'
mean up direction (RANSAC). None when none of these finds a floor; the caller skips the term.

:func:`planarise_floor` applies the same Manhattan prior to the surface samples before Poisson:
samples near the floor plane whose normal is near the up axis are moved onto one plane of normal
``up`` (its height the median of theirs), so the extracted floor is flat rather than bumpy with the
depth noise the Gaussians kept.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from mgslam.io.ply_gaussians import GaussianArrays
from mgslam.io.structure_file import StructureCalibration
from mgslam.mapping.semantics import decode_semantics
from mgslam.types import SEMANTIC_CLASSES

logger = logging.getLogger(__name__)

_MIN_FLOOR_GAUSSIANS = 50
_MAX_TILT_DEG = 30.0
_RANSAC_ITERS = 300
_RANSAC_INLIER_M = 0.03
#: Geometric floor candidates lie at least this far below the lowest camera centre.
_BELOW_CAMERAS_M = 0.5


@dataclass(frozen=True)
class FloorReference:
    """The floor plane ``up · x = height_m`` (world, metres) and where it came from.

    ``source`` is ``structure``, ``semantic`` or ``geometry``; ``labelled`` says whether the map's
    semantic feature marks floor Gaussians (then floor pixels come from the rendered labels).
    """

    up_in_world: np.ndarray
    height_m: float
    source: str
    labelled: bool

    def distance_m(self, points: np.ndarray) -> np.ndarray:
        """Signed height of N×3 world points above the floor plane."""
        return np.asarray(points, np.float64) @ self.up_in_world - self.height_m


def planarise_floor(
    points: np.ndarray, normals: np.ndarray, floor: FloorReference, band_m: float, max_tilt_deg: float
) -> np.ndarray:
    """Moves the floor samples onto the floor plane and sets their normals to up, in place.

    Args:
        points, normals: N×3 world samples (metres) and their unit normals (either sign).
        floor: the floor reference; its up axis is the plane's normal.
        band_m: a sample is floor when it lies within this of the reference plane ...
        max_tilt_deg: ... and its normal within this angle of the up axis.

    Returns:
        N bool: the samples that were moved. Their common height is the median of their heights,
        not the reference's, so that an offset of the reference does not shift the floor.
    """
    up = floor.up_in_world
    heights = points @ up
    on_floor = (np.abs(heights - floor.height_m) < band_m) & (
        np.abs(normals @ up) >= np.cos(np.radians(max_tilt_deg))
    )
    if on_floor.any():
        height = float(np.median(heights[on_floor]))
        points[on_floor] -= (heights[on_floor] - height)[:, None] * up
        normals[on_floor] = up * np.sign(normals[on_floor] @ up)[:, None]
    return on_floor


def floor_gaussians(arrays: GaussianArrays) -> np.ndarray:
    """N bool: Gaussians whose semantic feature decodes to floor (all false without semantics)."""
    if arrays.semantics is None or arrays.semantics.shape[1] < 3:
        return np.zeros(len(arrays), bool)
    return decode_semantics(arrays.semantics[:, :3]) == SEMANTIC_CLASSES["floor"]


def _camera_up(world_from_cam: np.ndarray) -> np.ndarray:
    """Mean up direction of the cameras (OpenCV: y points down in the image)."""
    up = -world_from_cam[:, :3, 1].mean(axis=0)
    return up / max(np.linalg.norm(up), 1e-9)


def _orient(normal: np.ndarray, points: np.ndarray, world_from_cam: np.ndarray) -> np.ndarray:
    """The normal flipped to point from the plane towards the cameras."""
    towards = world_from_cam[:, :3, 3].mean(axis=0) - points.mean(axis=0)
    return normal if normal @ towards >= 0 else -normal


def _plane_fit(points: np.ndarray) -> np.ndarray:
    centred = points - points.mean(axis=0)
    return np.linalg.svd(centred, full_matrices=False)[2][-1]


def _from_structure(structure: StructureCalibration, points: np.ndarray) -> tuple[np.ndarray, float]:
    up = structure.up_in_world
    plane = structure.plane("floor")
    if plane is not None and plane.axis == structure.up_axis:
        return up, float(plane.offset_m)
    return up, float(np.percentile(points @ up, 2))


def _ransac_floor(points: np.ndarray, up_hint: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
    """Inliers of the largest plane within the tilt limit of ``up_hint``, or None."""
    if len(points) < _MIN_FLOOR_GAUSSIANS:
        return None
    best, cos_max = None, np.cos(np.radians(_MAX_TILT_DEG))
    for _ in range(_RANSAC_ITERS):
        a, b, c = points[rng.choice(len(points), 3, replace=False)]
        normal = np.cross(b - a, c - a)
        norm = np.linalg.norm(normal)
        if norm < 1e-9 or abs(normal @ up_hint) / norm < cos_max:
            continue
        inliers = np.abs((points - a) @ (normal / norm)) < _RANSAC_INLIER_M
        if best is None or inliers.sum() > best.sum():
            best = inliers
    return best if best is not None and best.sum() >= _MIN_FLOOR_GAUSSIANS else None


def find_floor(
    arrays: GaussianArrays, world_from_cam: np.ndarray, structure: StructureCalibration | None, seed: int = 0
) -> FloorReference | None:
    """The floor reference of a map (see the module docstring), or None with a logged reason."""
    opaque = 1.0 / (1.0 + np.exp(-arrays.opacity_logits)) >= 0.5
    labelled_mask = floor_gaussians(arrays) & opaque
    labelled = int(labelled_mask.sum()) >= _MIN_FLOOR_GAUSSIANS
    means = arrays.means.astype(np.float64)
    if structure is not None:
        up, height = _from_structure(structure, means[labelled_mask] if labelled else means)
        return FloorReference(up, height, "structure", labelled)
    if labelled:
        points = means[labelled_mask]
        up = _orient(_plane_fit(points), points, world_from_cam)
        return FloorReference(up, float(np.median(points @ up)), "semantic", True)
    up_hint = _camera_up(world_from_cam)
    below = means[opaque & (means @ up_hint < (world_from_cam[:, :3, 3] @ up_hint).min() - _BELOW_CAMERAS_M)]
    inliers = _ransac_floor(below, up_hint, np.random.default_rng(seed))
    if inliers is None:
        logger.warning(
            "no floor found (no structure.json, no floor labels, no plane below the cameras): "
            "the floor-normal term is skipped"
        )
        return None
    points = below[inliers]
    up = _orient(_plane_fit(points), points, world_from_cam)
    return FloorReference(up, float(np.median(points @ up)), "geometry", False)
