"""The checkpoint file of a run: one ``.npz`` archive of plain arrays and a JSON header, never a pickle.

A run folder may come from someone else, so a checkpoint must not be able to run code when it is
read: the file is a NumPy ``.npz`` archive read with ``allow_pickle=False``. Its member
``__header__`` holds UTF-8 JSON::

    {"format": "mgslam-checkpoint", "version": 2, "meta": {...}, "tree": <skeleton>}

``meta`` is free JSON (the pipeline's message count, stage markers, config, run metrics) and
``tree`` the skeleton of a nested state (dicts with string keys, lists, tuples, numbers, strings,
booleans, None) whose array leaves are ``{"__array__": "a<n>", "kind": "ndarray" | "tensor"}``,
each stored as archive member ``a<n>``. Tensors (anything with ``detach()`` and ``numpy()``) are
written as their CPU arrays and come back through the ``tensor_from_array`` function the reader
passes, so this module needs no torch. Everything is one file written atomically (temporary file,
fsync, rename), so a kill at any moment leaves the previous checkpoint or the new one.

Checkpoints of earlier mgslam versions (``mapper.pt`` + ``state.json``, a pickle) are refused, not read.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mgslam.errors import MgslamError
from mgslam.utils.atomic import atomic_write

CHECKPOINT_FORMAT = "mgslam-checkpoint"
#: Version of the file layout; a file of another version is refused.
CHECKPOINT_VERSION = 2
#: Files of the checkpoint kind written before version 2 (a pickle and its state file).
LEGACY_CHECKPOINT_FILES = ("mapper.pt", "state.json")
_HEADER = "__header__"
_ARRAY_KEY = "__array__"


class CheckpointError(MgslamError):
    """A checkpoint file is missing, corrupt, of an older kind or of another version."""


@dataclass
class CheckpointData:
    """What a checkpoint file holds: JSON ``meta`` and a nested ``tree`` of arrays and scalars."""

    meta: dict
    tree: Any = None
    skeleton: Any = field(default=None, repr=False)
    arrays: dict[str, np.ndarray] = field(default_factory=dict, repr=False)


def _is_tensor(value: Any) -> bool:
    return hasattr(value, "detach") and hasattr(value, "numpy")


def _encode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    """The JSON skeleton of ``value``; its arrays are added to ``arrays``."""
    if isinstance(value, np.ndarray) or _is_tensor(value):
        kind = "tensor" if _is_tensor(value) else "ndarray"
        array = value.detach().cpu().numpy() if kind == "tensor" else value
        if array.dtype.hasobject:
            raise TypeError("checkpoint arrays must hold numbers, not Python objects")
        name = f"a{len(arrays)}"
        arrays[name] = np.asarray(array)
        return {_ARRAY_KEY: name, "kind": kind}
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise TypeError("checkpoint dict keys must be strings")
        if _ARRAY_KEY in value:
            raise TypeError(f"checkpoint dict key {_ARRAY_KEY!r} is reserved")
        return {k: _encode(v, arrays) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_encode(v, arrays) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise TypeError(f"checkpoint values must be arrays, numbers, strings or containers, got {type(value)}")


def _decode(skeleton: Any, arrays, tensor_from_array: Callable[[np.ndarray], Any], path: Path) -> Any:
    if isinstance(skeleton, dict):
        if _ARRAY_KEY in skeleton:
            name = skeleton[_ARRAY_KEY]
            if name not in arrays:
                raise CheckpointError(f"{path}: array {name!r} is missing; the checkpoint is corrupt")
            array = arrays[name]
            return tensor_from_array(array) if skeleton.get("kind") == "tensor" else array
        return {k: _decode(v, arrays, tensor_from_array, path) for k, v in skeleton.items()}
    if isinstance(skeleton, list):
        return [_decode(v, arrays, tensor_from_array, path) for v in skeleton]
    return skeleton


def write_checkpoint(path: str | Path, meta: dict, tree: Any = None) -> None:
    """Writes ``meta`` (JSON-ready) and ``tree`` (nested arrays, tensors, scalars) atomically."""
    arrays: dict[str, np.ndarray] = {}
    skeleton = _encode(tree, arrays)
    _write(path, meta, skeleton, arrays)


def _write(path: str | Path, meta: dict, skeleton: Any, arrays: dict[str, np.ndarray]) -> None:
    header = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "meta": meta, "tree": skeleton}
    header_bytes = np.frombuffer(json.dumps(header, allow_nan=True).encode("utf-8"), dtype=np.uint8)
    with atomic_write(path, "wb") as handle:
        np.savez(handle, **{_HEADER: header_bytes}, **arrays)


def refuse_legacy_checkpoint(folder: str | Path) -> None:
    """Raises CheckpointError when ``folder`` holds a checkpoint of the pre-version-2 kind."""
    for name in LEGACY_CHECKPOINT_FILES:
        legacy = Path(folder) / name
        if legacy.exists():
            raise CheckpointError(
                f"{legacy}: a checkpoint of an older mgslam (a pickle, not loaded for safety); "
                "start the run again with --overwrite"
            )


def _header(archive, path: Path) -> dict:
    if _HEADER not in archive.files:
        raise CheckpointError(f"{path}: not an mgslam checkpoint (no header)")
    try:
        header = json.loads(archive[_HEADER].tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{path}: the checkpoint header is corrupt ({exc})") from exc
    if not isinstance(header, dict) or header.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not an mgslam checkpoint")
    if header.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint version {header.get('version')!r}, this mgslam reads version "
            f"{CHECKPOINT_VERSION}; start the run again with --overwrite"
        )
    return header


def read_checkpoint(
    path: str | Path,
    *,
    tensor_from_array: Callable[[np.ndarray], Any] = lambda array: array,
    meta_only: bool = False,
) -> CheckpointData:
    """Reads a file of :func:`write_checkpoint` (no pickle is ever loaded).

    Args:
        path: the ``.npz`` file.
        tensor_from_array: turns a stored tensor's array back into a tensor (default: the array).
        meta_only: read the header alone (``tree`` is None, no array is read).

    Raises:
        CheckpointError: the file is missing, unreadable, corrupt or of another version.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            header = _header(archive, path)
            if meta_only:
                return CheckpointData(meta=header["meta"])
            arrays = {name: archive[name] for name in archive.files if name != _HEADER}
    except FileNotFoundError as exc:
        raise CheckpointError(f"{path}: checkpoint not found") from exc
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise CheckpointError(f"{path}: the checkpoint is unreadable or truncated ({exc})") from exc
    tree = _decode(header["tree"], arrays, tensor_from_array, path)
    return CheckpointData(meta=header["meta"], tree=tree, skeleton=header["tree"], arrays=arrays)


def rewrite_checkpoint_meta(path: str | Path, meta: dict) -> None:
    """Replaces the ``meta`` of an existing checkpoint, keeping its arrays (atomically)."""
    data = read_checkpoint(path)
    _write(path, meta, data.skeleton, data.arrays)
