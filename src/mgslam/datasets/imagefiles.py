"""Frame image reading with an integrity check of the file before it is decoded.

OpenCV's PNG decoder writes libpng's complaints about a damaged file straight to the process's
stderr and JPEG decoding returns a half-grey image for a truncated file. Checking the container
first (PNG chunk CRCs and the end chunk; JPEG start and end markers) gives one clear
:class:`~mgslam.errors.DatasetError` instead, at the cost of one CRC pass over the bytes
(well under a millisecond for a 640×480 frame).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import cv2
import numpy as np

from mgslam.errors import DatasetError
from mgslam.io.images import read_depth, read_rgb
from mgslam.io.input_file import read_input_bytes

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_START = b"\xff\xd8"
_JPEG_END = b"\xff\xd9"
#: Bytes after a JPEG's end marker that are still accepted (some writers pad files).
_JPEG_TAIL_SLACK = 4096


def check_image_file(path: Path) -> None:
    """Raises :class:`DatasetError` naming ``path`` when the PNG/JPEG container is damaged.

    Other formats are left to the decoder.
    """
    path = Path(path)
    data = read_input_bytes(path, "image file")
    if not data:
        raise DatasetError(f"{path}: image file is empty (0 bytes)")
    if data.startswith(_PNG_SIGNATURE):
        _check_png_chunks(path, data)
    elif path.suffix.lower() == ".png":
        raise DatasetError(f"{path}: corrupt PNG (the file does not start with the PNG signature)")
    elif data.startswith(_JPEG_START):
        if _JPEG_END not in data[-_JPEG_TAIL_SLACK:]:
            raise DatasetError(f"{path}: corrupt JPEG (truncated: no end-of-image marker)")
    elif path.suffix.lower() in (".jpg", ".jpeg"):
        raise DatasetError(f"{path}: corrupt JPEG (the file does not start with a JPEG marker)")


def _chunk_name(kind: bytes) -> str:
    """A PNG chunk type for a message: its 4 letters, or their repr when damaged (no raw newlines)."""
    return kind.decode("ascii") if kind.isalpha() else repr(kind)


def _check_png_chunks(path: Path, data: bytes) -> None:
    pos = len(_PNG_SIGNATURE)
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        end = pos + 12 + length
        if end > len(data):
            raise DatasetError(f"{path}: corrupt PNG (truncated inside the {_chunk_name(kind)} chunk)")
        (crc,) = struct.unpack(">I", data[end - 4 : end])
        if zlib.crc32(data[pos + 4 : end - 4]) != crc:
            raise DatasetError(
                f"{path}: corrupt PNG (checksum mismatch in the {_chunk_name(kind)} chunk)"
            )
        if kind == b"IEND":
            return
        pos = end
    raise DatasetError(f"{path}: corrupt PNG (truncated: no IEND chunk)")


def read_checked_rgb(path: Path) -> np.ndarray:
    """H×W×3 uint8 RGB of ``path`` after :func:`check_image_file`."""
    check_image_file(path)
    return read_rgb(path)


def read_checked_depth(path: Path, depth_scale: float) -> np.ndarray:
    """H×W float32 metres (0 = invalid) of ``path`` after :func:`check_image_file`."""
    check_image_file(path)
    return read_depth(path, depth_scale)


def read_checked_labels(path: Path) -> np.ndarray:
    """H×W uint8 label image (semantic class ids) of ``path`` after :func:`check_image_file`."""
    check_image_file(path)
    labels = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if labels is None or labels.size == 0:
        raise DatasetError(f"{path}: cannot decode the label image (corrupt or not an image)")
    if labels.ndim != 2 or labels.dtype != np.uint8:
        raise DatasetError(
            f"{path}: label image must be single-channel 8-bit, it is {labels.dtype} "
            f"with shape {labels.shape}"
        )
    return labels
