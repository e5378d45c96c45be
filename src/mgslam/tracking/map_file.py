"""The tracking map of a run, saved for reuse: ``checkpoint/tracking_map.npz``.

What :class:`~mgslam.tracking.map.Map` holds that another run needs to localise in it and extend
it: every live keyframe (id, frame index, timestamp, ``cam_from_world`` 4×4, its point and line
features, which landmark each feature observes) and both landmark tables (geometry in the world
frame, metres; descriptors; statistics; the observations as ``(landmark, keyframe, feature)``
rows). The covisibility graph, the measurement rows and the bag-of-words vectors are recomputed on
load. The file is a checkpoint file (:mod:`mgslam.io.checkpoint_file`: arrays and a JSON header,
no pickle, written atomically, versioned); its meta names its kind, the layout version below and
the camera, so that a map is refused for frames of another camera.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from mgslam.config.tracking import TrackingConfig
from mgslam.errors import MgslamError
from mgslam.features import FrameFeatures, LineFeatures, PointFeatures
from mgslam.io.checkpoint_file import CheckpointError, read_checkpoint, write_checkpoint
from mgslam.io.run_dir import RunDirectory
from mgslam.tracking.landmarks import LandmarkTable
from mgslam.tracking.map import Keyframe, Map
from mgslam.tracking.observations import frame_observations
from mgslam.types import Camera

MAP_KIND = "mgslam-tracking-map"
#: Version of the tree below; a file of another version is refused.
MAP_VERSION = 1
_CAMERA_FIELDS = ("fx", "fy", "cx", "cy", "width", "height")
_TABLE_ARRAYS = (
    "geometry", "descriptors", "alive", "first_kf", "n_visible", "n_found", "max_distance_m", "normal",
)  # fmt: skip


class MapReuseError(MgslamError):
    """A saved tracking map is missing, corrupt, of another version, or of another camera."""


@dataclass
class SavedMap:
    """A tracking map read by :func:`load_tracking_map`: the file and its checkpoint tree."""

    path: Path
    tree: dict

    @property
    def n_keyframes(self) -> int:
        return len(self.tree["keyframes"])


def tracking_map_path(run_root: str | Path) -> Path:
    """``RUN_DIR/checkpoint/tracking_map.npz``."""
    return RunDirectory(run_root, create=False).tracking_map


def _camera_meta(camera: Camera) -> dict:
    return {name: getattr(camera, name) for name in _CAMERA_FIELDS}


def _dataclass_arrays(value) -> dict:
    return {f.name: getattr(value, f.name) for f in fields(value)}


def _table_tree(table: LandmarkTable) -> dict:
    n = len(table)
    rows = [(lm, kf, index) for lm in range(n) for kf, index in table.observations[lm].items()]
    obs = np.array(rows, np.int64).reshape(-1, 3)
    return {name: getattr(table, name)[:n].copy() for name in _TABLE_ARRAYS} | {"observations": obs}


def save_tracking_map(path: str | Path, world_map: Map, camera: Camera) -> int:
    """Writes ``world_map``'s live keyframes and its landmarks to ``path`` (atomically); returns the
    number of keyframes written."""
    with world_map.lock:
        keyframes = []
        for kf in sorted(world_map.live_keyframes(), key=lambda k: k.id):
            f = kf.features
            keyframes.append(
                {
                    "id": kf.id,
                    "frame_index": kf.frame_index,
                    "timestamp": kf.timestamp,
                    "cam_from_world": kf.cam_from_world.copy(),
                    "points": _dataclass_arrays(f.points),
                    "lines": _dataclass_arrays(f.lines),
                    "size": [f.width, f.height],
                    "point_scale_factors": f.point_scale_factors,
                    "line_scale_factors": f.line_scale_factors,
                    "point_lm": kf.point_lm.copy(),
                    "line_lm": kf.line_lm.copy(),
                }
            )
        tree = {
            "keyframes": keyframes,
            "points": _table_tree(world_map.points),
            "lines": _table_tree(world_map.lines),
        }
    meta = {"kind": MAP_KIND, "version": MAP_VERSION, "camera": _camera_meta(camera)}
    write_checkpoint(path, meta, tree)
    return len(keyframes)


def load_tracking_map(run_root: str | Path, camera: Camera) -> SavedMap:
    """The tracking map saved in the run folder ``run_root``, checked against ``camera``.

    Raises:
        MapReuseError: no map in the folder, a corrupt file or one of another version, or a map
            made with another camera (intrinsics or image size).
    """
    path = tracking_map_path(run_root)
    if not path.is_file():
        raise MapReuseError(
            f"{run_root}: holds no saved tracking map ({path.relative_to(run_root)} is missing); "
            "reuse the folder of a finished mgslam run"
        )
    try:
        data = read_checkpoint(path)
    except CheckpointError as exc:
        raise MapReuseError(str(exc)) from exc
    meta = data.meta
    if meta.get("kind") != MAP_KIND or meta.get("version") != MAP_VERSION:
        raise MapReuseError(
            f"{path}: a tracking map of version {meta.get('version')!r}, this mgslam reads version "
            f"{MAP_VERSION}; make the map again with this mgslam"
        )
    saved, ours = meta.get("camera", {}), _camera_meta(camera)
    if any(not np.isclose(saved.get(k, np.nan), ours[k], rtol=1e-6, atol=1e-6) for k in _CAMERA_FIELDS):
        raise MapReuseError(
            f"{path}: the map was made with another camera ({_describe(saved)}) than this sequence's "
            f"({_describe(ours)}); a map can only be reused with the camera that made it"
        )
    return SavedMap(path, data.tree)


def _describe(camera: dict) -> str:
    return (
        f"{camera.get('width')}x{camera.get('height')}, fx={camera.get('fx')}, fy={camera.get('fy')}, "
        f"cx={camera.get('cx')}, cy={camera.get('cy')}"
    )


def restore_tracking_map(
    world_map: Map, saved: SavedMap, camera: Camera, config: TrackingConfig
) -> list[Keyframe]:
    """Fills the empty ``world_map`` with the saved keyframes and landmarks (covisibility
    recomputed, measurement rows rebuilt for ``config``); returns the keyframes by id.

    Raises:
        MapReuseError: ``world_map`` already holds keyframes.
    """
    tree = saved.tree
    with world_map.lock:
        if world_map.keyframes:
            raise MapReuseError(f"{saved.path}: a saved map can only be loaded into an empty map")
        for table, saved_table in ((world_map.points, tree["points"]), (world_map.lines, tree["lines"])):
            table.restore({name: saved_table[name] for name in _TABLE_ARRAYS}, saved_table["observations"])
        keyframes = []
        for item in tree["keyframes"]:
            width, height = (int(v) for v in item["size"])
            features = FrameFeatures(
                PointFeatures(**item["points"]),
                LineFeatures(**item["lines"]),
                width,
                height,
                item["point_scale_factors"],
                item["line_scale_factors"],
                {},
            )
            kf = Keyframe(
                int(item["id"]),
                int(item["frame_index"]),
                float(item["timestamp"]),
                np.asarray(item["cam_from_world"], np.float64),
                features,
                frame_observations(features, camera, config),
                np.asarray(item["point_lm"], np.int64).copy(),
                np.asarray(item["line_lm"], np.int64).copy(),
            )
            world_map.add_keyframe(kf)
            keyframes.append(kf)
        for kf in keyframes:
            world_map.update_covisibility(kf)
        world_map.reserve_keyframe_ids(max((kf.id for kf in keyframes), default=-1) + 1)
    return keyframes
