"""The viewer in a real headless browser (chromium driven by Playwright, software WebGL): the page
loads, the scene is drawn, and the live viewer's updates reach a connected page."""

import os
import threading
import time

import numpy as np
import pytest
from tests.unit.viewer.live_events import CAMERA, ORANGE, frame_event, map_event, orange_wall

from mgslam.cli import main
from mgslam.config.viewer import ViewerConfig
from mgslam.io.ply_gaussians import write_gaussian_ply
from mgslam.io.run_dir import RunDirectory

pytest.importorskip("viser")
pytest.importorskip("playwright")

#: The page must load within this many seconds on an idle machine (issue #16), scaled by the load.
LOAD_BUDGET_S = 10.0

pytestmark = pytest.mark.slow


@pytest.fixture(autouse=True)
def _needs_chromium():
    from mgslam.viewer.browser import find_chromium

    if find_chromium() is None:
        pytest.skip("chromium is not installed (make setup installs it)")


def _load_budget_s() -> float:
    return LOAD_BUDGET_S * max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))


def _orange_fraction(rgb: np.ndarray) -> float:
    """Share of pixels within 60 (per channel) of the splats' orange."""
    target = np.asarray(ORANGE) * 255
    return float((np.abs(rgb.astype(float) - target).max(axis=-1) < 60).mean())


def test_mgslam_view_screenshot_shows_the_map(tiny_run, capsys):
    run, data = tiny_run
    files = RunDirectory(run, create=False)
    write_gaussian_ply(files.map_ply, orange_wall())
    files.map_completed_ply.unlink()
    assert main(["view", str(run), "--data", str(data), "--port", "0", "--screenshot"]) == 0
    out = capsys.readouterr().out
    assert "screenshot:" in out and files.viewer_png.is_file()
    import cv2

    rgb = cv2.imread(str(files.viewer_png))[:, :, ::-1]
    assert _orange_fraction(rgb) > 0.03, out
    load_s = float(out.split("page loaded in ")[1].split(" s")[0])
    print(f"page loaded in {load_s:.1f} s; load average {os.getloadavg()}")
    assert load_s < _load_budget_s()


def test_live_viewer_updates_reach_a_connected_page():
    """The page connects to an empty scene; the map sent afterwards is what it draws."""
    from mgslam.viewer.browser import capture_page, drawn_fraction
    from mgslam.viewer.live import LiveViewer
    from mgslam.viewer.server import server_url, start_server

    config = ViewerConfig(port=0, map_every_s=0.1)
    viewer = LiveViewer(start_server(config, "live"), CAMERA, config)
    sent = threading.Event()

    def feed():
        while not viewer.server.get_clients():
            time.sleep(0.1)
        time.sleep(1.0)  # the page has the empty scene
        for i in range(5):
            viewer.frame_tracked(frame_event(i, keyframe=i == 0))
            viewer.map_updated(map_event(i + 1))
            time.sleep(0.2)
        sent.set()

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        capture = capture_page(server_url(viewer.server), timeout_s=120.0, min_drawn=0.06, settle_s=1.0)
    finally:
        viewer.close()
    assert sent.is_set() and viewer.drawn["maps"] >= 1 and viewer.drawn["frames"] >= 1
    assert drawn_fraction(capture.rgb) > 0.06 and _orange_fraction(capture.rgb) > 0.03
