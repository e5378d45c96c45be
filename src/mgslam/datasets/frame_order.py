"""Frames in timestamp order: rows listed out of order are sorted, repeated timestamps dropped.

A list written out of order (a merge of two recordings, a shuffled copy) otherwise feeds the
tracker frames that jump back and forth in time, and a repeated timestamp makes the trajectory
ambiguous for evaluation (TUM tools associate by time). Both are warned about with counts, or
refused in strict mode.
"""

from __future__ import annotations

import logging

import numpy as np

from mgslam.errors import DatasetError

logger = logging.getLogger(__name__)


def timestamp_order(timestamps_s: np.ndarray, source: str, *, strict: bool = False) -> np.ndarray:
    """Indices of the frames to use, in increasing timestamp order.

    Rows out of order are sorted (stable) with a warning that counts the rows that moved; a frame
    whose timestamp repeats an earlier one is dropped (the first listed is kept) with a warning
    that counts them.

    Args:
        timestamps_s: N frame timestamps, seconds, in listing order.
        source: what the timestamps came from, leading every message (a file, "folder (rgb.txt)").
        strict: raise instead of sorting or dropping.

    Returns:
        K <= N int64 indices into ``timestamps_s``; ``arange(N)`` when the list is already fine.

    Raises:
        DatasetError: in strict mode, when a timestamp goes backwards or repeats.
    """
    stamps = np.asarray(timestamps_s, dtype=np.float64).reshape(-1)
    n = len(stamps)
    backwards = np.flatnonzero(stamps[1:] < stamps[:-1]) + 1
    order = np.argsort(stamps, kind="stable")
    if len(backwards):
        i = int(backwards[0])
        moved = int(np.count_nonzero(order != np.arange(n)))
        _refuse_or_warn(
            f"{source}: timestamps go backwards at frame {i} ({stamps[i]:.6f} s after "
            f"{stamps[i - 1]:.6f} s); {moved} of {n} frames are out of order",
            "sorted them by timestamp",
            strict,
        )
    repeats = np.flatnonzero(np.diff(stamps[order]) == 0) + 1
    if len(repeats):
        _refuse_or_warn(
            f"{source}: {len(repeats)} of {n} frames repeat an earlier frame's timestamp "
            f"(first: {stamps[order[repeats[0]]]:.6f} s)",
            "dropped them, keeping the first listed",
            strict,
        )
        order = np.delete(order, repeats)
    return order.astype(np.int64)


def _refuse_or_warn(problem: str, remedy: str, strict: bool) -> None:
    if strict:
        raise DatasetError(f"{problem} (refused in strict mode)")
    logger.warning("%s; %s", problem, remedy)
