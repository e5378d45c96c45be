"""Structure completion on a synthetic box room: planes, boundary, the square hole, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from tests.unit.structure.synthetic_room import (
    DEPTH_M,
    HEIGHT_M,
    HOLE_HI_M,
    HOLE_LO_M,
    WIDTH_M,
    checker,
    room_cameras,
    room_lines,
    room_map,
    subset,
)

from mgslam.config.structure import StructureConfig
from mgslam.io.line_landmarks import LineLandmarks
from mgslam.io.ply_gaussians import sh_dc_to_rgb
from mgslam.io.structure_file import StructurePlane
from mgslam.structure import StructureError, complete_structure
from mgslam.structure.boundary import room_boundary
from mgslam.structure.holes import dbscan_inliers, surface_density

TILT = Rotation.from_euler("xyz", [8.0, -5.0, 30.0], degrees=True).as_matrix()
CONFIG = StructureConfig(colour_method="knn")


def _complete(labels: bool = True, **changes):
    config = StructureConfig(**({"colour_method": "knn"} | changes))
    return complete_structure(room_map(TILT, labels=labels), room_lines(TILT), room_cameras(TILT), config)


@pytest.mark.parametrize("labels", [True, False])
def test_square_floor_hole_is_filled_exactly(labels):
    result = _complete(labels)
    planes = {p.kind: p for p in result.calibration.planes if p.kind != "wall"}
    assert planes["floor"].offset_m == pytest.approx(
        0.0, abs=5e-3
    )  # 0.3 deg line noise tilts the frame a little
    assert planes["ceiling"].offset_m == pytest.approx(HEIGHT_M, abs=5e-3)
    assert planes["floor"].source == ("semantic" if labels else "geometry")
    walls = sorted((p.axis, round(p.offset_m, 2)) for p in result.calibration.planes if p.kind == "wall")
    assert walls == [(0, 0.0), (0, WIDTH_M), (1, 0.0), (1, DEPTH_M)]
    floor = next(s for s in result.surfaces if s.plane.kind == "floor")
    spacing = CONFIG.grid_spacing_m
    # Every added floor Gaussian lies in the hole (within one cell of its edge) ...
    assert np.all(floor.new_xy > HOLE_LO_M - spacing) and np.all(floor.new_xy < HOLE_HI_M + spacing)
    # ... and the hole's cells are all filled: the added count is the hole's area in cells (a row of
    # cells along an edge may fall within a Gaussian radius of the observed floor).
    per_side = (HOLE_HI_M - HOLE_LO_M) / spacing
    assert np.prod(per_side - 1) <= len(floor.new_xy) <= np.prod(per_side + 1)
    # No cell of the hole's interior is left empty.
    interior = floor.grid.centres_m()
    inside = np.all((interior > HOLE_LO_M + spacing) & (interior < HOLE_HI_M - spacing), axis=1)
    assert floor.grid.holes.reshape(-1)[inside].all()
    ceiling = next(s for s in result.surfaces if s.plane.kind == "ceiling")
    assert len(ceiling.new_xy) == 0  # the ceiling is whole
    assert result.n_added == len(floor.new_xy)
    # The new Gaussians sit on the floor plane in the world frame, flat along its normal.
    new = result.gaussians.means[result.added].astype(np.float64)
    np.testing.assert_allclose((new @ TILT)[:, 2], 0.0, atol=5e-3)
    in_estimated_frame = new @ result.calibration.R_world_from_manhattan
    np.testing.assert_allclose(in_estimated_frame[:, :2], floor.new_xy, atol=1e-5)
    np.testing.assert_allclose(in_estimated_frame[:, 2], floor.plane.offset_m, atol=1e-5)


def test_new_colours_follow_the_checkerboard():
    result = _complete()
    floor = next(s for s in result.surfaces if s.plane.kind == "floor")
    rgb = sh_dc_to_rgb(result.gaussians.sh_dc[result.added])
    # The hole straddles six 0.7 m squares; knn copies the nearest observed square's colour.
    error = np.abs(rgb - checker(floor.new_xy)).mean()
    assert error < 0.07
    # Patch inpainting continues the checker's edges across the hole: several times better.
    patch = _complete(colour_method="patch")
    patch_rgb = sh_dc_to_rgb(patch.gaussians.sh_dc[patch.added])
    assert np.abs(patch_rgb - checker(floor.new_xy)).mean() < 0.5 * error


def test_boundary_stays_inside_the_walls():
    result = _complete()
    lo, hi = result.calibration.boundary_min_m, result.calibration.boundary_max_m
    np.testing.assert_allclose(lo, [0.0, 0.0, 0.0], atol=5e-3)
    np.testing.assert_allclose(hi, [WIDTH_M, DEPTH_M, HEIGHT_M], atol=5e-3)


def test_room_boundary_reaches_the_walls_and_stops_at_them():
    # Lines seen through a door end at x = 7 beyond the wall x = 5; none reached the far wall x = 0
    # (the room's far part was seen only as walls): the walls bound both sides of x.
    endpoints = np.array([[1.9, 0.5, 0], [7.0, 3.6, 0]])
    walls = [StructurePlane("wall", 0, 0.0), StructurePlane("wall", 0, 5.0)]
    lo, hi = room_boundary(endpoints, walls, inside_m=np.array([2.5, 2.0]))
    np.testing.assert_allclose(lo, [0.0, 0.5])  # y has no wall: the lines' extent stays
    np.testing.assert_allclose(hi, [5.0, 3.6])
    # A wall bounds the side of the inside point it is on, however far the lines stop from it.
    lo, hi = room_boundary(np.array([[0.5, 0, 0], [1.0, 4, 0]]), walls[1:], inside_m=np.array([0.8, 2.0]))
    assert lo[0] == 0.5 and hi[0] == 5.0


def test_density_of_one_gaussian_matches_the_closed_form():
    cov = np.array([[[0.04**2, 0.0], [0.0, 0.02**2]]])
    grid = surface_density(
        np.zeros((1, 2)), cov, np.array([0.8]), np.array([-0.1, -0.1]), np.array([0.1, 0.1]), 0.05, 0.5
    )
    centres = grid.centres_m().reshape((*grid.density.shape, 2))
    expected = 0.8 * np.exp(-0.5 * (centres[..., 0] ** 2 / 0.04**2 + centres[..., 1] ** 2 / 0.02**2))
    np.testing.assert_allclose(grid.density, expected, rtol=1e-6)
    np.testing.assert_array_equal(grid.holes, expected < 0.5)


def test_dbscan_drops_isolated_points():
    rng = np.random.default_rng(0)
    dense = rng.uniform(0, 1, (4000, 3)) * [1, 1, 0.01]
    strays = np.array([[3.0, 3.0, 0.0], [-2.0, 0.5, 0.0]])
    keep = dbscan_inliers(np.vstack([dense, strays]), 0.08, 8)
    assert keep[:4000].all() and not keep[4000:].any()


def test_no_lines_is_an_error():
    empty = LineLandmarks(np.zeros((0, 2, 3)), np.zeros(0, np.int64))
    with pytest.raises(StructureError, match="no 3D line landmarks"):
        complete_structure(room_map(TILT), empty, room_cameras(TILT), CONFIG)


def test_no_floor_is_an_error():
    gaussians = room_map(TILT, labels=False)
    gaussians = subset(gaussians, (gaussians.means.astype(np.float64) @ TILT)[:, 2] > 0.05)  # no floor
    with pytest.raises(StructureError, match="no floor"):
        complete_structure(gaussians, room_lines(TILT), room_cameras(TILT), CONFIG)


def test_a_shelf_top_under_an_unseen_ceiling_is_not_taken_for_the_ceiling():
    gaussians = room_map(TILT, labels=False)
    up = (gaussians.means.astype(np.float64) @ TILT)[:, 2]
    gaussians = subset(gaussians, up < HEIGHT_M - 0.05)  # the ceiling was never seen
    xx, yy = np.meshgrid(np.arange(0.5, 2.5, 0.03), np.arange(0.2, 1.2, 0.03))
    shelf = np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, 1.9)]) @ TILT.T
    n = len(shelf)
    for name, extra in (
        ("means", shelf.astype(np.float32)),
        ("log_scales", gaussians.log_scales[:n]),
        ("quats_xyzw", np.tile(gaussians.quats_xyzw[0], (n, 1))),  # the floor's orientation: flat, up
        ("opacity_logits", gaussians.opacity_logits[:n]),
        ("sh_dc", gaussians.sh_dc[:n]),
        ("semantics", gaussians.semantics[:n]),
        ("anchor_kf", gaussians.anchor_kf[:n]),
    ):
        setattr(gaussians, name, np.concatenate([getattr(gaussians, name), extra]))
    result = complete_structure(gaussians, room_lines(TILT), room_cameras(TILT), CONFIG)
    kinds = [p.kind for p in result.calibration.planes]
    assert "ceiling" not in kinds and "floor" in kinds
    assert all(s.plane.kind == "floor" for s in result.surfaces)


def test_a_surface_without_observed_gaussians_gets_nothing():
    from mgslam.structure.completion import _complete_surface
    from mgslam.structure.frame import to_manhattan

    gaussians = room_map(TILT)
    m = to_manhattan(gaussians, TILT, CONFIG.flat_ratio)
    rgb = np.full((len(gaussians), 3), 0.5)
    nowhere = StructurePlane("floor", 2, -5.0, 0, "geometry")
    surface = _complete_surface(m, rgb, nowhere, np.zeros(2), np.array([WIDTH_M, DEPTH_M]), CONFIG, False)
    assert len(surface.new_xy) == 0 and len(surface.new_rgb) == 0


def _true_frame(result) -> np.ndarray:
    """The added Gaussians' centres in the true Manhattan frame (K×3)."""
    return result.gaussians.means[result.added].astype(np.float64) @ TILT


def test_far_part_seen_only_as_walls_is_completed_up_to_them_at_the_right_heights():
    # The camera saw the floor only in the near half (x < 2.5), the ceiling only along the walls,
    # and lines only in the near half; the line-based axes are tilted by 1 deg.
    gaussians = room_map(TILT, labels=False, hole=False)
    true_m = gaussians.means.astype(np.float64) @ TILT
    x, y = true_m[:, 0], true_m[:, 1]
    near_wall = np.minimum.reduce([x, WIDTH_M - x, y, DEPTH_M - y])
    floor, ceiling = np.abs(true_m[:, 2]) < 0.05, np.abs(true_m[:, 2] - HEIGHT_M) < 0.05
    gaussians = subset(gaussians, ~(floor & (x > 2.5)) & ~(ceiling & (near_wall > 0.4)))
    tilted = TILT @ Rotation.from_euler("y", 1.0, degrees=True).as_matrix()
    lines = room_lines(tilted)
    near = np.all((lines.endpoints_in_world @ tilted)[:, :, 0] < 2.5, axis=1)
    lines = LineLandmarks(lines.endpoints_in_world[near], lines.n_obs[near])
    refined = StructureConfig(colour_method="knn", refine_axes=True)
    result = complete_structure(gaussians, lines, room_cameras(TILT), refined)
    R = result.calibration.R_world_from_manhattan
    assert np.rad2deg(Rotation.from_matrix(R.T @ TILT).magnitude()) < 0.05
    assert result.calibration.axes_source == "lines+planes"
    np.testing.assert_allclose(result.calibration.boundary_min_m, [0.0, 0.0, 0.0], atol=5e-3)
    np.testing.assert_allclose(result.calibration.boundary_max_m, [WIDTH_M, DEPTH_M, HEIGHT_M], atol=5e-3)
    added = _true_frame(result)
    # Nothing beyond the wall planes; the new Gaussians lie on the floor or the ceiling.
    assert np.all(added[:, :2] > -1e-3) and np.all(added[:, :2] < [WIDTH_M + 1e-3, DEPTH_M + 1e-3])
    on_floor = np.abs(added[:, 2]) < 3e-3
    assert np.all(on_floor | (np.abs(added[:, 2] - HEIGHT_M) < 3e-3))
    # Every point of the true floor and ceiling is within 5 cm of a Gaussian afterwards.
    xx, yy = np.meshgrid(np.arange(0.01, WIDTH_M, 0.02), np.arange(0.01, DEPTH_M, 0.02))
    xy = np.column_stack([xx.ravel(), yy.ravel()])
    centres = result.gaussians.means.astype(np.float64) @ TILT
    for height in (0.0, HEIGHT_M):
        truth = np.column_stack([xy, np.full(len(xy), height)])
        assert cKDTree(centres).query(truth, distance_upper_bound=0.05)[0].max() < 0.05
    assert added[on_floor, 0].min() > 2.5 - 2 * CONFIG.grid_spacing_m  # the floor was added where unseen
