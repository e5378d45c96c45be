"""Map bookkeeping: observations, fusion of duplicates, keyframe removal, covisibility."""

from __future__ import annotations

import numpy as np

from mgslam.features import FrameFeatures, LineFeatures, PointFeatures
from mgslam.tracking.map import LINE, POINT, Keyframe, Map
from mgslam.tracking.observations import FrameObservations


def _keyframe(world: Map, n_points: int) -> Keyframe:
    pts = PointFeatures.empty()
    pts = PointFeatures(
        keypoints_px=np.zeros((n_points, 2), np.float32),
        octave=np.zeros(n_points, np.int32),
        response=np.zeros(n_points, np.float32),
        angle_deg=np.zeros(n_points, np.float32),
        descriptors=np.zeros((n_points, 32), np.uint8),
        depth_m=np.ones(n_points, np.float32),
        points_in_cam=np.zeros((n_points, 3), np.float32),
    )
    features = FrameFeatures(
        pts, LineFeatures.empty(), 640, 480, np.ones(8, np.float32), np.ones(2, np.float32), {}
    )
    obs = FrameObservations(
        np.zeros((n_points, 3)),
        np.ones(n_points),
        np.zeros((0, 3)),
        np.zeros(0),
        np.zeros((0, 6)),
        np.zeros(0),
    )
    kf = Keyframe(
        world.new_keyframe_id(),
        0,
        0.0,
        np.eye(4),
        features,
        obs,
        np.full(n_points, -1, np.int64),
        np.zeros(0, np.int64),
    )
    world.add_keyframe(kf)
    return kf


def _add_points(world: Map, kf: Keyframe, index: np.ndarray) -> np.ndarray:
    k = len(index)
    ids = world.points.add(
        np.zeros((k, 3)), np.zeros((k, 32), np.uint8), kf.id, index, np.ones(k), np.zeros((k, 3))
    )
    kf.point_lm[index] = ids
    return ids


def _check_counts(world: Map) -> None:
    for table in (world.points, world.lines):
        sizes = [len(o) for o in table.observations]
        np.testing.assert_array_equal(table.n_obs[: len(table)], sizes)


def test_landmark_table_grows_and_keeps_ids():
    world = Map()
    kf = _keyframe(world, 5000)
    ids = _add_points(world, kf, np.arange(5000))
    assert len(world.points) == 5000 and ids[-1] == 4999
    assert world.points.geometry.shape[0] >= 5000
    assert world.points.observations[4321] == {kf.id: 4321}
    np.testing.assert_array_equal(world.points.alive_ids(), np.arange(5000))


def test_observations_covisibility_and_removal():
    world = Map()
    a, b, c = _keyframe(world, 40), _keyframe(world, 40), _keyframe(world, 40)
    ids = _add_points(world, a, np.arange(40))
    for i in range(30):
        world.add_observation(POINT, int(ids[i]), b, i)
    for i in range(10):
        world.add_observation(POINT, int(ids[i]), c, i + 5)
    for kf in (a, b, c):
        world.update_covisibility(kf)
    assert a.covisible[b.id] == 30 and b.covisible[a.id] == 30
    # c shares only 10 (< 15) with a and b: it keeps its single best edge (a, the older on a tie).
    assert len(c.covisible) == 1 and c.covisible[a.id] == 10 and a.covisible[c.id] == 10
    world.erase_observation(POINT, int(ids[0]), b)
    assert b.point_lm[0] == -1 and b.id not in world.points.observations[ids[0]]
    world.remove_keyframe(a)
    assert a.bad and a.id not in b.covisible
    # Landmarks 30..39 were seen only by a: they die with it.
    assert not world.points.alive[ids[30:]].any() and world.points.alive[ids[1:30]].all()
    _check_counts(world)


def test_replace_landmark_moves_observations():
    world = Map()
    a, b = _keyframe(world, 4), _keyframe(world, 4)
    ids_a = _add_points(world, a, np.arange(2))
    ids_b = _add_points(world, b, np.arange(2, 4))
    world.add_observation(POINT, int(ids_a[0]), b, 0)
    world.replace_landmark(POINT, int(ids_b[0]), int(ids_a[1]))
    assert not world.points.alive[ids_b[0]]
    assert world.points.observations[ids_a[1]] == {a.id: 1, b.id: 2}
    assert b.point_lm[2] == ids_a[1]
    world.kill_landmark(POINT, int(ids_a[0]))
    assert a.point_lm[0] == -1 and b.point_lm[0] == -1
    assert world.table(LINE) is world.lines
    _check_counts(world)


def test_line_landmarks_export_alive_segments_with_counts():
    from mgslam.tracking.line_export import line_landmarks

    world = Map()
    a, b = _keyframe(world, 0), _keyframe(world, 0)
    geometry = np.array([[0.0, 0, 0, 1, 0, 0], [0, 0, 0, 0, 2, 0], [0, 0, 0, 0, 0, 3]])
    descriptors = np.zeros((3, 32), np.uint8)
    ids = world.lines.add(geometry, descriptors, a.id, np.arange(3), np.ones(3), np.zeros((3, 3)))
    world.lines.link(int(ids[1]), b.id, 0)
    world.lines.kill(int(ids[2]))
    lines = line_landmarks(world)
    np.testing.assert_allclose(lines.endpoints_in_world, geometry[:2].reshape(2, 2, 3))
    np.testing.assert_array_equal(lines.n_obs, [1, 2])
    np.testing.assert_allclose(lines.lengths_m, [1.0, 2.0])
