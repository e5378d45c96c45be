"""Refinement of the Manhattan axes from plane positions: exact planes, noise and clutter, one axis."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mgslam.structure.refine import PlanePoints, refine_axes

TRUE = Rotation.from_euler("xyz", [14.0, -7.0, 52.0], degrees=True).as_matrix()  # world_from_manhattan
# The line-based axes: 1.2 deg off, about a horizontal and a tilted direction.
START = TRUE @ Rotation.from_rotvec(np.deg2rad(1.2) * np.array([0.6, 0.8, 0.0])).as_matrix()
W, D, H = 7.0, 4.5, 2.7


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.rad2deg(Rotation.from_matrix(a.T @ b).magnitude()))


def _room(rng: np.random.Generator, noise_m: float, clutter: float) -> list[tuple[int, np.ndarray]]:
    """(axis, K×3 true-Manhattan points): the floor, a 0.4 m band of ceiling along the walls (the
    camera looked down), four walls; ``clutter`` of each plane's points scattered within 12 cm."""

    def sample(n, lo, hi):
        return rng.uniform(lo, hi, (n, 3))

    floor = sample(6000, [0, 0, 0], [W, D, 0])
    ceiling = sample(6000, [0, 0, H], [W, D, H])
    near_wall = np.minimum.reduce([ceiling[:, 0], W - ceiling[:, 0], ceiling[:, 1], D - ceiling[:, 1]])
    planes = [(2, floor), (2, ceiling[near_wall < 0.4])]
    walls = ((0, 0.0, [0, D, H]), (0, W, [0, D, H]), (1, 0.0, [W, 0, H]), (1, D, [W, 0, H]))
    for axis, offset, extent in walls:
        points = sample(3000, [0, 0, 0], extent)
        points[:, axis] = offset
        planes.append((axis, points))
    out = []
    for axis, points in planes:
        points = points.copy()
        points[:, axis] += rng.normal(0, noise_m, len(points))
        n_out = int(clutter * len(points))
        points[:n_out, axis] += rng.uniform(-0.12, 0.12, n_out)  # furniture, trim, posters
        out.append((axis, points))
    return out


def _in_start_frame(planes) -> list[PlanePoints]:
    start_from_true = START.T @ TRUE
    return [PlanePoints(axis, points @ start_from_true.T) for axis, points in planes]


def test_exact_planes_give_the_true_axes():
    planes = _in_start_frame(_room(np.random.default_rng(0), 0.0, 0.0))
    Q = refine_axes(planes)
    np.testing.assert_allclose(Q.T @ Q, np.eye(3), atol=1e-12)
    assert _angle_deg(START, TRUE) > 1.19
    assert _angle_deg(START @ Q, TRUE) < 0.005


def test_noise_and_clutter_inside_the_bands_barely_move_the_axes():
    planes = _in_start_frame(_room(np.random.default_rng(1), 0.004, 0.15))
    assert _angle_deg(START @ refine_axes(planes), TRUE) < 0.05


def test_an_axis_no_plane_constrains_stays_where_the_lines_put_it():
    floor_only = _in_start_frame(_room(np.random.default_rng(2), 0.002, 0.0)[:1])
    R = START @ refine_axes(floor_only)
    assert np.rad2deg(np.arccos(min(1.0, R[:, 2] @ TRUE[:, 2]))) < 0.02  # the floor fixes up ...
    # ... and the yaw about it is the start's: x keeps its direction projected on the floor.
    x_start = START[:, 0] - (START[:, 0] @ R[:, 2]) * R[:, 2]
    assert np.rad2deg(np.arccos(min(1.0, R[:, 0] @ x_start / np.linalg.norm(x_start)))) < 0.01
