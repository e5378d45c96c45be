"""The standard 3D Gaussian Splatting PLY file, plus mgslam's semantic channels (numpy only).

Layout (binary little endian, one ``vertex`` element, float32 unless noted): ``x y z`` (world,
metres), ``nx ny nz`` (zeros), ``f_dc_0..2`` (SH degree-0 colour coefficients,
``rgb = 0.5 + C0 * f_dc``), ``opacity`` (logit), ``scale_0..2`` (log of the standard deviations,
metres), ``rot_0..3`` (quaternion **wxyz**, unnormalised), then the extras mgslam adds:
``semantic_0..F-1`` (float32), ``anchor_kf`` (int32, the keyframe each Gaussian is anchored to) and,
in ``map_completed.ply``, ``added`` (uchar, 1 for a Gaussian added by structure completion).
3DGS viewers read properties by name and ignore the extras; ``write_gaussian_ply(..., extras=False)``
writes the bare 3DGS set for viewers that expect exactly it.

Reading accepts any PLY with these names (binary little/big endian or ASCII, extra properties such
as ``f_rest_*`` ignored), so maps from other 3DGS tools load too.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mgslam.errors import DatasetError
from mgslam.io.input_file import read_input_bytes
from mgslam.utils.atomic import atomic_write

#: The SH degree-0 basis constant 1 / (2 sqrt(pi)).
SH_C0 = 0.28209479177387814

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_REQUIRED = ("x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1", "scale_2",
             "rot_0", "rot_1", "rot_2", "rot_3")
_FORMATS = {"binary_little_endian": "<", "binary_big_endian": ">", "ascii": None}


def rgb_to_sh_dc(rgb: np.ndarray) -> np.ndarray:
    """SH degree-0 coefficients of RGB colours in [0, 1]: ``(rgb - 0.5) / C0``."""
    return (np.asarray(rgb, dtype=np.float32) - np.float32(0.5)) / np.float32(SH_C0)


def sh_dc_to_rgb(sh_dc: np.ndarray) -> np.ndarray:
    """RGB colours of SH degree-0 coefficients: ``0.5 + C0 * f_dc`` (not clamped)."""
    return np.float32(0.5) + np.float32(SH_C0) * np.asarray(sh_dc, dtype=np.float32)


@dataclass
class GaussianArrays:
    """A Gaussian map as plain arrays (N Gaussians), exactly what a PLY file stores.

    Attributes:
        means: N×3 float32 world positions, metres.
        log_scales: N×3 float32 log standard deviations.
        quats_xyzw: N×4 float32 rotations, xyzw, not necessarily normalised.
        opacity_logits: N float32, opacity = sigmoid(logit).
        sh_dc: N×3 float32 SH degree-0 colour coefficients.
        semantics: N×F float32 semantic features, or ``None``.
        anchor_kf: N int32 anchor keyframe ids, or ``None``.
        added: N bool, True for Gaussians added by structure completion, or ``None``.
    """

    means: np.ndarray
    log_scales: np.ndarray
    quats_xyzw: np.ndarray
    opacity_logits: np.ndarray
    sh_dc: np.ndarray
    semantics: np.ndarray | None = None
    anchor_kf: np.ndarray | None = None
    added: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.means)
        expected = {"means": 3, "log_scales": 3, "quats_xyzw": 4, "sh_dc": 3}
        for name, width in expected.items():
            value = getattr(self, name)
            if value.shape != (n, width):
                raise ValueError(f"GaussianArrays.{name} must be {n}×{width}, got {value.shape}")
        if self.opacity_logits.shape != (n,):
            raise ValueError(f"GaussianArrays.opacity_logits must have shape ({n},), "
                             f"got {self.opacity_logits.shape}")
        if self.semantics is not None and (self.semantics.ndim != 2 or len(self.semantics) != n):
            raise ValueError(f"GaussianArrays.semantics must be {n}×F, got {self.semantics.shape}")
        if self.anchor_kf is not None and self.anchor_kf.shape != (n,):
            raise ValueError(f"GaussianArrays.anchor_kf must have shape ({n},), got {self.anchor_kf.shape}")
        if self.added is not None and self.added.shape != (n,):
            raise ValueError(f"GaussianArrays.added must have shape ({n},), got {self.added.shape}")

    def __len__(self) -> int:
        return len(self.means)


def _columns(arrays: GaussianArrays, extras: bool) -> list[tuple[str, str, np.ndarray]]:
    n = len(arrays)
    cols: list[tuple[str, str, np.ndarray]] = []
    for i, axis in enumerate("xyz"):
        cols.append((axis, "float", arrays.means[:, i]))
    for axis in ("nx", "ny", "nz"):
        cols.append((axis, "float", np.zeros(n, np.float32)))
    cols += [(f"f_dc_{i}", "float", arrays.sh_dc[:, i]) for i in range(3)]
    cols.append(("opacity", "float", arrays.opacity_logits))
    cols += [(f"scale_{i}", "float", arrays.log_scales[:, i]) for i in range(3)]
    wxyz = arrays.quats_xyzw[:, [3, 0, 1, 2]]
    cols += [(f"rot_{i}", "float", wxyz[:, i]) for i in range(4)]
    if extras and arrays.semantics is not None:
        cols += [(f"semantic_{i}", "float", arrays.semantics[:, i]) for i in range(arrays.semantics.shape[1])]
    if extras and arrays.anchor_kf is not None:
        cols.append(("anchor_kf", "int", arrays.anchor_kf))
    if extras and arrays.added is not None:
        cols.append(("added", "uchar", arrays.added.astype(np.uint8)))
    return cols


def write_gaussian_ply(path: str | Path, arrays: GaussianArrays, *, extras: bool = True) -> None:
    """Writes ``arrays`` as a binary little-endian 3DGS PLY, atomically.

    Args:
        path: target file (its folder is created).
        arrays: the map.
        extras: also write ``semantic_*`` and ``anchor_kf`` (needed for an exact round trip).
    """
    cols = _columns(arrays, extras)
    dtype = np.dtype([(name, "<" + _PLY_TYPES[kind]) for name, kind, _ in cols])
    table = np.empty(len(arrays), dtype=dtype)
    for name, _, values in cols:
        table[name] = values
    header = ["ply", "format binary_little_endian 1.0", "comment mgslam Gaussian map (3DGS layout)",
              f"element vertex {len(arrays)}"]
    header += [f"property {kind} {name}" for name, kind, _ in cols]
    header.append("end_header")
    with atomic_write(path, "wb") as handle:
        handle.write(("\n".join(header) + "\n").encode("ascii"))
        handle.write(table.tobytes())


_END_HEADER = re.compile(rb"(?:^|\n)end_header[ \t]*\r?(?:\n|$)")


def parse_ply_count(path: Path, line: str, text: str) -> int:
    """The count of a PLY ``element NAME COUNT`` line; a :class:`DatasetError` unless it is >= 0."""
    if not re.fullmatch(r"[0-9]+", text):
        raise DatasetError(f"{path}: element count must be a whole number >= 0 in '{line.strip()[:60]}'")
    return int(text)


def _parse_header(path: Path, raw: bytes) -> tuple[str, int, list[tuple[str, str]], int]:
    """``(format, n_vertices, [(name, numpy type)] of the vertex element, data offset)``."""
    end = _END_HEADER.search(raw)
    if not (raw.startswith(b"ply\n") or raw.startswith(b"ply\r\n")) or end is None:
        raise DatasetError(f"{path}: not a PLY file (missing 'ply' magic or 'end_header')")
    fmt, n_vertices, props, element, before_vertex = None, None, [], None, True
    for line in raw[: end.start()].decode("ascii", errors="replace").splitlines():
        words = line.split()
        if not words or words[0] in ("comment", "obj_info", "ply"):
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3:
                raise DatasetError(f"{path}: malformed PLY element line '{line.strip()[:60]}'")
            count = parse_ply_count(path, line, words[2])
            element = "vertex" if words[1] == "vertex" and n_vertices is None else f"other {words[1]}"
            if element == "vertex":
                n_vertices = count
            elif n_vertices is None:
                before_vertex = False
        elif words[0] == "property" and element == "vertex":
            if len(words) != 3 or words[1] not in _PLY_TYPES:
                raise DatasetError(f"{path}: unsupported vertex property '{line.strip()[:60]}'")
            if any(words[2] == name for name, _ in props):
                raise DatasetError(f"{path}: vertex property {words[2][:40]!r} is declared twice")
            props.append((words[2], _PLY_TYPES[words[1]]))
    if fmt not in _FORMATS:
        raise DatasetError(f"{path}: unsupported PLY format {fmt!r}")
    if n_vertices is None or not before_vertex:
        raise DatasetError(f"{path}: the PLY file must start with a 'vertex' element")
    return fmt, n_vertices, props, end.end()


def read_gaussian_ply(path: str | Path) -> GaussianArrays:
    """Reads a 3DGS PLY (written by mgslam or another 3DGS tool) into :class:`GaussianArrays`.

    Raises:
        DatasetError: the file is missing, is not a PLY, is truncated, or lacks a 3DGS property.
    """
    path = Path(path)
    raw = read_input_bytes(path, "Gaussian PLY file")
    fmt, n, props, offset = _parse_header(path, raw)
    missing = [name for name in _REQUIRED if name not in dict(props)]
    if missing:
        raise DatasetError(f"{path}: not a 3DGS PLY, missing propert{'y' if len(missing) == 1 else 'ies'} "
                           f"{', '.join(missing)}")
    endian = _FORMATS[fmt]
    if endian is None:
        lines = raw[offset:].decode("ascii", errors="replace").split("\n")[:n]
        try:
            rows = [[float(v) for v in ln.split()[: len(props)]] for ln in lines]
            values = np.array(rows, dtype=np.float64).reshape(len(rows), -1) if rows else np.empty((0, 0))
        except ValueError as exc:
            raise DatasetError(f"{path}: malformed ASCII vertex data ({exc})") from exc
        if n and values.shape != (n, len(props)):
            raise DatasetError(f"{path}: expected {n} vertices of {len(props)} values in the ASCII data")
        values = values if n else np.empty((0, len(props)))
        table = {name: values[:, i] for i, (name, _) in enumerate(props)}
    else:
        dtype = np.dtype([(name, endian + kind) for name, kind in props])
        if len(raw) - offset < n * dtype.itemsize:
            raise DatasetError(
                f"{path}: truncated PLY ({len(raw) - offset} data bytes, need {n * dtype.itemsize})"
            )
        data = np.frombuffer(raw, dtype=dtype, count=n, offset=offset)
        table = {name: data[name] for name, _ in props}

    def stack(names: list[str]) -> np.ndarray:
        columns = [np.asarray(table[name], dtype=np.float32) for name in names]
        return np.stack(columns, axis=1).reshape(n, len(names))

    wxyz = stack([f"rot_{i}" for i in range(4)])
    n_semantic = 0
    while f"semantic_{n_semantic}" in table:
        n_semantic += 1
    return GaussianArrays(
        means=stack(["x", "y", "z"]),
        log_scales=stack([f"scale_{i}" for i in range(3)]),
        quats_xyzw=np.ascontiguousarray(wxyz[:, [1, 2, 3, 0]]),
        opacity_logits=stack(["opacity"])[:, 0].copy(),
        sh_dc=stack([f"f_dc_{i}" for i in range(3)]),
        semantics=stack([f"semantic_{i}" for i in range(n_semantic)]) if n_semantic else None,
        anchor_kf=_anchor_ids(path, table["anchor_kf"]) if "anchor_kf" in table else None,
        added=np.asarray(table["added"]) > 0 if "added" in table else None,
    )


def _anchor_ids(path: Path, values: np.ndarray) -> np.ndarray:
    """``anchor_kf`` as int32; a :class:`DatasetError` when an (ASCII) value is not a keyframe id."""
    values = np.asarray(values)
    if values.dtype.kind == "f" and not np.all(np.isfinite(values) & (values == np.round(values))):
        raise DatasetError(f"{path}: anchor_kf holds values that are not whole keyframe ids")
    info = np.iinfo(np.int32)
    if len(values) and (values.min() < info.min or values.max() > info.max):
        raise DatasetError(f"{path}: anchor_kf holds values outside the int32 range")
    return values.astype(np.int32)
