"""Reading input files (lists, trajectories, calibration files, PLY) with one clear error each.

A path that is missing, a folder, a symlink loop, unreadable, or (for text that must be UTF-8)
not UTF-8 becomes one :class:`~mgslam.errors.DatasetError` naming the file, instead of an
``OSError`` or ``UnicodeDecodeError`` traceback.
"""

from __future__ import annotations

from pathlib import Path

from mgslam.errors import DatasetError


def read_input_bytes(path: str | Path, what: str) -> bytes:
    """The bytes of ``path``; a :class:`DatasetError` naming it when it is missing, a folder or unreadable.

    Args:
        what: what the file is, for messages ("trajectory file", "PLY file").
    """
    path = Path(path)
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise DatasetError(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise DatasetError(f"{path}: expected a {what}, found a folder") from None
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from exc


def read_text_file(path: str | Path, what: str, *, strict_utf8: bool = False) -> str:
    """The text of ``path``.

    Args:
        path: the file.
        what: what the file is, for messages ("trajectory file", "calibration file").
        strict_utf8: refuse bytes that are not UTF-8 (naming the line); otherwise they become
            U+FFFD, which later fails as a bad number or a missing file name.

    Raises:
        DatasetError: the file is missing, a folder, unreadable, or not UTF-8 when required.
    """
    data = read_input_bytes(path, what)
    if not strict_utf8:
        return data.decode("utf-8", errors="replace")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise DatasetError(
            f"{path}: line {line} is not UTF-8 text (byte 0x{data[exc.start]:02x}); "
            f"save the {what} as UTF-8"
        ) from None
