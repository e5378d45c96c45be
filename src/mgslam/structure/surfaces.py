"""Floor, ceiling and walls of a calibrated map (axis-aligned planes in the Manhattan frame).

Semantic path (the paper's): the Gaussians whose semantic channels decode to ``floor`` /
``ceiling`` / ``wall`` define the planes (a plane sits at the median height of its class).
Geometry path (beyond the paper, for data without labels): flat Gaussians whose normal lies
within ``plane_normal_deg`` of an axis vote in a histogram of their coordinate along it; peaks
with ``min_plane_share`` of the votes are planes. The floor is the lowest of them below every
camera (table tops and seats are higher), the ceiling the highest above every camera, each only if
almost no wall lies beyond it (else the room's plane was not seen), and on each
horizontal axis the strongest peak beyond each end of the camera path is a wall (with labels,
only ``wall`` Gaussians vote, so a cabinet's side is no wall). A class with too few labelled
Gaussians falls back to geometry, plane by plane.
"""

from __future__ import annotations

import numpy as np

from mgslam.config.structure import StructureConfig
from mgslam.io.structure_file import StructurePlane
from mgslam.structure.frame import ManhattanGaussians
from mgslam.types import SEMANTIC_CLASSES

UP = 2
#: A floor / ceiling candidate with more of the wall Gaussians beyond it is furniture, not the room.
WALL_OVERHANG_SHARE = 0.01


def _peaks(values: np.ndarray, bin_m: float, min_count: float) -> list[tuple[float, int]]:
    """``(offset, support)`` of the histogram peaks of ``values`` with at least ``min_count`` votes.

    The histogram (bin ``bin_m``) is smoothed with a [1 2 1] / 4 kernel; a peak's offset is the mean
    of the values within one bin of its centre, its support the number of values within two bins.
    """
    if len(values) == 0:
        return []
    lo = values.min() - 2 * bin_m
    counts = np.bincount(((values - lo) / bin_m).astype(np.int64))
    padded = np.pad(counts.astype(np.float64), 2)
    smooth = (padded[1:-3] + 2 * padded[2:-2] + padded[3:-1]) / 4
    left, right = np.pad(smooth, 1)[:-2], np.pad(smooth, 1)[2:]
    out = []
    for i in np.flatnonzero((smooth >= left) & (smooth > right)):
        centre = lo + (i + 0.5) * bin_m
        near = np.abs(values - centre) <= bin_m
        support = int(np.sum(np.abs(values - centre) <= 2 * bin_m))
        if support >= min_count and near.any():
            out.append((float(values[near].mean()), support))
    return out


def _strongest(peaks: list[tuple[float, int]], keep) -> tuple[float, int] | None:
    chosen = [p for p in peaks if keep(p[0])]
    return max(chosen, key=lambda p: p[1]) if chosen else None


def _outermost(peaks: list[tuple[float, int]], keep, lowest: bool) -> tuple[float, int] | None:
    chosen = [p for p in peaks if keep(p[0])]
    return (min if lowest else max)(chosen, key=lambda p: p[0]) if chosen else None


def facing(gaussians: ManhattanGaussians, axis: int, config: StructureConfig) -> np.ndarray:
    """N bool: the flat Gaussians whose normal is within ``plane_normal_deg`` of ``axis``."""
    cos_min = np.cos(np.deg2rad(config.plane_normal_deg))
    return gaussians.flat & (np.abs(gaussians.normals[:, axis]) >= cos_min)


def _axis_peaks(
    gaussians: ManhattanGaussians, axis: int, config: StructureConfig, among: np.ndarray | bool = True
) -> list[tuple[float, int]]:
    """Peaks of the coordinate along ``axis`` of the flat Gaussians facing it (and in ``among``), each
    with at least ``min_plane_share`` of those votes."""
    votes = gaussians.means_m[facing(gaussians, axis, config) & among, axis]
    return _peaks(votes, config.height_bin_m, config.min_plane_share * max(len(votes), 1))


def plane_members(
    gaussians: ManhattanGaussians, plane: StructurePlane, band_m: float, config: StructureConfig
) -> np.ndarray:
    """N bool: the flat Gaussians facing ``plane``'s axis within ``band_m`` of it (and of its class when
    the plane came from labels): the ones that show where the plane is."""
    on = facing(gaussians, plane.axis, config)
    on &= np.abs(gaussians.means_m[:, plane.axis] - plane.offset_m) <= band_m
    if plane.source == "semantic" and gaussians.classes is not None:
        on &= gaussians.classes == SEMANTIC_CLASSES[plane.kind]
    return on


def _bounds_walls(height: float, wall_heights: np.ndarray, below: bool, config: StructureConfig) -> bool:
    """True when at most ``WALL_OVERHANG_SHARE`` of the wall-facing flat Gaussians lie beyond the
    horizontal plane at ``height`` (below a floor, above a ceiling): a shelf or cabinet top inside
    the room has walls above it, a floor or ceiling does not."""
    if len(wall_heights) == 0:
        return True
    beyond = (
        wall_heights < height - config.plane_band_m if below else wall_heights > height + config.plane_band_m
    )
    return float(np.mean(beyond)) <= WALL_OVERHANG_SHARE


def _semantic_plane(gaussians, kind: str, axis: int, config: StructureConfig) -> StructurePlane | None:
    if gaussians.classes is None:
        return None
    members = gaussians.classes == SEMANTIC_CLASSES[kind]
    if members.sum() < config.min_semantic_gaussians:
        return None
    offset = float(np.median(gaussians.means_m[members, axis]))
    return StructurePlane(kind, axis, offset, int(members.sum()), "semantic")


def find_planes(
    gaussians: ManhattanGaussians, cameras_m: np.ndarray, config: StructureConfig, *, use_labels: bool = True
) -> list[StructurePlane]:
    """The floor, the ceiling and up to four walls that bound the room.

    Args:
        gaussians: the map in the Manhattan frame.
        cameras_m: K×3 camera centres in the Manhattan frame.
        use_labels: False forces the geometry path even when the map has semantic channels.
    """
    planes: list[StructurePlane] = []
    lo_cam, hi_cam = cameras_m.min(axis=0), cameras_m.max(axis=0)
    source = gaussians if use_labels else None
    up_peaks = _axis_peaks(gaussians, UP, config)
    wall_heights = gaussians.means_m[gaussians.flat & (np.abs(gaussians.normals[:, UP]) < 0.5), UP]
    for kind, keep in (("floor", lambda h: h < lo_cam[UP]), ("ceiling", lambda h: h > hi_cam[UP])):
        plane = _semantic_plane(source, kind, UP, config) if source is not None else None
        if plane is None:
            best = _outermost(up_peaks, keep, lowest=kind == "floor")
            if best is not None and not _bounds_walls(best[0], wall_heights, kind == "floor", config):
                best = None
            plane = None if best is None else StructurePlane(kind, UP, best[0], best[1], "geometry")
        if plane is not None:
            planes.append(plane)
    walls, wall_source = True, "geometry"
    if source is not None and source.classes is not None:
        labelled = source.classes == SEMANTIC_CLASSES["wall"]
        if labelled.sum() >= config.min_semantic_gaussians:
            walls, wall_source = labelled, "semantic"
    for axis in (0, 1):
        peaks = _axis_peaks(gaussians, axis, config, walls)
        for keep in (lambda x, a=axis: x < lo_cam[a], lambda x, a=axis: x > hi_cam[a]):
            best = _strongest(peaks, keep)
            if best is not None:
                planes.append(StructurePlane("wall", axis, best[0], best[1], wall_source))
    return planes
