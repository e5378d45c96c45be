"""``mesh.ply``: a triangle mesh with per-vertex normals and colours, as MeshLab and Open3D read it.

Layout (binary little endian)::

    element vertex V: float x, float y, float z, float nx, float ny, float nz,
                      uchar red, uchar green, uchar blue
    element face T:   list uchar int vertex_indices

Positions are in the run's world frame, metres; normals are unit vectors; colours 0..255 RGB.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mgslam.errors import DatasetError
from mgslam.io.input_file import read_input_bytes
from mgslam.io.ply_gaussians import parse_ply_count
from mgslam.utils.atomic import atomic_write_bytes

_VERTEX = np.dtype(
    [
        ("x", "<f4"),
        ("y", "<f4"),
        ("z", "<f4"),
        ("nx", "<f4"),
        ("ny", "<f4"),
        ("nz", "<f4"),
        ("red", "u1"),
        ("green", "u1"),
        ("blue", "u1"),
    ]
)
_FACE = np.dtype([("n", "u1"), ("v", "<i4", (3,))])
_VERTEX_PROPERTIES = [
    "property float x",
    "property float y",
    "property float z",
    "property float nx",
    "property float ny",
    "property float nz",
    "property uchar red",
    "property uchar green",
    "property uchar blue",
]
_FACE_PROPERTIES = ["property list uchar int vertex_indices"]


@dataclass
class TriangleMeshArrays:
    """A triangle mesh as plain arrays.

    Attributes:
        vertices: V×3 float32 positions (world, metres).
        triangles: T×3 int32 vertex indices (counter-clockwise seen from the normal side).
        normals: V×3 float32 unit vertex normals.
        colors: V×3 uint8 RGB vertex colours.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray
    colors: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.vertices)
        for name, width in (("vertices", 3), ("normals", 3), ("colors", 3)):
            value = getattr(self, name)
            if value.ndim != 2 or value.shape != (n, width):
                raise ValueError(f"TriangleMeshArrays.{name} must be {n}×{width}, got {value.shape}")
        if self.triangles.ndim != 2 or self.triangles.shape[1] != 3:
            raise ValueError(f"TriangleMeshArrays.triangles must be T×3, got {self.triangles.shape}")
        if len(self.triangles) and (self.triangles.min() < 0 or self.triangles.max() >= n):
            raise ValueError("TriangleMeshArrays.triangles index vertices that do not exist")

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)


def write_mesh_ply(path: str | Path, mesh: TriangleMeshArrays, comment: str = "") -> None:
    """Writes ``mesh`` as a binary little-endian PLY with standard property names, atomically."""
    vertex = np.empty(mesh.n_vertices, _VERTEX)
    for i, axis in enumerate("xyz"):
        vertex[axis] = mesh.vertices[:, i]
        vertex["n" + axis] = mesh.normals[:, i]
    for i, channel in enumerate(("red", "green", "blue")):
        vertex[channel] = mesh.colors[:, i]
    face = np.empty(mesh.n_triangles, _FACE)
    face["n"] = 3
    face["v"] = mesh.triangles
    header = [
        "ply",
        "format binary_little_endian 1.0",
        *(f"comment {line}" for line in comment.splitlines()),
        f"element vertex {mesh.n_vertices}",
        *_VERTEX_PROPERTIES,
        f"element face {mesh.n_triangles}",
        *_FACE_PROPERTIES,
        "end_header",
    ]
    atomic_write_bytes(path, ("\n".join(header) + "\n").encode("ascii") + vertex.tobytes() + face.tobytes())


def split_binary_ply(path: str | Path) -> tuple[list[str], dict[str, int], bytes]:
    """``(header lines without comments, element counts, data bytes)`` of a PLY file.

    Raises:
        DatasetError: the file is missing or has no ``ply`` magic / ``end_header``.
    """
    path = Path(path)
    data = read_input_bytes(path, "mesh file")
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise DatasetError(f"{path}: not a PLY file (no 'ply' magic or 'end_header')")
    lines = [ln for ln in data[:end].decode("ascii", "replace").splitlines() if not ln.startswith("comment")]
    counts = {}
    for line in lines:
        parts = line.split()
        if parts[:1] == ["element"] and len(parts) == 3:
            counts[parts[1]] = parse_ply_count(path, line, parts[2])
    return lines, counts, data[end + len(b"end_header\n") :]


def split_vertices_and_triangles(
    path: str | Path, body: bytes, counts: dict[str, int], vertex_dtype: np.dtype, face_dtype: np.dtype
) -> tuple[np.ndarray, np.ndarray]:
    """The vertex and face records of a binary PLY body (:func:`split_binary_ply`); faces are checked
    to be triangles (``n`` = 3) whose indices ``v`` name existing vertices.

    Raises:
        DatasetError: the body is truncated or padded, or a face is not such a triangle.
    """
    n_v, n_f = counts["vertex"], counts["face"]
    if len(body) != n_v * vertex_dtype.itemsize + n_f * face_dtype.itemsize:
        raise DatasetError(
            f"{path}: truncated or padded ({len(body)} data bytes for {n_v} vertices, {n_f} faces)"
        )
    vertex = np.frombuffer(body, vertex_dtype, n_v)
    face = np.frombuffer(body, face_dtype, n_f, offset=n_v * vertex_dtype.itemsize)
    if np.any(face["n"] != 3) or (n_f and (face["v"].min() < 0 or face["v"].max() >= n_v)):
        raise DatasetError(f"{path}: faces must be triangles indexing existing vertices")
    return vertex, face


def read_mesh_ply(path: str | Path) -> TriangleMeshArrays:
    """Reads a file written by :func:`write_mesh_ply`.

    Raises:
        DatasetError: naming the file when it is missing, truncated or has another layout.
    """
    lines, counts, body = split_binary_ply(path)
    props = [line for line in lines if line.startswith("property")]
    if (
        "format binary_little_endian 1.0" not in lines
        or props != _VERTEX_PROPERTIES + _FACE_PROPERTIES
        or set(counts) != {"vertex", "face"}
    ):
        raise DatasetError(f"{path}: not a mesh PLY as mgslam writes it (binary, normals and colours)")
    vertex, face = split_vertices_and_triangles(path, body, counts, _VERTEX, _FACE)
    return TriangleMeshArrays(
        vertices=np.stack([vertex[a] for a in "xyz"], axis=1),
        triangles=face["v"].astype(np.int32),
        normals=np.stack([vertex["n" + a] for a in "xyz"], axis=1),
        colors=np.stack([vertex[c] for c in ("red", "green", "blue")], axis=1),
    )
