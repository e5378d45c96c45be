"""Cost of the live viewer (``mgslam run --viewer``) to tracking speed, measured in one process.

Runs :class:`~mgslam.pipeline.system.SlamSystem` on the synthetic room (cached under
``benchmarks/.cache``) with the ``preview`` preset, alternately without and with a
:class:`~mgslam.viewer.live.LiveViewer` observing it (default redraw rates; no browser connected
unless ``--browser``, which keeps a headless chromium page open on the viewer). Each run reports
the tracker's FPS (time inside ``Tracker.track``) and the loop's FPS (frames per second of the
whole tracking loop: tracking, the observers' callbacks, messages to the mapper), from the time
between the first and last frame events. The cost is ``1 - median(with) / median(without)``;
the issue's target is at most 5 %.

    .venv/bin/python benchmarks/viewer.py [--frames 60] [--size 640x480] [--repeats 3] [--browser]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import threading
import time
from pathlib import Path

from _common import cached_synthetic, write_results
from _observer_cost import alternate, timed_run
from mgslam.config.slam import slam_preset
from mgslam.config.viewer import ViewerConfig
from mgslam.datasets import open_sequence

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "viewer.json"
TARGET_COST = 0.05


def _browser(url: str, stop: threading.Event) -> None:
    from playwright.sync_api import sync_playwright

    from mgslam.viewer.browser import CHROMIUM_ARGS, find_chromium

    with sync_playwright() as driver:
        browser = driver.chromium.launch(executable_path=str(find_chromium()), args=list(CHROMIUM_ARGS))
        page = browser.new_page(viewport={"width": 960, "height": 640})
        page.goto(url)
        stop.wait()
        browser.close()


def one_run(sequence, config, with_viewer: bool, browser: bool) -> dict:
    if not with_viewer:
        return timed_run(sequence, config)
    from mgslam.viewer.live import LiveViewer
    from mgslam.viewer.server import server_url, start_server

    viewer_config = ViewerConfig(port=0)
    viewer = LiveViewer(start_server(viewer_config, "bench"), sequence.camera, viewer_config)
    stop = None
    if browser:
        stop = threading.Event()
        threading.Thread(target=_browser, args=(server_url(viewer.server), stop), daemon=True).start()
        while not viewer.server.get_clients():
            time.sleep(0.2)
    try:
        run = timed_run(sequence, config, (viewer,))
    finally:
        if stop is not None:
            stop.set()
        viewer.close()
    return {**run, "drawn": dict(viewer.drawn)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--size", default="640x480", help="image size WxH of the synthetic room")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--browser", action="store_true", help="keep a headless chromium page on the viewer")
    args = parser.parse_args()
    load_before = os.getloadavg()
    width, height = (int(v) for v in args.size.split("x"))
    sequence = open_sequence(cached_synthetic("room", args.frames, width, height))
    config = dataclasses.replace(slam_preset("preview"), max_frames=args.frames)
    runs, summary = alternate(args.repeats, lambda on: one_run(sequence, config, on, args.browser), "viewer")
    print(f"target: cost <= {100 * TARGET_COST:.0f} %")
    command = f"benchmarks/viewer.py --frames {args.frames} --size {args.size} --repeats {args.repeats}"
    command += " --browser" if args.browser else ""
    results = {"runs": runs, "summary": summary, "target_cost": TARGET_COST}
    write_results(RESULTS, command, load_before, results)


if __name__ == "__main__":
    main()
