"""Association of two timestamp lists (TUM RGB-D style): rgb ↔ depth, estimate ↔ ground truth."""

from __future__ import annotations

import numpy as np

from mgslam.errors import DatasetError

#: Largest time difference (seconds) for two stamps to be associated, as the TUM benchmark tools.
DEFAULT_MAX_DT_S = 0.02


def associate_timestamps(
    first_s: np.ndarray,
    second_s: np.ndarray,
    *,
    max_dt_s: float = DEFAULT_MAX_DT_S,
    offset_s: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one matching of two timestamp lists, closest pairs first.

    Every pair with ``|first_s[i] - (second_s[j] + offset_s)| <= max_dt_s`` is a candidate;
    candidates are accepted in increasing time difference (ties: lower ``i``, then lower ``j``)
    unless ``i`` or ``j`` is already used — the greedy rule of the TUM ``associate.py`` tool.
    The lists need not be sorted. Work is proportional to the number of candidate pairs.

    Args:
        first_s: N timestamps in seconds.
        second_s: M timestamps in seconds.
        max_dt_s: largest accepted difference, seconds (>= 0).
        offset_s: added to ``second_s`` before matching (a known clock offset).

    Returns:
        ``(index_first, index_second)``: two int64 arrays of equal length K, sorted by ``index_first``;
        ``first_s[index_first[k]]`` is matched with ``second_s[index_second[k]]``. K may be 0.

    Raises:
        DatasetError: a timestamp is NaN or infinite, or ``max_dt_s`` is negative or not finite.
    """
    first = np.asarray(first_s, dtype=np.float64).reshape(-1)
    second = np.asarray(second_s, dtype=np.float64).reshape(-1) + float(offset_s)
    if not (np.isfinite(max_dt_s) and max_dt_s >= 0):
        raise DatasetError(f"timestamp association: max_dt_s must be a finite value >= 0, got {max_dt_s}")
    if not (np.all(np.isfinite(first)) and np.all(np.isfinite(second))):
        raise DatasetError("timestamp association: a timestamp is NaN or infinite")
    order_second = np.argsort(second, kind="stable")
    sorted_second = second[order_second]
    lo = np.searchsorted(sorted_second, first - max_dt_s, side="left")
    hi = np.searchsorted(sorted_second, first + max_dt_s, side="right")
    counts = hi - lo
    index_first = np.repeat(np.arange(len(first)), counts)
    starts = np.repeat(lo - (np.cumsum(counts) - counts), counts)
    index_second = order_second[np.arange(int(counts.sum())) + starts]
    dt = np.abs(first[index_first] - second[index_second])
    inside = dt <= max_dt_s
    index_first, index_second, dt = index_first[inside], index_second[inside], dt[inside]

    used_first = np.zeros(len(first), dtype=bool)
    used_second = np.zeros(len(second), dtype=bool)
    accepted = []
    for k in np.lexsort((index_second, index_first, dt)):
        i, j = index_first[k], index_second[k]
        if not (used_first[i] or used_second[j]):
            used_first[i] = used_second[j] = True
            accepted.append(k)
    accepted = np.asarray(accepted, dtype=np.int64)
    matched_first, matched_second = index_first[accepted], index_second[accepted]
    order = np.argsort(matched_first, kind="stable")
    return matched_first[order].astype(np.int64), matched_second[order].astype(np.int64)
