"""Another process that holds a run folder's lock while a test runs."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

_HOLD = "import sys, time; from mgslam.io.run_lock import RunLock\nwith RunLock(sys.argv[1]):\n" \
    "    print('locked', flush=True); time.sleep(120)"


@contextlib.contextmanager
def held_lock(path: Path) -> Iterator[subprocess.Popen]:
    """Yields a live process holding ``path`` locked; SIGKILLs it on exit (its lock file stays)."""
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        yield holder
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()
