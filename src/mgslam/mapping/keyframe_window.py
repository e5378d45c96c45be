"""Keyframes kept for mapping and the optimisation window.

A keyframe is stored compactly (uint8 colour and labels, float32 depth, its line segments) and
turned into loss targets at any resolution on demand. Colour is kept at the largest resolution
mapping needs (the refinement's, where full-resolution renders must stay sharp); depth and labels
at the mapping resolution unless ``config.full_resolution_depth`` (a 640×480 keyframe: 1.3 instead
of 2.5 MB at half-resolution mapping), and upsampled (nearest) for a larger target. The
window of a new keyframe is itself, its most recent predecessors and a few random older keyframes
(so earlier parts of the map are not forgotten).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch

from mgslam.config.mapping import MappingConfig
from mgslam.mapping.losses import KeyframeTargets, line_mask
from mgslam.mapping.semantics import encode_semantics
from mgslam.types import Camera

#: Relative depth spread inside a resampled pixel above which the pixel is marked invalid (edges).
_MAX_BLOCK_DEPTH_SPREAD = 0.02


@dataclass
class Keyframe:
    """One keyframe: colour at its storage resolution (the larger of the mapping and refinement
    ones), depth and labels at that or the mapping resolution.

    Attributes:
        kf_id: the tracker's keyframe id.
        rgb: H×W×3 uint8.
        depth_m: h×w float32 metres, 0 = invalid (h×w = H×W or the mapping size).
        semantics: h×w uint8 class ids, or ``None``.
        segments_px: N×4 fused line segments ``(x0, y0, x1, y1)`` in pixels of this storage size,
            or ``None``.
        world_from_cam: 4×4 float64 current pose estimate.
    """

    kf_id: int
    rgb: np.ndarray
    depth_m: np.ndarray
    semantics: np.ndarray | None
    segments_px: np.ndarray | None
    world_from_cam: np.ndarray

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` of the stored images."""
        return int(self.rgb.shape[1]), int(self.rgb.shape[0])

    def targets(self, config: MappingConfig, width: int | None = None,
                height: int | None = None) -> KeyframeTargets:
        """Loss targets as float32 tensors, resized to ``width``×``height`` (default: as stored)."""
        size = (width or self.size[0], height or self.size[1])
        same = size == self.size
        rgb = self.rgb if same else cv2.resize(self.rgb, size, interpolation=cv2.INTER_AREA)
        depth = resize_depth(self.depth_m, *size)
        labels = self.semantics
        if labels is not None and labels.shape != (size[1], size[0]):
            labels = cv2.resize(labels, size, interpolation=cv2.INTER_NEAREST)
        weight = None
        if self.segments_px is not None and config.lambda_line > 0:
            segments = rescale_pixels(self.segments_px, size[0] / self.size[0])
            mask = line_mask(segments, size[1], size[0], config.line_width_px)
            weight = torch.from_numpy(1.0 + config.lambda_line * mask.astype(np.float32))
        return KeyframeTargets(
            rgb=torch.from_numpy(rgb.astype(np.float32) / 255.0),
            depth_m=torch.from_numpy(np.ascontiguousarray(depth, dtype=np.float32)),
            semantic_code=None if labels is None else torch.from_numpy(encode_semantics(labels)),
            pixel_weight=weight,
        )


def rescale_pixels(points_px: np.ndarray, factor: float) -> np.ndarray:
    """Pixel coordinates (any shape, x/y interleaved) in an image resized by ``factor``."""
    return (np.asarray(points_px, dtype=np.float64) + 0.5) * factor - 0.5


def resize_depth(depth_m: np.ndarray, width: int, height: int) -> np.ndarray:
    """Area-averaged depth over valid pixels; resampled pixels straddling a depth edge become 0.
    Upsampling (both sides larger) repeats the nearest pixel."""
    depth = np.asarray(depth_m, dtype=np.float32)
    if depth.shape == (height, width):
        return depth.copy()
    if width >= depth.shape[1] and height >= depth.shape[0]:
        return cv2.resize(depth, (width, height), interpolation=cv2.INTER_NEAREST)
    valid = (depth > 0).astype(np.float32)
    size = (width, height)
    frac = cv2.resize(valid, size, interpolation=cv2.INTER_AREA)
    mean = cv2.resize(depth, size, interpolation=cv2.INTER_AREA) / np.maximum(frac, 1e-6)
    mean_sq = cv2.resize(depth * depth, size, interpolation=cv2.INTER_AREA) / np.maximum(frac, 1e-6)
    spread = np.sqrt(np.maximum(mean_sq - mean * mean, 0.0))
    ok = (frac > 0.999) & (spread <= _MAX_BLOCK_DEPTH_SPREAD * mean)
    return np.where(ok, mean, 0.0).astype(np.float32)


def make_keyframe(
    kf_id: int,
    rgb: np.ndarray,
    depth_m: np.ndarray,
    semantics: np.ndarray | None,
    world_from_cam: np.ndarray,
    line_segments_px: np.ndarray | None,
    camera: Camera,
    storage_camera: Camera,
    config: MappingConfig,
    geometry_camera: Camera | None = None,
) -> Keyframe:
    """Resizes one keyframe from ``camera``'s resolution to ``storage_camera``'s (colour) and
    ``geometry_camera``'s (depth and labels; default ``storage_camera``).

    Args:
        rgb, depth_m, semantics: the full-resolution images (``camera``'s size).
        line_segments_px: N×4 fused segment endpoints in full-resolution pixels, or ``None``.
        config: ``max_depth_m`` (farther depth becomes invalid).
    """
    if rgb.shape[:2] != (camera.height, camera.width) or depth_m.shape != (camera.height, camera.width):
        raise ValueError(
            f"keyframe {kf_id}: images are {rgb.shape[1]}x{rgb.shape[0]} / "
            f"{depth_m.shape[1]}x{depth_m.shape[0]}, the camera is {camera.width}x{camera.height}"
        )
    size = (storage_camera.width, storage_camera.height)
    geometry_camera = geometry_camera or storage_camera
    geometry_size = (geometry_camera.width, geometry_camera.height)
    depth = np.where(np.isfinite(depth_m), depth_m, 0).astype(np.float32)
    if config.max_depth_m > 0:
        depth = np.where(depth <= config.max_depth_m, depth, 0).astype(np.float32)
    full = (camera.width, camera.height)
    small_rgb = rgb.copy() if size == full else cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
    labels = None
    if semantics is not None:
        labels = (semantics.copy() if geometry_size == full
                  else cv2.resize(semantics, geometry_size, interpolation=cv2.INTER_NEAREST))
    segments = None
    if line_segments_px is not None:
        segments = rescale_pixels(np.asarray(line_segments_px, dtype=np.float64).reshape(-1, 4),
                                  storage_camera.width / camera.width)
    return Keyframe(
        kf_id=int(kf_id),
        rgb=np.ascontiguousarray(small_rgb, dtype=np.uint8),
        depth_m=resize_depth(depth, *geometry_size),
        semantics=None if labels is None else np.ascontiguousarray(labels, dtype=np.uint8),
        segments_px=segments,
        world_from_cam=np.asarray(world_from_cam, dtype=np.float64).copy(),
    )


class KeyframeStore:
    """Every mapped keyframe by id, in insertion order."""

    def __init__(self) -> None:
        self._keyframes: dict[int, Keyframe] = {}

    def __len__(self) -> int:
        return len(self._keyframes)

    def __contains__(self, kf_id: int) -> bool:
        return int(kf_id) in self._keyframes

    def __getitem__(self, kf_id: int) -> Keyframe:
        return self._keyframes[int(kf_id)]

    @property
    def ids(self) -> list[int]:
        return list(self._keyframes)

    def add(self, keyframe: Keyframe) -> None:
        self._keyframes[keyframe.kf_id] = keyframe

    def nbytes(self) -> int:
        """Bytes of the stored images (safe to call while another thread adds keyframes)."""
        total = 0
        for kf in list(self._keyframes.values()):
            total += kf.rgb.nbytes + kf.depth_m.nbytes
            total += 0 if kf.semantics is None else kf.semantics.nbytes
            total += 0 if kf.segments_px is None else kf.segments_px.nbytes
        return total

    def window(self, current_id: int, n_recent: int, n_random: int, generator: torch.Generator) -> list[int]:
        """``[current_id]`` + up to ``n_recent`` latest other keyframes + ``n_random`` random older ones."""
        others = [k for k in self._keyframes if k != int(current_id)]
        recent = others[-n_recent:] if n_recent > 0 else []
        older = others[: len(others) - len(recent)]
        picked: list[int] = []
        if older and n_random > 0:
            order = torch.randperm(len(older), generator=generator)[:n_random].tolist()
            picked = [older[i] for i in sorted(order)]
        return [int(current_id), *recent, *picked]

    def state_dict(self) -> dict:
        return {"keyframes": [dict(vars(kf)) for kf in self._keyframes.values()]}

    def load_state_dict(self, state: dict) -> None:
        self._keyframes = {}
        for entry in state["keyframes"]:
            self.add(Keyframe(**entry))
