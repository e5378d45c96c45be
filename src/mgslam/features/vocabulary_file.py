"""The vocabulary file format (``.bin``): versioned plain arrays, never a pickle.

Layout, little-endian:

- header (48 bytes): magic ``b"MGSLAMVOC\\0"`` (10 bytes), format version uint16, then uint32
  descriptor bytes (32), branching, depth, node count M, word count W, training images N,
  weighting (0 = tf-idf), scoring (0 = L1), and 4 reserved bytes (0);
- M×32 uint8 node descriptors, M int32 first child, M int32 child count, M int32 node word,
  W float32 word idf;
- uint32 CRC-32 of every byte before it.

Reading checks the magic, the version, the sizes, the checksum and the tree's structure, and
refuses anything else with one sentence naming the file.
"""

from __future__ import annotations

import struct
import zlib
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from mgslam.errors import MgslamError
from mgslam.features.vocabulary import Vocabulary
from mgslam.utils.atomic import atomic_write_bytes

MAGIC = b"MGSLAMVOC\0"
VERSION = 1
_HEADER = struct.Struct("<10sH8I4x")
#: File name of the vocabulary shipped in the package (``mgslam/features/data``).
DEFAULT_VOCABULARY_FILE = "orb_vocabulary.bin"


class VocabularyFileError(MgslamError):
    """A vocabulary file is missing, corrupt, of another format or of an unknown version."""


def vocabulary_bytes(vocabulary: Vocabulary) -> bytes:
    """The file content of ``vocabulary``."""
    v = vocabulary
    header = _HEADER.pack(
        MAGIC, VERSION, 32, v.branching, v.depth, v.n_nodes, v.n_words, v.n_training_images, 0, 0
    )
    body = b"".join(
        np.ascontiguousarray(a, dtype).tobytes()
        for a, dtype in (
            (v.node_desc, "<u1"),
            (v.first_child, "<i4"),
            (v.n_children, "<i4"),
            (v.node_word, "<i4"),
            (v.word_idf, "<f4"),
        )
    )
    data = header + body
    return data + struct.pack("<I", zlib.crc32(data))


def save_vocabulary(vocabulary: Vocabulary, path: str | Path) -> int:
    """Writes ``vocabulary`` to ``path`` atomically; returns the file size in bytes."""
    data = vocabulary_bytes(vocabulary)
    atomic_write_bytes(path, data)
    return len(data)


def load_vocabulary(path: str | Path) -> Vocabulary:
    """Reads a vocabulary file written by :func:`save_vocabulary`."""
    path = Path(path)
    if not path.is_file():
        raise VocabularyFileError(f"{path}: vocabulary file not found")
    return read_vocabulary_bytes(path.read_bytes(), str(path))


@cache
def default_vocabulary() -> Vocabulary:
    """The vocabulary shipped in the package: k=10, L=4, 10000 words, 517 KiB.

    Trained on 300 frames we may ship, rendered by our synthetic generator (``mgslam synth``,
    presets room, textureless, partial, loop and multiroom, seeds 100-103, 30 frames each at
    640x480, every second frame), with the tracker's ORB settings::

        for seed in 100 101 102 103; do for p in room textureless partial loop multiroom; do
          mgslam synth --preset $p --seed $seed --frames 30 --heldout 0 --out voc/${p}_$seed; done; done
        mgslam vocab train voc/* --every 2 --out src/mgslam/features/data/orb_vocabulary.bin
    """
    ref = resources.files("mgslam.features").joinpath("data", DEFAULT_VOCABULARY_FILE)
    return read_vocabulary_bytes(ref.read_bytes(), f"mgslam/features/data/{DEFAULT_VOCABULARY_FILE}")


def read_vocabulary_bytes(data: bytes, name: str) -> Vocabulary:
    """Parses and checks a vocabulary file's content; ``name`` names it in errors."""
    if len(data) < _HEADER.size + 4 or data[: len(MAGIC)] != MAGIC:
        raise VocabularyFileError(f"{name}: not an mgslam vocabulary file (bad magic or too short)")
    _magic, version, desc_bytes, k, depth, m, w, n_images, weighting, scoring = _HEADER.unpack_from(data)
    if version != VERSION:
        raise VocabularyFileError(
            f"{name}: vocabulary format version {version} is not supported (this mgslam reads {VERSION})"
        )
    if desc_bytes != 32 or weighting != 0 or scoring != 0:
        raise VocabularyFileError(
            f"{name}: unsupported vocabulary ({desc_bytes}-byte descriptors, weighting {weighting}, "
            f"scoring {scoring}); mgslam reads 32-byte ORB, tf-idf, L1"
        )
    expected = _HEADER.size + m * 32 + 3 * 4 * m + 4 * w + 4
    if len(data) != expected:
        raise VocabularyFileError(
            f"{name}: truncated or padded vocabulary file ({len(data)} bytes, expected {expected})"
        )
    (crc,) = struct.unpack_from("<I", data, len(data) - 4)
    if zlib.crc32(data[:-4]) != crc:
        raise VocabularyFileError(f"{name}: vocabulary file is corrupt (checksum mismatch)")
    offset = _HEADER.size

    def take(dtype: str, count: int, shape: tuple[int, ...]) -> np.ndarray:
        nonlocal offset
        arr = np.frombuffer(data, dtype, count, offset).reshape(shape)
        offset += arr.nbytes
        return arr.astype(dtype[1:], copy=True)

    vocabulary = Vocabulary(
        branching=k,
        depth=depth,
        node_desc=take("<u1", 32 * m, (m, 32)),
        first_child=take("<i4", m, (m,)),
        n_children=take("<i4", m, (m,)),
        node_word=take("<i4", m, (m,)),
        word_idf=take("<f4", w, (w,)),
        n_training_images=n_images,
    )
    problem = tree_problem(vocabulary)
    if problem:
        raise VocabularyFileError(f"{name}: inconsistent vocabulary tree ({problem})")
    return vocabulary


def tree_problem(v: Vocabulary) -> str:
    """What is wrong with the tree's structure, or ``""`` when it is a valid breadth-first tree."""
    m = v.n_nodes
    if m < 2 or v.n_words < 1 or v.branching < 2 or v.depth < 1:
        return f"{m} nodes, {v.n_words} words, k={v.branching}, L={v.depth}"
    fc, nc, nw = v.first_child.astype(np.int64), v.n_children.astype(np.int64), v.node_word.astype(np.int64)
    inner = fc >= 0
    if not inner[0]:
        return "the root is a leaf"
    idx = np.arange(m)
    if np.any(fc[inner] <= idx[inner]) or np.any(nc[inner] < 1) or np.any(nc > v.branching):
        return "a node's children do not follow it or exceed the branching factor"
    if np.any(fc[inner] + nc[inner] > m) or np.any(nc[~inner] != 0):
        return "a child range leaves the tree"
    parent_count = np.zeros(m, np.int64)
    for f, c in zip(fc[inner], nc[inner], strict=True):
        parent_count[f : f + c] += 1
    if parent_count[0] != 0 or np.any(parent_count[1:] != 1):
        return "a node has no parent or several"
    leaves = nw[~inner]
    if np.any(nw[inner] != -1) or not np.array_equal(np.sort(leaves), np.arange(v.n_words)):
        return "the leaves do not carry the words 0 .. W-1 once each"
    if not np.all(np.isfinite(v.word_idf)) or np.any(v.word_idf < 0):
        return "a word weight is negative or not finite"
    return ""
