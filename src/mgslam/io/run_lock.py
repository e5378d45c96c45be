"""One process owns a run folder at a time: ``run.lock``, an advisory lock file holding the owner's pid.

The lock is an exclusive ``flock`` on the file, so the kernel releases it when its owner dies
(Ctrl-C, crash, SIGKILL); the pid and host written inside say who holds it. A second process is
refused with the owner's pid. A lock file left behind by a dead process (its flock is free) is
taken over with a warning naming that pid. The file is removed when the owner releases it.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import os
import socket
from pathlib import Path

from mgslam.errors import MgslamError

logger = logging.getLogger(__name__)


class RunLockedError(MgslamError):
    """The run folder is owned by another live process."""


class RunLock:
    """Context manager holding ``path`` locked (see the module docstring).

    Raises:
        RunLockedError: another process holds the lock.
        MgslamError: the lock file cannot be created (read-only folder, a symlink at its path).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._fd: int | None = None

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def acquire(self) -> None:
        while True:  # retry when the file was replaced between open and flock
            fd = self._open()
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = _read(fd)
                os.close(fd)
                raise RunLockedError(
                    f"{self.path.parent}: in use by another mgslam process ({owner or 'pid unknown'}, "
                    f"lock file {self.path}); wait for it to finish or choose another --out"
                ) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path, follow_symlinks=False).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        previous = _read(fd)
        if previous:
            logger.warning("%s: taking over the stale lock of a process that is gone (%s)",
                           self.path, previous)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        os.fsync(fd)
        self._fd = fd

    def _open(self) -> int:
        try:
            return os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
        except OSError as exc:
            raise MgslamError(f"{self.path}: cannot create the run's lock file ({exc.strerror})") from exc

    def release(self) -> None:
        if self._fd is None:
            return
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        os.close(self._fd)  # closing releases the flock
        self._fd = None


def _read(fd: int) -> str:
    return os.pread(fd, 200, 0).decode("utf-8", "replace").strip()
