"""Which loader a folder needs, and :func:`open_sequence` that opens it."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from mgslam.datasets.common_layout import CALIBRATION_FILES, open_common
from mgslam.datasets.file_sequence import FileSequence, require_folder
from mgslam.datasets.icl_nuim import open_icl_nuim
from mgslam.datasets.realsense import RealSenseSequence, is_realsense_uri, open_realsense
from mgslam.datasets.replica import open_replica
from mgslam.datasets.rosbag import BagOptions, BagSequence, is_bag, open_bag
from mgslam.datasets.scannet import open_scannet
from mgslam.datasets.tum import open_tum
from mgslam.errors import DatasetError
from mgslam.types import Camera

#: Format name → (loader, what identifies it), in the order detection tries them.
FORMATS: dict[str, tuple[Callable[..., FileSequence], str]] = {
    "common": (open_common, f"rgb.txt + depth.txt + {' or '.join(CALIBRATION_FILES)} (common layout)"),
    "icl-nuim": (
        open_icl_nuim,
        "associations.txt + *.gt.freiburg, or associations.txt + rgb/ + depth/ (ICL-NUIM)",
    ),
    "tum": (open_tum, "rgb.txt + depth.txt (TUM RGB-D)"),
    "replica": (open_replica, "results/ + traj.txt (Replica, NICE-SLAM layout)"),
    "scannet": (open_scannet, "color/ + depth/ + intrinsic/ (ScanNet export)"),
}


def _present(path: Path) -> bool:
    """``path`` exists or is a symlink (a looping one is then reported when it is read)."""
    return path.exists() or path.is_symlink()


def _matches(name: str, path: Path) -> bool:
    has = lambda *names: all(_present(path / n) for n in names)  # noqa: E731
    if name == "common":
        return has("rgb.txt", "depth.txt") and any(has(c) for c in CALIBRATION_FILES)
    if name == "icl-nuim":
        gt = any(path.glob("*.gt.freiburg"))
        return has("associations.txt") and (gt or (has("rgb", "depth") and not has("rgb.txt")))
    if name == "tum":
        return has("rgb.txt", "depth.txt")
    if name == "replica":
        return has("results", "traj.txt")
    return has("color", "depth", "intrinsic")


def detect_format(path: str | Path) -> str:
    """The name (a key of :data:`FORMATS`) of the layout of ``path``.

    Raises:
        DatasetError: the folder is missing or matches no known layout; the message lists what was
            looked for.
    """
    path = require_folder(path, "dataset")
    for name in FORMATS:
        if _matches(name, path):
            return name
    for present, absent in (("rgb.txt", "depth.txt"), ("depth.txt", "rgb.txt")):
        if _present(path / present) and not _present(path / absent):
            raise DatasetError(
                f"{path / absent}: not found; a folder with {present} (TUM RGB-D or common layout) also "
                f"needs {absent}"
            )
    looked_for = "; ".join(description for _, description in FORMATS.values())
    raise DatasetError(
        f"{path}: unknown dataset layout; looked for {looked_for}; "
        "or a ROS bag (.bag, metadata.yaml + .db3/.mcap)"
    )


def open_sequence(
    path: str | Path,
    *,
    depth_scale: float | None = None,
    camera: Camera | None = None,
    undistort: bool = True,
    format: str | None = None,
    strict: bool = False,
    bag: BagOptions | None = None,
    max_frames: int | None = None,
) -> FileSequence | BagSequence | RealSenseSequence:
    """Opens the RGB-D sequence in ``path``, detecting its layout.

    Args:
        path: the sequence folder.
        depth_scale: depth units per metre, overriding the format's default or calibration file.
        camera: intrinsics (and distortion) overriding the format's default or calibration file.
        undistort: undistort frames (colour bilinear, depth and labels nearest) when the camera has
            distortion coefficients; the sequence's ``camera`` is then the undistorted pinhole.
        format: a key of :data:`FORMATS` to skip detection.
        strict: refuse frames listed out of timestamp order or with repeated timestamps (by default
            they are sorted and the repeats dropped, with a warning that counts them).
        bag: topic choices and ground truth for a ROS bag (a ``.bag`` file or a ROS 2 bag folder,
            opened by :func:`~mgslam.datasets.rosbag.open_bag`).
        max_frames: for a live camera (``realsense://[SERIAL]``,
            :func:`~mgslam.datasets.realsense.open_realsense`): the frames to capture.

    Raises:
        DatasetError: the folder is missing, of unknown layout, or fails the loader's checks.
    """
    if format is None and is_realsense_uri(path):
        return open_realsense(path, max_frames)
    if format is None and is_bag(path):
        return open_bag(path, depth_scale=depth_scale, camera=camera, undistort=undistort, options=bag)
    if format is None:
        format = detect_format(path)
    elif format not in FORMATS:
        raise DatasetError(f"{path}: unknown dataset format {format!r}; known: {', '.join(FORMATS)}")
    loader, _ = FORMATS[format]
    return loader(path, depth_scale=depth_scale, camera=camera, undistort=undistort, strict=strict)
