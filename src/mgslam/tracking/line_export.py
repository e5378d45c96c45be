"""The tracker's live 3D line landmarks as plain arrays, for the run folder (``lines.txt``)."""

from __future__ import annotations

from mgslam.io.line_landmarks import LineLandmarks
from mgslam.tracking.map import Map


def line_landmarks(store: Map) -> LineLandmarks:
    """The alive line landmarks of ``store``: world endpoints and observing-keyframe counts."""
    with store.lock:
        ids = store.lines.alive_ids()
        return LineLandmarks.from_rows(store.lines.geometry[ids], store.lines.n_obs[ids])
