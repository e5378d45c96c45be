"""``structure.json``: the Manhattan calibration and the room's structure planes of one run.

Written by the structure-completion stage (``mgslam.structure``), read by the mesh stage and by
``mgslam.eval``. It lives in ``io`` so that siblings of layer L5 and the evaluation share it without
importing each other.

Frames: ``R_world_from_manhattan`` (3×3, a rotation) maps Manhattan-frame directions into the run's
world frame; its columns are the three Manhattan axes expressed in world coordinates. ``up_axis``
is the index (0, 1 or 2) of the Manhattan axis that points *up* (away from the floor, towards the
ceiling); ``+R[:, up_axis]`` is the up direction in world. Heights and the boundary are in metres
in the Manhattan frame (``x_in_manhattan = R_world_from_manhattan.T @ x_in_world``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mgslam.errors import DatasetError
from mgslam.utils.atomic import atomic_write_text

STRUCTURE_FILE_VERSION = 1
PLANE_KINDS = ("floor", "ceiling", "wall")


@dataclass(frozen=True)
class StructurePlane:
    """One axis-aligned plane of the room, in the Manhattan frame: ``x_in_manhattan[axis] = offset_m``.

    ``kind`` is ``floor``, ``ceiling`` or ``wall``; ``support`` counts the Gaussians (or points) that
    voted for it; ``source`` says how it was found (``semantic`` labels or ``geometry``).
    """

    kind: str
    axis: int
    offset_m: float
    support: int = 0
    source: str = "geometry"

    def normal_in_world(self, R_world_from_manhattan: np.ndarray) -> np.ndarray:
        """The plane's unit normal in world coordinates (3,), pointing along +axis."""
        return np.asarray(R_world_from_manhattan, dtype=np.float64)[:, self.axis].copy()


@dataclass(frozen=True)
class StructureCalibration:
    """The content of ``structure.json``; see the module docstring for frames and units."""

    R_world_from_manhattan: np.ndarray
    up_axis: int
    planes: tuple[StructurePlane, ...] = ()
    boundary_min_m: np.ndarray | None = None
    boundary_max_m: np.ndarray | None = None
    counts: dict[str, int] = field(default_factory=dict)
    axes_source: str = "lines"
    extra: dict = field(default_factory=dict)

    @property
    def up_in_world(self) -> np.ndarray:
        """Unit up direction in world coordinates (3,)."""
        return np.asarray(self.R_world_from_manhattan, dtype=np.float64)[:, self.up_axis].copy()

    def plane(self, kind: str) -> StructurePlane | None:
        """The first plane of ``kind`` (``floor`` / ``ceiling``), or None."""
        return next((p for p in self.planes if p.kind == kind), None)

    def to_dict(self) -> dict:
        return {
            "version": STRUCTURE_FILE_VERSION,
            "R_world_from_manhattan": np.asarray(self.R_world_from_manhattan, dtype=float).tolist(),
            "up_axis": int(self.up_axis),
            "planes": [
                {"kind": p.kind, "axis": p.axis, "offset_m": p.offset_m, "support": p.support,
                 "source": p.source}
                for p in self.planes
            ],
            "boundary_min_m": _optional_list(self.boundary_min_m),
            "boundary_max_m": _optional_list(self.boundary_max_m),
            "counts": {k: int(v) for k, v in self.counts.items()},
            "axes_source": self.axes_source,
            "extra": self.extra,
        }


def write_structure(path: str | Path, calibration: StructureCalibration) -> None:
    """Writes ``calibration`` to ``path`` (JSON) atomically."""
    text = json.dumps(calibration.to_dict(), indent=2, sort_keys=True, default=_jsonable)
    atomic_write_text(path, text + "\n")


def read_structure(path: str | Path) -> StructureCalibration:
    """Reads and checks ``structure.json``; raises DatasetError naming the file and the problem."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: no structure file; run 'mgslam complete RUN_DIR' first")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected a JSON object")
    if data.get("version") != STRUCTURE_FILE_VERSION:
        raise DatasetError(
            f"{path}: structure file version {data.get('version')!r}, this mgslam reads version "
            f"{STRUCTURE_FILE_VERSION}; run 'mgslam complete RUN_DIR' again"
        )
    try:
        R = np.asarray(data["R_world_from_manhattan"], dtype=np.float64)
        up_axis = data["up_axis"]
        planes = tuple(_read_plane(p) for p in data.get("planes", []))
        bmin, bmax = (_optional_vector(data.get(k)) for k in ("boundary_min_m", "boundary_max_m"))
        counts = {str(k): int(v) for k, v in dict(data.get("counts", {})).items()}
    except (KeyError, TypeError, ValueError) as exc:
        raise DatasetError(f"{path}: malformed structure file ({exc!r})") from None
    if R.shape != (3, 3) or not np.all(np.isfinite(R)) or not np.allclose(R.T @ R, np.eye(3), atol=1e-5):
        raise DatasetError(f"{path}: R_world_from_manhattan must be a 3x3 rotation matrix")
    if not isinstance(up_axis, int) or up_axis not in (0, 1, 2):
        raise DatasetError(f"{path}: up_axis must be 0, 1 or 2, got {up_axis!r}")
    return StructureCalibration(
        R_world_from_manhattan=R, up_axis=up_axis, planes=planes, boundary_min_m=bmin, boundary_max_m=bmax,
        counts=counts, axes_source=str(data.get("axes_source", "lines")), extra=dict(data.get("extra", {})),
    )


def _read_plane(item: dict) -> StructurePlane:
    kind, axis, offset = item["kind"], item["axis"], float(item["offset_m"])
    if kind not in PLANE_KINDS or axis not in (0, 1, 2) or not math.isfinite(offset):
        raise ValueError(f"bad plane {item!r}")
    return StructurePlane(kind=kind, axis=int(axis), offset_m=offset, support=int(item.get("support", 0)),
                          source=str(item.get("source", "geometry")))


def _optional_vector(value) -> np.ndarray | None:
    if value is None:
        return None
    vector = np.asarray(value, dtype=np.float64)
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise ValueError(f"boundary must be 3 finite numbers, got {value!r}")
    return vector


def _optional_list(vector: np.ndarray | None) -> list[float] | None:
    return None if vector is None else np.asarray(vector, dtype=float).tolist()


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value)}")
