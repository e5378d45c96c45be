"""A saved tracking map: written and read back unchanged, refused for another camera, reused by a
second tracker that localises in it (and extends it, or not with ``localize_only``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mgslam.config.tracking import tracking_preset
from mgslam.geometry import invert
from mgslam.tracking import STATE_OK, Tracker
from mgslam.tracking.map import Map
from mgslam.tracking.map_file import MapReuseError, load_tracking_map, restore_tracking_map, save_tracking_map

FIRST_RUN = range(0, 60)
#: The second run starts in the part of the room the first one mapped and goes beyond it.
SECOND_RUN = range(40, 110)


@pytest.fixture(scope="module")
def saved_run(synthetic_room, tmp_path_factory):
    """A run folder holding the tracking map of frames 0-59, and the tracker that made it."""
    root = tmp_path_factory.mktemp("first_run")
    (root / "checkpoint").mkdir()
    tracker = Tracker(synthetic_room.camera, tracking_preset("default"))
    with tracker:
        for i in FIRST_RUN:
            tracker.track(synthetic_room[i])
        tracker.wait_for_mapping()
        n = save_tracking_map(root / "checkpoint" / "tracking_map.npz", tracker.map, synthetic_room.camera)
    assert n == len(tracker.map.live_keyframes()) >= 5
    return root, tracker


def _gt_in_first_frame(sequence, index: int) -> np.ndarray:
    _, gt = sequence.ground_truth()
    return invert(gt[0]) @ gt[index]


def test_the_saved_map_reads_back_unchanged(synthetic_room, saved_run):
    root, tracker = saved_run
    original = tracker.map
    restored = Map()
    restore_tracking_map(restored, load_tracking_map(root, synthetic_room.camera), synthetic_room.camera,
                         tracker.config)  # fmt: skip
    live = {kf.id: kf for kf in original.live_keyframes()}
    for kf in live.values():  # the live graph lags behind the last edits; the restored one is fresh
        original.update_covisibility(kf)
    assert sorted(restored.keyframes) == sorted(live)
    for kf_id, kf in live.items():
        back = restored.keyframes[kf_id]
        np.testing.assert_array_equal(back.cam_from_world, kf.cam_from_world)
        np.testing.assert_array_equal(back.point_lm, kf.point_lm)
        np.testing.assert_array_equal(back.line_lm, kf.line_lm)
        np.testing.assert_array_equal(back.features.points.descriptors, kf.features.points.descriptors)
        np.testing.assert_array_equal(back.obs.point_obs, kf.obs.point_obs)
        assert back.covisible == kf.covisible
    for table, back in ((original.points, restored.points), (original.lines, restored.lines)):
        n = len(table)
        assert len(back) == n
        np.testing.assert_array_equal(back.geometry[:n], table.geometry[:n])
        np.testing.assert_array_equal(back.alive[:n], table.alive[:n])
        np.testing.assert_array_equal(back.n_obs[:n], table.n_obs[:n])
        assert back.observations == table.observations[:n]
    assert restored.new_keyframe_id() == max(live) + 1


def test_a_map_of_another_camera_or_a_corrupt_one_is_refused(synthetic_room, saved_run, tmp_path):
    root, _ = saved_run
    (tmp_path / "checkpoint").mkdir()
    (tmp_path / "checkpoint" / "tracking_map.npz").write_bytes(b"not a map")
    with pytest.raises(MapReuseError, match="unreadable or truncated"):
        load_tracking_map(tmp_path, synthetic_room.camera)
    other = dataclasses.replace(synthetic_room.camera, fx=synthetic_room.camera.fx * 1.01)
    with pytest.raises(MapReuseError, match="another camera"):
        load_tracking_map(root, other)
    with pytest.raises(MapReuseError, match="no saved tracking map"):
        load_tracking_map(root / "checkpoint", synthetic_room.camera)


def _second_run(sequence, root, *, localize_only: bool):
    saved = load_tracking_map(root, sequence.camera)
    with Tracker(sequence.camera, tracking_preset("default"), localize_only=localize_only) as tracker:
        n_saved = tracker.reuse_map(saved)
        results = {i: tracker.track(sequence[i]) for i in SECOND_RUN}
        tracker.wait_for_mapping()
        keyframes = tracker.keyframes()
    return n_saved, saved, results, keyframes


@pytest.mark.parametrize("localize_only", [False, True])
def test_a_second_run_localises_in_the_saved_map(synthetic_room, saved_run, localize_only):
    root, _ = saved_run
    n_saved, saved, results, keyframes = _second_run(synthetic_room, root, localize_only=localize_only)
    first_ok = next(i for i in SECOND_RUN if results[i].state == STATE_OK)
    assert first_ok - SECOND_RUN[0] < 5  # relocalised in the saved map (measured: on the first frame)
    assert results[SECOND_RUN[0]].state != "init"  # no new map was started
    # Poses are in the saved map's world (the first run's first frame), frames 40-59 seen by both
    # runs and 60-109 beyond the saved map.
    tracked = [i for i in SECOND_RUN if i >= first_ok and results[i].state == STATE_OK]
    assert len(tracked) >= 0.9 * (SECOND_RUN[-1] + 1 - first_ok)
    errors = [
        np.linalg.norm(results[i].world_from_cam[:3, 3] - _gt_in_first_frame(synthetic_room, i)[:3, 3])
        for i in tracked
    ]
    assert max(errors) < 0.05  # measured: 1.05 cm extending the map, 2.76 cm localising only
    saved_ids = {int(item["id"]) for item in saved.tree["keyframes"]}
    ids = {kf.id for kf in keyframes}
    if localize_only:
        assert ids <= saved_ids  # no keyframe made (local mapping may not cull either: none runs)
        assert len(ids) == n_saved
    else:
        new = ids - saved_ids
        assert new and min(new) > max(saved_ids)  # the map was extended, ids continue
