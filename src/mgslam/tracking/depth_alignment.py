"""The local map's geometry for the dense term of pose optimisation: keyframe depth maps.

Per frame, :func:`depth_sources` samples the depth on a two-level pyramid (camera-frame points and
their noise sigma); per keyframe, :class:`KeyframeDepth` keeps a subsampled vertex / normal /
sigma map in the keyframe's camera frame. :class:`DepthMaps` holds those of the recent keyframes
and assembles a :class:`~mgslam.ops.optim.DepthProblem` against the keyframes nearest a pose.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from mgslam.config.depth_term import DepthTermConfig
from mgslam.ops.optim import DepthProblem, DepthSettings
from mgslam.ops.pointcloud import backproject_depth
from mgslam.types import Camera

#: The depth at which the quadratic part of the Kinect noise model vanishes (Nguyen et al.).
SIGMA_OFFSET_M = 0.4
#: Pyramid levels of the source points (level l samples every stride * 2^l pixels).
SOURCE_LEVELS = 2
#: Neighbouring normals that differ by more than ~25 degrees mark a crease (see planar_mask).
PLANAR_MIN_COS = 0.9


def depth_sigma_m(depth_m: np.ndarray, config: DepthTermConfig) -> np.ndarray:
    """Kinect-like depth-noise sigma (m) at ``depth_m`` (any shape, float32 out)."""
    z = np.asarray(depth_m, np.float32)
    return (config.sigma_base_m + config.sigma_quad_per_m * (z - SIGMA_OFFSET_M) ** 2).astype(np.float32)


def _usable(depth_m: np.ndarray, config: DepthTermConfig) -> np.ndarray:
    return np.isfinite(depth_m) & (depth_m > config.min_depth_m) & (depth_m < config.max_depth_m)


def block_median_depth(depth_m: np.ndarray, block: int, config: DepthTermConfig) -> np.ndarray:
    """The (H // block)×(W // block) float32 median of the usable depth of every block×block block
    (0 where fewer than half its pixels are usable); sample ``(j, i)`` sits at pixel
    ``(block * i + (block - 1) / 2, block * j + (block - 1) / 2)``.

    One pixel per block would keep the full per-pixel noise (about 1 cm at 2 m on Kinect-like
    depth), and normals from neighbours a few centimetres apart then scatter so much that
    :func:`planar_mask` rejects most of a plain wall (bare_fast seed 1, frame 205: 16 % of the
    keyframe map kept, against 99.9 % usable depth). The median also keeps one side of a depth edge
    instead of averaging across it.
    """
    depth = np.asarray(depth_m, np.float32)
    h, w = depth.shape[0] // block, depth.shape[1] // block
    blocks = depth[: h * block, : w * block].reshape(h, block, w, block).transpose(0, 2, 1, 3)
    blocks = blocks.reshape(h, w, block * block)
    usable = _usable(blocks, config)
    n = usable.sum(axis=2)
    ordered = np.sort(np.where(usable, blocks, np.inf), axis=2)
    lower = np.take_along_axis(ordered, np.maximum((n - 1) // 2, 0)[..., None], axis=2)[..., 0]
    upper = np.take_along_axis(ordered, np.maximum(n // 2, 0)[..., None], axis=2)[..., 0]
    enough = 2 * n >= block * block
    return np.where(enough, 0.5 * (lower + np.where(enough, upper, 0.0)), 0.0).astype(np.float32)


def block_intrinsics(camera: Camera, block: int) -> tuple[float, float, float, float]:
    """Intrinsics ``(fx, fy, cx, cy)`` of a :func:`block_median_depth` image."""
    centre = (block - 1) / 2
    return camera.fx / block, camera.fy / block, (camera.cx - centre) / block, (camera.cy - centre) / block


def planar_mask(normal: np.ndarray, min_cos: float = PLANAR_MIN_COS) -> np.ndarray:
    """H×W bool: pixels with a normal that agrees with every 4-neighbour's normal to ``min_cos``.

    Normals from neighbouring vertices blend across creases (a wall meeting the floor keeps its
    depth continuous), so crease pixels carry normals of neither surface; they are left out.
    """
    has = np.any(normal != 0, axis=2)
    ok = has.copy()
    for axis in (0, 1):
        a = normal[:-1] if axis == 0 else normal[:, :-1]
        b = normal[1:] if axis == 0 else normal[:, 1:]
        bent = (np.sum(a * b, axis=2) < min_cos) & np.any(a != 0, axis=2) & np.any(b != 0, axis=2)
        if axis == 0:
            ok[:-1] &= ~bent
            ok[1:] &= ~bent
        else:
            ok[:, :-1] &= ~bent
            ok[:, 1:] &= ~bent
    return ok


@dataclass(frozen=True)
class DepthSources:
    """Source points of one frame: N×3 float32 camera-frame points and unit normals, N sigmas
    (m), N levels."""

    points: np.ndarray
    normals: np.ndarray
    sigma: np.ndarray
    level: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    def at_level(self, level: int) -> int:
        return int(np.count_nonzero(self.level == level))


def depth_sources(depth_m: np.ndarray, camera: Camera, config: DepthTermConfig) -> DepthSources:
    """Samples an H×W depth image (m, 0 = invalid) on the source pyramid, in the camera frame.

    Level ``l`` is the :func:`block_median_depth` of blocks of ``source_stride_px * 2^l`` pixels;
    normals come from the neighbouring samples (points without a normal, at depth edges and
    holes, or on creases are left out). Sigmas are those of one pixel's depth (conservative).
    """
    points, normals, sigmas, levels = [], [], [], []
    for level in range(SOURCE_LEVELS):
        stride = config.source_stride_px * 2**level
        z = block_median_depth(depth_m, stride, config)
        vertex, normal, _ = backproject_depth(z, *block_intrinsics(camera, stride))
        keep = planar_mask(normal) & (z > 0)
        points.append(vertex[keep])
        normals.append(normal[keep])
        sigmas.append(depth_sigma_m(z[keep], config))
        levels.append(np.full(int(keep.sum()), level, np.int32))
    return DepthSources(
        np.concatenate(points), np.concatenate(normals), np.concatenate(sigmas), np.concatenate(levels)
    )


@dataclass(frozen=True)
class KeyframeDepth:
    """A keyframe's subsampled geometry in its camera frame: h×w×3 vertex (z = 0: none), h×w×3
    unit normals and h×w sigma (m)."""

    vertex: np.ndarray
    normal: np.ndarray
    sigma: np.ndarray


def keyframe_depth(depth_m: np.ndarray, camera: Camera, config: DepthTermConfig) -> KeyframeDepth:
    """The vertex / normal / sigma maps of a keyframe's depth: the :func:`block_median_depth` of
    blocks of ``target_stride_px`` pixels (intrinsics: :func:`block_intrinsics`).

    Pixels without a normal (depth edges, holes) or on a crease (:func:`planar_mask`) get no
    vertex, so no point associates with them.
    """
    depth = block_median_depth(depth_m, config.target_stride_px, config)
    vertex, normal, _ = backproject_depth(depth, *block_intrinsics(camera, config.target_stride_px))
    vertex[~planar_mask(normal)] = 0.0
    return KeyframeDepth(vertex, normal, depth_sigma_m(vertex[..., 2], config))


class DepthMaps:
    """Depth maps of the most recent keyframes (``config.kept_keyframes``), by keyframe id."""

    def __init__(self, camera: Camera, config: DepthTermConfig) -> None:
        self.camera = camera
        self.config = config
        self._maps: OrderedDict[int, KeyframeDepth] = OrderedDict()

    def __len__(self) -> int:
        return len(self._maps)

    def __contains__(self, kf_id: int) -> bool:
        return kf_id in self._maps

    def ids(self) -> list[int]:
        """Ids of the kept keyframes, oldest first."""
        return list(self._maps)

    def add(self, kf_id: int, depth_m: np.ndarray) -> None:
        self._maps[kf_id] = keyframe_depth(depth_m, self.camera, self.config)
        while len(self._maps) > self.config.kept_keyframes:
            self._maps.popitem(last=False)

    def discard(self, kf_id: int) -> None:
        self._maps.pop(kf_id, None)

    def nearest(self, cam_from_world: np.ndarray, kf_poses: dict[int, np.ndarray], n: int) -> list[int]:
        """The ids of up to ``n`` kept keyframes nearest a pose: by centre distance plus 0.5 m per
        radian of viewing-direction difference (``kf_poses``: id -> cam_from_world)."""
        centre = -cam_from_world[:3, :3].T @ cam_from_world[:3, 3]
        axis = cam_from_world[2, :3]
        scored = []
        for kf_id in self._maps:
            pose = kf_poses.get(kf_id)
            if pose is None:
                continue
            kf_centre = -pose[:3, :3].T @ pose[:3, 3]
            angle = float(np.arccos(np.clip(axis @ pose[2, :3], -1.0, 1.0)))
            scored.append((float(np.linalg.norm(kf_centre - centre)) + 0.5 * angle, kf_id))
        return [kf_id for _, kf_id in sorted(scored)[:n]]

    def problem(
        self, sources: DepthSources, kf_ids: list[int], kf_poses: dict[int, np.ndarray]
    ) -> DepthProblem | None:
        """The dense term of ``sources`` against the maps of ``kf_ids`` (in that order), or None."""
        ids = [k for k in kf_ids if k in self._maps and k in kf_poses]
        if not ids or not len(sources):
            return None
        return depth_problem(
            sources,
            [self._maps[k] for k in ids],
            np.stack([kf_poses[k] for k in ids]),
            block_intrinsics(self.camera, self.config.target_stride_px),
        )


def depth_problem(
    sources: DepthSources,
    maps: list[KeyframeDepth],
    kf_from_world: np.ndarray,
    intrinsics: tuple[float, float, float, float],
) -> DepthProblem:
    """The dense term of ``sources`` against keyframe ``maps`` (K×4×4 ``kf_from_world``, the maps'
    intrinsics)."""
    return DepthProblem(
        sources.points,
        sources.normals,
        sources.sigma,
        sources.level,
        np.stack([m.vertex for m in maps]),
        np.stack([m.normal for m in maps]),
        np.stack([m.sigma for m in maps]),
        kf_from_world,
        intrinsics,
    )


def depth_settings(config: DepthTermConfig) -> DepthSettings:
    """The solver settings of the dense term."""
    return DepthSettings(
        weight=config.weight, gate_m=config.gate_m, coarse_rounds=1, num_threads=config.num_threads
    )
