"""Refinement of the Manhattan rotation from the positions of the room's planes.

Line directions fix the axes to about a degree (each segment's direction is noisy); the floor,
ceiling and walls are large planes whose Gaussians lie within a centimetre of them, so their
*positions* fix the axes far better — a 1° tilt lifts the far end of a 7 m floor by 12 cm, which
is what puts a completed floor or ceiling outside the room. The refined frame's columns ``q_a``
(in the current Manhattan frame) minimise the robust plane-fit cost

    Σ_j Σ_{i ∈ plane j} w_i (q_{a_j} · (p_i − c_j))²  +  μ ‖Q − I‖²

jointly over every plane ``j`` (normal axis ``a_j``, weighted centroid ``c_j``): the floor and the
ceiling share the up axis, parallel walls share a horizontal one, so the up axis is tied to the
walls' verticality too. ``w_i`` are Cauchy weights of the residuals (iteratively re-weighted, the
centroids re-estimated each round), which discount furniture and trim inside a plane's band.
The tiny ``μ`` term keeps an axis no plane constrains (a room with no wall found) where the
lines put it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

#: Scale of the Cauchy weights (metres): a Gaussian this far off its plane counts half.
RESIDUAL_SCALE_M = 0.01
#: Weight of the prior that keeps unconstrained axes where they were, against the plane cost in
#: units of ``RESIDUAL_SCALE_M²`` per Gaussian (a 0.1° tilt costs 2.5e-3 on a plane 1 m wide, 6e-8
#: in the prior).
PRIOR = 1e-2


@dataclass(frozen=True)
class PlanePoints:
    """The Gaussian centres of one plane: ``points_m`` K×3 (current Manhattan frame, metres) whose
    coordinate ``axis`` is about constant."""

    axis: int
    points_m: np.ndarray


def _scatters(planes: list[PlanePoints], Q: np.ndarray) -> tuple[np.ndarray, float]:
    """Per axis the 3×3 Cauchy-weighted scatter of the planes about their centroids under ``Q``, and
    the total weight (for the normalisation of the cost)."""
    scatter = np.zeros((3, 3, 3))
    total = 0.0
    for plane in planes:
        q = Q[:, plane.axis]
        heights = plane.points_m @ q
        weights = np.ones(len(heights))
        for _ in range(3):  # the weighted centroid and the weights of the residuals about it
            centre = np.sum(weights * heights) / np.sum(weights)
            weights = 1.0 / (1.0 + ((heights - centre) / RESIDUAL_SCALE_M) ** 2)
        centred = plane.points_m - np.sum(weights[:, None] * plane.points_m, axis=0) / np.sum(weights)
        scatter[plane.axis] += (centred * weights[:, None]).T @ centred
        total += float(weights.sum())
    return scatter, total


def refine_axes(planes: list[PlanePoints], rounds: int = 4) -> np.ndarray:
    """``Q`` (3×3 rotation, ``manhattan_from_refined``): the columns are the refined axes in the
    current Manhattan frame; ``R_world_from_manhattan @ Q`` is the refined calibration.

    Args:
        planes: the floor, ceiling and walls with their Gaussians (a plane of fewer than 3 points
            is ignored).
        rounds: re-weighting rounds (each re-estimates the weights under the last rotation).
    """
    planes = [p for p in planes if len(p.points_m) >= 3]
    Q = np.eye(3)
    if not planes:
        return Q
    for _ in range(rounds):
        scatter, total = _scatters(planes, Q)
        scatter /= max(total, 1.0) * RESIDUAL_SCALE_M**2

        def cost(rotvec: np.ndarray, scatter=scatter, start=Q) -> float:
            candidate = start @ Rotation.from_rotvec(rotvec).as_matrix()
            planes_cost = sum(candidate[:, a] @ scatter[a] @ candidate[:, a] for a in range(3))
            return float(planes_cost + PRIOR * np.sum((candidate - np.eye(3)) ** 2))

        step = minimize(cost, np.zeros(3), method="BFGS", options={"gtol": 1e-10})
        Q = Q @ Rotation.from_rotvec(step.x).as_matrix()
    return Q
