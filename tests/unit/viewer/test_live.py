"""The live viewer in a real viser server, fed the pipeline's events."""

import time

import pytest
from tests.unit.viewer.live_events import CAMERA, frame_event, map_event

from mgslam.config.viewer import ViewerConfig

pytest.importorskip("viser")


def _viewer(**changes):
    from mgslam.viewer.live import LiveViewer
    from mgslam.viewer.server import start_server

    config = ViewerConfig(port=0, **changes)
    return LiveViewer(start_server(config, "live test"), CAMERA, config)


def test_every_keyframe_and_the_final_map_are_drawn_frames_are_throttled():
    viewer = _viewer(frame_rate_hz=5.0, map_every_s=60.0)
    try:
        start = time.perf_counter()
        for i in range(30):
            viewer.frame_tracked(frame_event(i, keyframe=i % 3 == 0))
            if i % 3 == 0:
                viewer.map_updated(map_event(i // 3 + 1))
        callbacks_s = time.perf_counter() - start
        time.sleep(0.5)
        viewer.map_updated(map_event(10, final=True))
        viewer.run_finished()
        elapsed = time.perf_counter() - start
    finally:
        viewer.close()
    assert viewer.drawn["keyframes"] == 10
    # map_every_s = 60: the first map right away, then only the final one
    assert viewer.drawn["maps"] == 2
    # at most 5 redraws a second (+1: the last pending frame drawn by run_finished)
    assert 1 <= viewer.drawn["frames"] <= 5 * elapsed + 2
    assert callbacks_s < 0.5  # the callbacks only store references


def test_a_failing_snapshot_does_not_stop_the_viewer():
    viewer = _viewer(frame_rate_hz=50.0)

    def broken():
        raise RuntimeError("mapper gone")

    try:
        from mgslam.pipeline.events import MapUpdated

        viewer.map_updated(MapUpdated(1, 5, broken))
        time.sleep(0.3)
        viewer.frame_tracked(frame_event(0, keyframe=True))
        deadline = time.perf_counter() + 10
        while viewer.drawn["frames"] == 0 and time.perf_counter() < deadline:
            time.sleep(0.05)
    finally:
        viewer.close()
    assert viewer.drawn["frames"] == 1 and viewer.drawn["keyframes"] == 1
