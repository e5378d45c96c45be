"""The run's progress bar: frames, keyframes, Gaussians, ms per stage (tqdm, stderr)."""

from __future__ import annotations

from collections import Counter

from tqdm import tqdm


class RunProgress:
    """A tqdm bar over frames with a live postfix; a no-op when ``enabled`` is False."""

    def __init__(self, n_frames: int, *, enabled: bool = True) -> None:
        self._bar = tqdm(total=n_frames, unit="frame", dynamic_ncols=True, disable=not enabled, desc="mgslam")
        self._states: Counter[str] = Counter()

    def advance(self, *, state: str, **fields: float) -> None:
        self._states[state] += 1
        postfix = {"kf": fields.get("keyframes", 0), "gauss": fields.get("gaussians", 0)}
        if "track_ms" in fields:
            postfix["track_ms"] = f"{fields['track_ms']:.0f}"
        if fields.get("map_backlog"):
            postfix["map_queue"] = fields["map_backlog"]
        lost = self._states.get("lost", 0) + self._states.get("skipped", 0)
        if lost:
            postfix["lost"] = lost
        self._bar.set_postfix(postfix, refresh=False)
        self._bar.update(1)

    def note(self, text: str) -> None:
        self._bar.set_description(f"mgslam: {text}")

    def close(self) -> None:
        self._bar.close()
