"""Output folders: the check before a command writes into one, and the sentence when a write fails.

:func:`check_output_folder` runs before anything is created, so ``--out`` naming a file, a folder
under a file, a dangling or looping symlink, or a read-only place fails at once with one sentence
instead of a traceback from deep in the run. :func:`write_failure` turns the ``OSError`` of a
failed write (a full disk, a quota, a file system remounted read-only) into one sentence that
says what was kept and what is missing; the writes themselves are atomic
(:mod:`mgslam.utils.atomic`), so every file that exists is complete.
"""

from __future__ import annotations

import errno
import tempfile
from collections.abc import Iterable
from pathlib import Path

from mgslam.errors import OutputError

#: errno of a write that failed because of where it went (not a bug), and how to say it.
WRITE_FAILURES = {
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "the disk quota is exceeded",
    errno.EROFS: "the file system is read-only",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EFBIG: "the file is too large for the file system",
}


def _existing_ancestor(path: Path) -> Path:
    for parent in path.absolute().parents:
        if parent.exists() or parent.is_symlink():
            return parent
    return Path(path.absolute().anchor)


def check_output_folder(path: str | Path, option: str = "--out") -> Path:
    """``path`` as a :class:`Path` once it is known that it is, or can become, a writable folder.

    Creates nothing: the probe file it writes (in ``path`` or its nearest existing parent) is
    removed at once.

    Args:
        path: the output folder (it need not exist).
        option: how the user gave it, for messages ("--out").

    Raises:
        OutputError: ``path`` is a file, a broken or looping symlink, lies under a file, or cannot
            be written (read-only file system, no permission).
    """
    path = Path(path)
    if path.is_symlink() and not path.exists():
        raise OutputError(f"{path}: {option} is a broken or looping symbolic link")
    if path.exists() and not path.is_dir():
        raise OutputError(f"{path}: {option} must be a folder, but it is a file")
    probe = path if path.is_dir() else _existing_ancestor(path)
    if not probe.is_dir():
        raise OutputError(f"{path}: {option} cannot be created because {probe} is a file")
    try:
        with tempfile.TemporaryFile(prefix=".mgslam-probe-", dir=probe):
            pass
    except OSError as exc:
        reason = WRITE_FAILURES.get(exc.errno, exc.strerror or str(exc))
        raise OutputError(f"{path}: {option} is not writable ({reason} in {probe})") from None
    return path


def write_failure(exc: OSError, root: Path, outputs: Iterable[Path], advice: str = "") -> OutputError | None:
    """The :class:`OutputError` for a write into ``root`` that failed with ``exc``, or ``None``.

    Args:
        exc: the error; only the kinds in :data:`WRITE_FAILURES` are translated.
        root: the output folder.
        outputs: the files the command writes there; the message lists those that exist (complete,
            since writes are atomic) and those that do not.
        advice: appended to the message ("free space, then ...").
    """
    if exc.errno not in WRITE_FAILURES:
        return None
    outputs = list(outputs)
    kept = [p.name for p in outputs if p.is_file()]
    missing = [p.name for p in outputs if not p.is_file()]
    where = exc.filename or root
    message = (
        f"{where}: cannot write ({WRITE_FAILURES[exc.errno]}); kept in {root}: {', '.join(kept) or 'nothing'}"
        f"; not written: {', '.join(missing) or 'nothing'}"
    )
    return OutputError(f"{message}; {advice}" if advice else message)
