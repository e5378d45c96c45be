"""Structure completion on a synthetic box room: planes, boundary, the square hole, bad input."""

from __future__ import annotations

import numpy as np
import pytest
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


def test_room_boundary_clips_lines_through_a_door_and_snaps_short_ones():
    endpoints = np.array([[0.3, 0.0, 0], [7.0, 4.0, 0]])  # through a door to x = 7; short of x = 0
    walls = [StructurePlane("wall", 0, 0.0), StructurePlane("wall", 0, 5.0)]
    lo, hi = room_boundary(endpoints, walls, wall_snap_m=0.4)
    np.testing.assert_allclose(lo, [0.0, 0.0])
    np.testing.assert_allclose(hi, [5.0, 4.0])
    lo, _ = room_boundary(np.array([[1.0, 0, 0], [4.0, 4, 0]]), walls, wall_snap_m=0.4)
    assert lo[0] == 1.0  # far from the wall: the lines' extent stays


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
    up = (gaussians.means.astype(np.float64) @ TILT)[:, 2]
    keep = up > 0.05  # the floor and the strays below it removed
    for name in ("means", "log_scales", "quats_xyzw", "opacity_logits", "sh_dc", "semantics", "anchor_kf"):
        setattr(gaussians, name, getattr(gaussians, name)[keep])
    with pytest.raises(StructureError, match="no floor"):
        complete_structure(gaussians, room_lines(TILT), room_cameras(TILT), CONFIG)


def test_a_shelf_top_under_an_unseen_ceiling_is_not_taken_for_the_ceiling():
    gaussians = room_map(TILT, labels=False)
    up = (gaussians.means.astype(np.float64) @ TILT)[:, 2]
    keep = up < HEIGHT_M - 0.05  # the ceiling was never seen
    for name in ("means", "log_scales", "quats_xyzw", "opacity_logits", "sh_dc", "semantics", "anchor_kf"):
        setattr(gaussians, name, getattr(gaussians, name)[keep])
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
