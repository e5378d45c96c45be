"""What the observer-cost benchmarks (viewer.py, rerun_cost.py) share: one run of the pipeline with
a frame clock beside the observers, and the alternating off/on runs with their median ratio."""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from collections.abc import Callable

from mgslam.io.run_dir import RunDirectory
from mgslam.pipeline.events import RunObserver
from mgslam.pipeline.system import SlamSystem

FPS_KEYS = ("tracking_fps", "loop_fps")


class FrameClock(RunObserver):
    """perf_counter at every tracked frame."""

    def __init__(self) -> None:
        self.times: list[float] = []

    def frame_tracked(self, event) -> None:
        self.times.append(time.perf_counter())

    def loop_fps(self) -> float:
        return (len(self.times) - 1) / (self.times[-1] - self.times[0])


def timed_run(sequence, config, observers: tuple[RunObserver, ...] = ()) -> dict:
    """One SlamSystem run into a temporary folder: the tracker's FPS (time inside Tracker.track) and
    the loop's FPS (frames per second of the whole tracking loop, observers' callbacks included)."""
    clock = FrameClock()
    with tempfile.TemporaryDirectory() as folder:
        summary = SlamSystem(sequence, config, RunDirectory(folder), observers=(clock, *observers)).run(
            show_progress=False
        )
    return {"tracking_fps": summary.tracking_fps, "loop_fps": clock.loop_fps(),
            "load_average": os.getloadavg()[0]}


def alternate(repeats: int, one_run: Callable[[bool], dict], what: str) -> tuple[list[dict], dict]:
    """Runs ``one_run(with_observer)`` off/on (then on/off, ...) ``repeats`` times; prints each run
    and the medians. Returns the runs and, per FPS key, without / with / ratio / cost."""
    runs = []
    for repeat in range(repeats):
        for on in (False, True) if repeat % 2 == 0 else (True, False):
            run = {what: on, **one_run(on)}
            runs.append(run)
            extra = {k: v for k, v in run.items() if k not in (what, *FPS_KEYS, "load_average")}
            print(f"{what} {'on ' if on else 'off'}: tracking {run['tracking_fps']:.2f} FPS, loop "
                  f"{run['loop_fps']:.2f} FPS, {extra}, load {run['load_average']:.1f}", flush=True)
    summary = {}
    for key in FPS_KEYS:
        off = statistics.median(r[key] for r in runs if not r[what])
        on = statistics.median(r[key] for r in runs if r[what])
        summary[key] = {f"without_{what}": off, f"with_{what}": on, "ratio": on / off, "cost": 1 - on / off}
        cost = 100 * (1 - on / off)
        print(f"{key}: without {off:.2f}, with {on:.2f}, ratio {on / off:.3f} (cost {cost:+.1f} %)")
    print(f"load average {os.getloadavg()}")
    return runs, summary
