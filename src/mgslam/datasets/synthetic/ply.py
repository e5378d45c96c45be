"""Binary PLY of a labelled triangle mesh: vertices x y z, faces with a semantic ``label`` and a colour.

Layout (little endian)::

    element vertex V: float x, float y, float z
    element face T:   list uchar int vertex_indices, uchar label, uchar red, uchar green, uchar blue

Standard readers (open3d, MeshLab) read the geometry and colours; ``label`` is a class id of
:data:`mgslam.types.SEMANTIC_CLASSES`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mgslam.errors import DatasetError
from mgslam.io.ply_mesh import split_binary_ply, split_vertices_and_triangles
from mgslam.types import SEMANTIC_CLASSES
from mgslam.utils.atomic import atomic_write_bytes

_VERTEX = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
_FACE = np.dtype(
    [("n", "u1"), ("v", "<i4", (3,)), ("label", "u1"), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
)
_FACE_PROPERTIES = [
    "property list uchar int vertex_indices",
    "property uchar label",
    "property uchar red",
    "property uchar green",
    "property uchar blue",
]


def write_labelled_mesh_ply(
    path: str | Path,
    vertices: np.ndarray,
    triangles: np.ndarray,
    labels: np.ndarray,
    colours: np.ndarray,
    comment: str = "",
) -> None:
    """Writes V×3 vertices, T×3 triangles, T uint8 labels and T×3 uint8 face colours atomically."""
    vertex = np.empty(len(vertices), _VERTEX)
    vertex["x"], vertex["y"], vertex["z"] = np.asarray(vertices, np.float32).T
    face = np.empty(len(triangles), _FACE)
    face["n"] = 3
    face["v"] = triangles
    face["label"] = labels
    face["red"], face["green"], face["blue"] = np.asarray(colours, np.uint8).T
    names = " ".join(f"{k}={v}" for k, v in SEMANTIC_CLASSES.items())
    header = [
        "ply",
        "format binary_little_endian 1.0",
        *(f"comment {line}" for line in comment.splitlines()),
        f"comment face label: {names}",
        f"element vertex {len(vertex)}",
        "property float x",
        "property float y",
        "property float z",
        f"element face {len(face)}",
        *_FACE_PROPERTIES,
        "end_header",
    ]
    atomic_write_bytes(path, ("\n".join(header) + "\n").encode("ascii") + vertex.tobytes() + face.tobytes())


def read_labelled_mesh_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Reads a file written by :func:`write_labelled_mesh_ply`.

    Returns:
        ``(vertices V×3 float32, triangles T×3 int32, labels T uint8, colours T×3 uint8)``.

    Raises:
        DatasetError: naming the file when it is missing, truncated or has another layout.
    """
    lines, counts, body = split_binary_ply(path)
    face_props = [line for line in lines if line.startswith("property")][3:]
    if (
        "format binary_little_endian 1.0" not in lines
        or face_props != _FACE_PROPERTIES
        or set(counts) != {"vertex", "face"}
    ):
        raise DatasetError(
            f"{path}: not a labelled mesh PLY (binary little endian, face label + colour) as mgslam writes"
        )
    vertex, face = split_vertices_and_triangles(path, body, counts, _VERTEX, _FACE)
    vertices = np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1)
    colours = np.stack([face["red"], face["green"], face["blue"]], axis=1)
    return vertices, face["v"].astype(np.int32), face["label"].copy(), colours
