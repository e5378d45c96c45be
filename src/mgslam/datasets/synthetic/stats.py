"""What a synthetic data set contains: floor coverage, material shares, ORB keypoint counts."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from mgslam.datasets.synthetic.scene import Scene

FLOOR_CELL_M = 0.1


class FloorGrid:
    """A grid of ``FLOOR_CELL_M`` cells over the floor plan; which cells are floor."""

    def __init__(self, scene: Scene) -> None:
        self.origin = np.min([r.lo_m for r in scene.rooms], axis=0)
        top = np.max([r.hi_m for r in scene.rooms], axis=0)
        self.shape = tuple(np.ceil((top - self.origin) / FLOOR_CELL_M).astype(int))
        centres = (
            self.origin
            + (np.stack(np.meshgrid(*(np.arange(n) for n in self.shape), indexing="ij"), -1) + 0.5)
            * FLOOR_CELL_M
        )
        floor = np.zeros(self.shape, bool)
        for room in scene.rooms:
            floor |= room.contains(centres)
        for door in scene.doors:
            floor |= door.contains(scene.rooms, centres)
        self.floor = floor

    def cells(self, xy_m: np.ndarray) -> np.ndarray:
        """Flat indices (unique, int64) of the floor cells containing N×2 Manhattan points."""
        idx = np.floor((xy_m - self.origin) / FLOOR_CELL_M).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < self.shape), axis=1)
        flat = np.ravel_multi_index(idx[inside].T, self.shape)
        flat = np.unique(flat)
        return flat[self.floor.ravel()[flat]]

    def seen_fraction(self, seen_cells: np.ndarray) -> float:
        return float(len(np.unique(seen_cells)) / max(1, int(self.floor.sum())))


def orb_keypoints(rgb: np.ndarray, n_features: int = 2000) -> int:
    """Number of ORB keypoints OpenCV finds in an RGB image (with a high feature cap)."""
    orb = cv2.ORB_create(nfeatures=n_features)
    return len(orb.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), None))


@dataclass(frozen=True)
class SynthSummary:
    """Numbers that describe a generated data set (also written to ``scene/stats.json``)."""

    preset: str
    seed: int
    frames: int
    heldout_views: int
    heldout_min_coverage: float  # least share of a held-out view's surface the trajectory observed
    width: int
    height: int
    extent_m: tuple[float, float, float]
    path_length_m: float
    floor_area_m2: float
    floor_seen_fraction: float
    plain_pixel_fraction: float
    orb_keypoints_median: float
    material_pixel_share: dict[str, float]
    noise: bool

    def lines(self) -> list[str]:
        """Human-readable summary lines."""
        top = sorted(self.material_pixel_share.items(), key=lambda kv: -kv[1])[:6]
        x, y, z = self.extent_m
        noise = "on" if self.noise else "off"
        return [
            f"preset            {self.preset} (seed {self.seed}, depth noise {noise})",
            f"frames            {self.frames} + {self.heldout_views} held-out views"
            + (
                f" (>= {100 * self.heldout_min_coverage:.0f}% of their surface observed)"
                if self.heldout_views
                else ""
            ),
            f"resolution        {self.width}x{self.height}",
            f"extent            {x:.2f} x {y:.2f} x {z:.2f} m (Manhattan frame)",
            f"camera path       {self.path_length_m:.2f} m",
            f"floor             {self.floor_area_m2:.1f} m², {100 * self.floor_seen_fraction:.0f}% seen",
            f"plain surfaces    {100 * self.plain_pixel_fraction:.0f}% of pixels (point features fail there)",
            f"ORB keypoints     {self.orb_keypoints_median:.0f} per frame (median)",
            "materials seen    " + ", ".join(f"{name} {100 * share:.0f}%" for name, share in top),
        ]
