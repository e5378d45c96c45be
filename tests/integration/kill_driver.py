"""Runs the ``mgslam`` command line and SIGKILLs itself at one point (a test helper).

Usage: ``python -m tests.integration.kill_driver POINT N -- ARGS...``, where POINT is

- ``track``: at the start of the N-th frame tracked;
- ``checkpoint``: right after the N-th checkpoint write (any kind: mapper state or stage marker);
- ``finish``: when mapping starts finishing its queue (N = 1);
- ``refine``: at the N-th render of the final refinement;
- ``outputs``: after trajectory.txt and keyframes.txt are written, before map.ply (N = 1);
- ``evaluation``: after the evaluation wrote metrics.json, before report.html (N = 1);
- ``none``: no kill; prints ``checkpoint writes: W`` and ``frames tracked: F`` to stderr at exit.

The kill is a real SIGKILL: nothing runs after it (no ``finally``, no atexit).
"""

from __future__ import annotations

import atexit
import functools
import os
import signal
import sys


def _counting(point: str, n: int):
    counts: dict[str, int] = {}

    def hit(kind: str) -> None:
        counts[kind] = counts.get(kind, 0) + 1
        if kind == point and counts[kind] == n:
            os.kill(os.getpid(), signal.SIGKILL)

    return counts, hit


def _wrap(owner, name: str, *, before=None, after=None) -> None:
    original = getattr(owner, name)

    @functools.wraps(original)
    def wrapper(*args, **kwargs):
        if before is not None:
            before()
        result = original(*args, **kwargs)
        if after is not None:
            after()
        return result

    setattr(owner, name, wrapper)


def install(point: str, n: int) -> dict[str, int]:
    """Patches the kill point in; returns the live counts of every kind."""
    import mgslam.eval.report as report
    import mgslam.pipeline.checkpoint as checkpoint
    from mgslam.io.run_dir import RunDirectory
    from mgslam.mapping import Mapper
    from mgslam.pipeline.mapping_worker import MappingWorker
    from mgslam.tracking import Tracker

    counts, hit = _counting(point, n)
    _wrap(Tracker, "track", before=lambda: hit("track"))
    for name in ("write_checkpoint", "rewrite_checkpoint_meta"):
        _wrap(checkpoint, name, after=lambda: hit("checkpoint"))
    _wrap(MappingWorker, "finish", before=lambda: hit("finish"))
    refining = {"on": False}
    _wrap(Mapper, "refine", before=lambda: refining.update(on=True))
    _wrap(Mapper, "_render", before=lambda: refining["on"] and hit("refine"))
    _wrap(RunDirectory, "write_keyframes", after=lambda: hit("outputs"))
    _wrap(report, "write_report", before=lambda: hit("evaluation"))
    return counts


def main() -> int:
    point, n, separator, *argv = sys.argv[1:]
    assert separator == "--", "usage: kill_driver POINT N -- ARGS..."
    counts = install(point, int(n))
    if point == "none":
        atexit.register(
            lambda: print(
                f"checkpoint writes: {counts.get('checkpoint', 0)}\nframes tracked: {counts.get('track', 0)}",
                file=sys.stderr,
            )
        )
    from mgslam.cli import main as cli_main

    return cli_main(argv)


if __name__ == "__main__":
    sys.exit(main())
