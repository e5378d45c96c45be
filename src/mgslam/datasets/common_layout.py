"""The common layout of ``../shared/data`` and of ``mgslam synth``: TUM lists plus a calibration file.

```
<name>/
  rgb/…  depth/….png  rgb.txt  depth.txt  [associations.txt]  [groundtruth.txt]
  intrinsics.json (fx fy cx cy width height depth_scale distortion)  or  camera.yaml
  [semantic/NNNNNN.png + semantic.txt]   uint8 SEMANTIC_CLASSES ids, same stems as rgb
  [scene/mesh.ply]  [scene/manhattan.json]  [heldout/ (this layout again)]
```
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mgslam.datasets.calibration import read_calibration_file
from mgslam.datasets.file_sequence import (
    FileSequence,
    FrameFiles,
    require_files,
    require_folder,
    resolve_depth_scale,
)
from mgslam.datasets.lists import read_timestamped_list
from mgslam.datasets.tum import tum_frame_files, tum_ground_truth
from mgslam.errors import DatasetError
from mgslam.io.association import associate_timestamps
from mgslam.io.input_file import read_text_file
from mgslam.types import Camera

CALIBRATION_FILES = ("intrinsics.json", "camera.yaml")


def calibration_file(path: Path) -> Path | None:
    """The first of :data:`CALIBRATION_FILES` present in ``path``, or ``None``."""
    for name in CALIBRATION_FILES:
        if (path / name).is_file():
            return path / name
    return None


class CommonLayoutSequence(FileSequence):
    """A common-layout sequence, with access to the synthetic extras when they exist."""

    def __init__(self, path: Path, *, overrides: dict, **kwargs) -> None:
        super().__init__(path, **kwargs)
        self._overrides = overrides

    @property
    def heldout_path(self) -> Path | None:
        """The ``heldout/`` folder of held-out views, or ``None``."""
        heldout = self.path / "heldout"
        return heldout if heldout.is_dir() else None

    def heldout(self) -> CommonLayoutSequence | None:
        """The held-out views as a sequence (same overrides), or ``None`` when there are none."""
        return None if self.heldout_path is None else open_common(self.heldout_path, **self._overrides)

    @property
    def scene_mesh_path(self) -> Path | None:
        """``scene/mesh.ply`` (the full scene mesh with per-face labels), or ``None``."""
        mesh = self.path / "scene" / "mesh.ply"
        return mesh if mesh.is_file() else None

    def world_from_manhattan(self) -> np.ndarray | None:
        """3×3 ground-truth Manhattan rotation from ``scene/manhattan.json``, or ``None``."""
        source = self.path / "scene" / "manhattan.json"
        if not source.is_file():
            return None
        try:
            text = read_text_file(source, "Manhattan frame file", strict_utf8=True)
            rotation = np.asarray(json.loads(text)["world_from_manhattan"], float)
        except (json.JSONDecodeError, KeyError, TypeError, ValueError, RecursionError) as exc:
            raise DatasetError(f'{source}: expected {{"world_from_manhattan": 3x3 rows}} ({exc})') from exc
        if rotation.shape != (3, 3) or not np.all(np.isfinite(rotation)):
            raise DatasetError(f"{source}: world_from_manhattan must be 3x3 finite numbers")
        if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-5) or np.linalg.det(rotation) < 0:
            raise DatasetError(f"{source}: world_from_manhattan is not a rotation matrix")
        return rotation


def _with_semantics(path: Path, files: list[FrameFiles]) -> list[FrameFiles]:
    folder = path / "semantic"
    listing = path / "semantic.txt"
    if listing.is_file():
        records = read_timestamped_list(listing)
        frame_index, label_index = associate_timestamps(
            np.array([f.timestamp_s for f in files]), np.array([r[0] for r in records])
        )
        if len(frame_index) < len(files):
            raise DatasetError(
                f"{listing}: {len(files) - len(frame_index)} of {len(files)} frames have no label image"
            )
        labels = [path / records[j][1][0] for j in label_index]
        require_files(labels, listing)
    elif folder.is_dir():
        labels = [folder / f"{f.rgb.stem}.png" for f in files]
        require_files(labels, folder)
    else:
        return files
    return [FrameFiles(f.timestamp_s, f.rgb, f.depth, label) for f, label in zip(files, labels, strict=True)]


def open_common(
    path: str | Path,
    *,
    depth_scale: float | None = None,
    camera: Camera | None = None,
    undistort: bool = True,
    strict: bool = False,
) -> CommonLayoutSequence:
    """Opens a common-layout folder (see the module docstring).

    Args:
        depth_scale: depth units per metre, overriding the calibration file's ``depth_scale``.
        camera: intrinsics (and distortion) overriding the calibration file.
        undistort: undistort frames when the camera has distortion coefficients.
        strict: refuse frames listed out of timestamp order or with repeated timestamps instead
            of sorting them (see :class:`FileSequence`).
    """
    path = require_folder(path, "sequence")
    source = calibration_file(path)
    if source is None:
        raise DatasetError(f"{path}: no calibration file ({' or '.join(CALIBRATION_FILES)})")
    file_camera, file_depth_scale = read_calibration_file(source)
    if depth_scale is None and file_depth_scale is None:
        raise DatasetError(f"{source}: no depth_scale (depth units per metre); add it or override it")
    files, listing = tum_frame_files(path)
    files = _with_semantics(path, files)
    gt, frame_poses = tum_ground_truth(path, np.array([f.timestamp_s for f in files]))
    return CommonLayoutSequence(
        path,
        overrides={"depth_scale": depth_scale, "camera": camera, "undistort": undistort, "strict": strict},
        format_name="common",
        files=files,
        camera=camera or file_camera,
        camera_source="the camera override" if camera else str(source),
        depth_scale=resolve_depth_scale(depth_scale, file_depth_scale or 0.0),
        timestamp_source=listing,
        frame_poses=frame_poses,
        ground_truth=gt,
        undistort=undistort,
        strict=strict,
    )
