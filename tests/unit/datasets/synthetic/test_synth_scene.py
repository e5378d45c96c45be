"""Scene files: the labelled mesh, held-out views, camera path in free space, presets."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
from tests.unit.datasets.synthetic.conftest import small_config

from mgslam.datasets import open_sequence
from mgslam.datasets.synthetic import PRESETS, build_scene, read_labelled_mesh_ply
from mgslam.datasets.synthetic.camera_path import PATH_CLEARANCE_M, FreeSpace, plan_path
from mgslam.datasets.synthetic.coverage import ObservedSurface
from mgslam.datasets.synthetic.generate import synth_camera
from mgslam.datasets.synthetic.ply import write_labelled_mesh_ply
from mgslam.datasets.synthetic.raycast import Renderer
from mgslam.errors import ConfigError, DatasetError
from mgslam.types import SEMANTIC_CLASSES


def test_mesh_ply_round_trips_with_labels(clean_room):
    path, _ = clean_room
    scene = build_scene(small_config(preset="room", seed=0))
    vertices, triangles, labels, colours = read_labelled_mesh_ply(path / "scene" / "mesh.ply")
    rotation = np.asarray(open_sequence(path).world_from_manhattan())
    np.testing.assert_allclose(vertices, scene.mesh.vertices_m @ rotation.T, atol=1e-5)
    np.testing.assert_array_equal(triangles, scene.mesh.triangles)
    np.testing.assert_array_equal(labels, scene.mesh.labels)
    assert set(np.unique(labels)) == {SEMANTIC_CLASSES[k] for k in ("floor", "ceiling", "wall", "object")}
    assert colours.shape == (len(triangles), 3)
    # A standard reader sees the same geometry.
    mesh = o3d.io.read_triangle_mesh(str(path / "scene" / "mesh.ply"))
    assert len(mesh.triangles) == len(triangles)
    np.testing.assert_allclose(np.asarray(mesh.vertices), vertices, atol=1e-6)


def test_labelled_ply_reader_rejects_other_files(tmp_path):
    good = tmp_path / "m.ply"
    write_labelled_mesh_ply(good, np.eye(3), np.array([[0, 1, 2]]), np.array([3]), np.array([[1, 2, 3]]))
    assert read_labelled_mesh_ply(good)[2].tolist() == [3]
    (tmp_path / "cut.ply").write_bytes(good.read_bytes()[:-3])
    (tmp_path / "text.ply").write_text("ply\nformat ascii 1.0\nelement vertex 0\nend_header\n")
    for name in ("cut.ply", "text.ply", "missing.ply"):
        with pytest.raises(DatasetError, match=name):
            read_labelled_mesh_ply(tmp_path / name)


def test_heldout_views_exist_and_are_off_the_trajectory(clean_room):
    path, summary = clean_room
    seq = open_sequence(path)
    heldout = seq.heldout()
    assert summary.heldout_views == len(heldout) == 4
    # 24 frames see little of the room; the default 300-frame room reaches HELDOUT_MIN_COVERAGE.
    assert summary.heldout_min_coverage > 0.9
    assert "| coverage |" in (path / "heldout" / "README.md").read_text()
    centres = np.array([f.world_from_cam[:3, 3] for f in seq])
    for frame in heldout:
        assert np.linalg.norm(centres - frame.world_from_cam[:3, 3], axis=1).min() >= 0.2
        assert frame.semantics is not None and np.mean(frame.depth > 0) > 0.95
        assert np.median(frame.depth) > 1.0


def test_observed_surface_covers_the_trajectory_views_and_not_the_view_behind():
    scene = build_scene(small_config(preset="room", seed=0))
    renderer = Renderer(scene, synth_camera(small_config()), shadows=False)
    poses = plan_path(scene, 20, 30.0, np.random.default_rng(0), FreeSpace(scene)).manhattan_from_cam
    observed = ObservedSurface(renderer, poses[:10], 0.3, 6.0, every=1)
    assert observed.coverage(poses[4]) == 1.0  # a pose it was built from
    behind = poses[4].copy()
    behind[:3, :3] = poses[4][:3, :3] @ np.diag([-1.0, 1.0, -1.0])  # turned round on the spot
    assert observed.coverage(behind) < 0.5
    near_only = ObservedSurface(renderer, poses[:10], 0.3, 0.31, every=1)
    assert near_only.coverage(poses[4]) < 0.05  # points beyond the sensor range were not observed


def test_barycentrics_interpolate_the_hit_triangle():
    scene = build_scene(small_config(preset="room", seed=0, texture_size_px=64))
    renderer = Renderer(scene, synth_camera(small_config()), shadows=False)
    free = FreeSpace(scene)
    pose = plan_path(scene, 5, 30.0, np.random.default_rng(0), free).manhattan_from_cam[2]
    hits = renderer.cast(pose)
    corners = scene.mesh.vertices_m[scene.mesh.triangles[hits["prim"]]]  # H×W×3×3
    u, v = hits["bary"][..., :1], hits["bary"][..., 1:]
    interpolated = (1 - u - v) * corners[..., 0, :] + u * corners[..., 1, :] + v * corners[..., 2, :]
    on_ray = hits["origin"] + hits["dirs"] * hits["t"][..., None]
    assert np.all(hits["prim"] >= 0)
    np.testing.assert_allclose(interpolated, on_ray, atol=2e-4)


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_preset_plans_a_path_in_free_space(preset):
    config = small_config(preset=preset, seed=1, texture_size_px=64)
    scene = build_scene(config)
    free = FreeSpace(scene)
    path = plan_path(scene, 120, 30.0, np.random.default_rng(1), free)
    xy = path.manhattan_from_cam[:, :2, 3]
    # Never inside furniture, never closer to a wall or a piece than the clearance.
    for fp in scene.footprints:
        inside = np.all((xy > np.asarray(fp.lo_m) - 0.2) & (xy < np.asarray(fp.hi_m) + 0.2), axis=1)
        assert not inside.any(), fp
    assert free.clearance(xy).min() >= PATH_CLEARANCE_M - 0.05
    # Smooth: no jumps between frames; heights of a hand-held camera.
    steps = np.linalg.norm(np.diff(path.manhattan_from_cam[:, :3, 3], axis=0), axis=1)
    assert steps.max() < 4 * np.median(steps) + 0.02
    assert np.all((path.manhattan_from_cam[:, 2, 3] > 1.0) & (path.manhattan_from_cam[:, 2, 3] < 1.8))
    visited = {i for i, room in enumerate(scene.rooms) if room.contains(xy).any()}
    stops = {s.room for s in scene.tour.stops if hasattr(s, "n")}
    assert stops <= visited
    if scene.tour.closed:  # the loop returns to its start
        assert np.linalg.norm(path.manhattan_from_cam[-1, :3, 3] - path.manhattan_from_cam[0, :3, 3]) < 0.05


def test_multi_room_presets_have_several_rooms_joined_by_doors():
    for preset, rooms in (("loop", 2), ("multiroom", 3)):
        scene = build_scene(small_config(preset=preset, texture_size_px=64))
        assert len(scene.rooms) == rooms and len(scene.doors) >= rooms - 1
    loop = build_scene(small_config(preset="loop", texture_size_px=64))
    assert loop.tour.closed and len(loop.doors) == 2


def test_unknown_preset_is_a_config_error():
    with pytest.raises(ConfigError, match="unknown synthetic preset 'attic'"):
        build_scene(small_config(preset="attic"))


def test_close_views_keep_the_floor_in_view():
    """bare_fast seed 1 (1024 px textures) once turned past a bare wall (frames 163-166: one plane,
    no feature, no junction), where no camera-only tracker holds the pose; close views now keep the
    floor and the wall-floor junction in the lowest rows (without that, this 256 px variant loses the
    floor at frame 222)."""
    config = small_config(preset="bare_fast", seed=1)
    scene = build_scene(config)
    renderer = Renderer(scene, synth_camera(config), shadows=False)
    path = plan_path(scene, 240, 30.0, np.random.default_rng([1, 1]), FreeSpace(scene))
    floor = SEMANTIC_CLASSES["floor"]
    for i, pose in enumerate(path.manhattan_from_cam[::3]):
        prim = renderer.cast(pose)["prim"]
        seen_floor = (np.where(prim >= 0, scene.mesh.labels[prim], -1) == floor).mean()
        assert seen_floor > 0.05, f"frame {3 * i}: the floor is out of view"
