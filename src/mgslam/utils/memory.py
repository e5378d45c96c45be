"""The process's resident memory, for the memory figures of a run."""

from __future__ import annotations

import os
import resource
import sys


def _rusage_peak_bytes() -> int:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak if sys.platform == "darwin" else peak * 1024)  # bytes on macOS, KiB elsewhere


def resident_bytes() -> int:
    """Current resident set size of this process in bytes (Linux ``/proc/self/statm``; elsewhere the
    peak so far)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return _rusage_peak_bytes()


def peak_resident_bytes() -> int:
    """Largest resident set size of this process so far, in bytes (``getrusage``, which the kernel
    updates lazily, or the current size when that is larger)."""
    return max(_rusage_peak_bytes(), resident_bytes())
