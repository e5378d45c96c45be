"""Screenshots of the viewer page in a headless browser: Playwright driving the system's chromium
(Debian package ``chromium``; software WebGL, no display, no network beyond localhost).

The page counts as drawn when a screenshot has enough pixels that are not the page background
(:func:`drawn_fraction`): viser's empty scene shows only a small axes gizmo and the control panel.
"""

from __future__ import annotations

import logging
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mgslam.errors import MgslamError

logger = logging.getLogger(__name__)

#: Executables tried in order (``MGSLAM_CHROMIUM`` names another).
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
#: Software WebGL: no GPU, no display.
CHROMIUM_ARGS = ("--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--mute-audio")
#: viser's background (RGB) and how far (max over channels) a pixel must differ to count as drawn.
BACKGROUND_RGB = (255, 255, 255)
BACKGROUND_TOLERANCE = 40
#: A page whose drawn fraction reaches this counts as showing the scene (the empty page: ~1.5 %,
#: the control panel's text and the axes gizmo).
DRAWN_FRACTION = 0.05


#: viser's pop-up notices (e.g. "software WebGL rendering detected") are left out of screenshots.
_HIDE_NOTIFICATIONS = ".mantine-Notifications-root { display: none !important; }"


class BrowserError(MgslamError):
    """No headless browser or browser driver, or the page did not draw in time."""


@dataclass(frozen=True)
class PageCapture:
    """A screenshot of the viewer page.

    Attributes:
        png: the screenshot, PNG bytes.
        rgb: the same, H×W×3 uint8.
        drawn_fraction: share of pixels that are not background.
        load_s: seconds from the navigation's start until the page was loaded (DOM and canvas).
        drawn_s: seconds from the navigation's start until the screenshot showed the scene.
    """

    png: bytes
    rgb: np.ndarray
    drawn_fraction: float
    load_s: float
    drawn_s: float


def find_chromium() -> Path | None:
    """The chromium executable: ``$MGSLAM_CHROMIUM``, else the first of :data:`CHROMIUM_NAMES` on PATH."""
    named = os.environ.get("MGSLAM_CHROMIUM")
    if named:
        return Path(named) if Path(named).is_file() else None
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return Path(found)
    return None


def drawn_fraction(
    rgb: np.ndarray, background=BACKGROUND_RGB, tolerance: int = BACKGROUND_TOLERANCE
) -> float:
    """Share of the H×W×3 uint8 image's pixels farther than ``tolerance`` from ``background``."""
    difference = np.abs(rgb.astype(np.int16) - np.asarray(background, np.int16)).max(axis=-1)
    return float((difference > tolerance).mean())


def capture_page(
    url: str,
    *,
    timeout_s: float = 60.0,
    size_px: tuple[int, int] = (960, 640),
    min_drawn: float = DRAWN_FRACTION,
    settle_s: float = 0.0,
) -> PageCapture:
    """Opens ``url`` in headless chromium and screenshots it until the scene is drawn.

    Args:
        url: the viewer page.
        timeout_s: give up after this many seconds from the navigation.
        size_px: viewport ``(width, height)``.
        min_drawn: the :func:`drawn_fraction` that counts as drawn.
        settle_s: after the first drawn screenshot, wait this long and take the one returned (lets
            further updates arrive).

    Raises:
        BrowserError: Playwright or chromium is missing, or the page was not drawn within ``timeout_s``.
    """
    try:
        from playwright.sync_api import Error as PlaywrightError
        from playwright.sync_api import sync_playwright
    except ImportError as exc:
        raise BrowserError(
            "screenshots need the optional package playwright; install it with: pip install 'mgslam[viewer]'"
        ) from exc
    chromium = find_chromium()
    if chromium is None:
        raise BrowserError("screenshots need chromium; install it (Debian: apt-get install chromium)")
    width, height = size_px
    try:
        with sync_playwright() as driver:
            browser = driver.chromium.launch(executable_path=str(chromium), args=list(CHROMIUM_ARGS))
            try:
                page = browser.new_page(viewport={"width": width, "height": height})
                start = time.perf_counter()
                page.goto(url, timeout=timeout_s * 1e3)
                page.wait_for_selector("canvas", timeout=timeout_s * 1e3)
                page.add_style_tag(content=_HIDE_NOTIFICATIONS)
                load_s = time.perf_counter() - start
                shot = _wait_until_drawn(page, start, timeout_s, min_drawn)
                drawn_s = time.perf_counter() - start
                if settle_s > 0:
                    time.sleep(settle_s)
                    shot = _screenshot(page)
            finally:
                browser.close()
    except PlaywrightError as exc:
        raise BrowserError(f"{url}: the headless browser failed: {str(exc).splitlines()[0]}") from exc
    png, rgb = shot
    return PageCapture(png, rgb, drawn_fraction(rgb), load_s, drawn_s)


def _screenshot(page) -> tuple[bytes, np.ndarray]:
    png = page.screenshot()
    bgr = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    return png, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _wait_until_drawn(page, start: float, timeout_s: float, min_drawn: float) -> tuple[bytes, np.ndarray]:
    while True:
        png, rgb = _screenshot(page)
        fraction = drawn_fraction(rgb)
        if fraction >= min_drawn:
            return png, rgb
        if time.perf_counter() - start > timeout_s:
            raise BrowserError(
                f"{page.url}: the scene was not drawn within {timeout_s:g} s "
                f"({100 * fraction:.1f}% of the pixels differ from the background)"
            )
        time.sleep(0.25)
