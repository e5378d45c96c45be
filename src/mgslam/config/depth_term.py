"""Configuration of the dense geometric term of tracking (point-to-plane ICP inside pose LM).

The current frame's depth is sampled on a two-level pyramid (every ``source_stride_px`` pixels and
twice that); the targets are vertex and normal maps of the nearest keyframes' depth, every
``target_stride_px`` pixels. Depth noise follows the Kinect model of Nguyen et al. (2012),
``sigma(z) = base + quad (z - 0.4)²``, which sets each residual's information. ``weight`` scales
the whole term against the point and line errors.
"""

from __future__ import annotations

from dataclasses import dataclass

from mgslam.config.base import check, doc_field


@dataclass(frozen=True)
class DepthTermConfig:
    """What the tracker's dense point-to-plane term uses."""

    enabled: bool = doc_field(True, "add point-to-plane residuals of the frame's depth to pose optimisation")
    max_feature_inliers: int = doc_field(
        150,
        "the term joins a pose optimisation whose points and lines alone track fewer inliers than this "
        "(or leave it ill-conditioned); a keyframe is due for depth overlap only then. Where features "
        "abound it is left out: on TUM fr1/rpy, whose depth lags the colour image, ATE was 3.30 cm with "
        "the term always on, 2.43 cm below 250 inliers, 2.25 cm below 150 (2.26 cm without the term); "
        "bare seed 0: 0.98 cm below 250, 0.78 cm below 150",
    )
    source_stride_px: int = doc_field(
        8, "finest source level samples every this many pixels (the coarse level 2x)"
    )
    target_stride_px: int = doc_field(4, "keyframe vertex/normal maps sample every this many pixels")
    target_keyframes: int = doc_field(3, "nearest keyframes whose depth the frame is aligned against")
    kept_keyframes: int = doc_field(40, "most recent keyframes whose depth maps are kept in memory")
    weight: float = doc_field(0.02, "scale of the term's information against the point and line errors")
    gate_m: float = doc_field(0.03, "association / rejection gate of the fine level (the coarse level: 2x)")
    min_depth_m: float = doc_field(0.3, "source and target depth below this is not used")
    max_depth_m: float = doc_field(4.5, "source and target depth beyond this is not used")
    sigma_base_m: float = doc_field(0.0012, "depth-noise sigma: constant part (m)")
    sigma_quad_per_m: float = doc_field(0.0019, "depth-noise sigma: quadratic part, times (z - 0.4 m)^2")
    num_threads: int = doc_field(1, "OpenMP threads of the term's accumulation")
    min_inlier_fraction: float = doc_field(
        0.5, "a pose from depth alone (few features) needs this fraction of the source points as inliers"
    )

    motion_prior: bool = doc_field(
        True, "use the motion model's prediction as a pose prior where the features leave the pose blind"
    )
    hold_keyframes: bool = doc_field(
        True,
        "bundle adjustment holds keyframes whose pose the features left blind (tracked by depth "
        "alignment) fixed: BA has no depth term, and on bare_fast seed 1 it moved keyframes with 2-6 "
        "points 4-7 cm along a plain wall",
    )
    motion_prior_sigma_m: float = doc_field(
        0.006,
        "where the term joins and the features alone leave the pose ill-conditioned or track fewer than "
        "min_local_map_inliers, the motion model's prediction is a prior of the pose with this sigma per "
        "translation axis and frame since the last tracked one (the constant-velocity prediction of "
        "bare_fast seed 1 errs 0.21 cm median, 0.56 cm p95, 1.2 cm at most); it holds the directions "
        "a plain wall leaves undetermined (applied wherever the term joins, it cost TUM fr1/rpy "
        "0.9 cm on its first 100 frames)",
    )
    motion_prior_sigma_deg: float = doc_field(
        1.5,
        "... and this sigma per rotation axis and frame (hand tremor: 0.55 deg median, 1.0 deg p95, 1.5 deg "
        "at most on bare_fast seed 1)",
    )
    min_init_points: int = doc_field(
        20, "with the depth term, the map starts at the first frame with this many points with depth"
    )
    kf_min_overlap: float = doc_field(
        0.75,
        "a keyframe is due when fewer than this fraction of the frame's depth points align with the "
        "nearest keyframes' depth",
    )

    def __post_init__(self) -> None:
        o = "DepthTermConfig"
        for name in (
            "source_stride_px",
            "target_stride_px",
            "target_keyframes",
            "kept_keyframes",
            "num_threads",
            "min_init_points",
            "max_feature_inliers",
        ):
            check(getattr(self, name) >= 1, o, name, f"must be >= 1, got {getattr(self, name)}")
        check(
            self.kept_keyframes >= self.target_keyframes, o, "kept_keyframes", "must be >= target_keyframes"
        )
        check(self.weight > 0, o, "weight", f"must be > 0, got {self.weight}")
        for name in ("motion_prior_sigma_m", "motion_prior_sigma_deg"):
            check(getattr(self, name) > 0, o, name, f"must be > 0, got {getattr(self, name)}")
        check(self.gate_m > 0, o, "gate_m", f"must be > 0, got {self.gate_m}")
        check(0 <= self.min_depth_m < self.max_depth_m, o, "max_depth_m", "must exceed min_depth_m >= 0")
        check(
            self.sigma_base_m > 0 and self.sigma_quad_per_m >= 0,
            o,
            "sigma_base_m",
            "sigmas must be > 0 / >= 0",
        )
        check(0 < self.min_inlier_fraction <= 1, o, "min_inlier_fraction", "must be in (0, 1]")
        check(0 < self.kf_min_overlap <= 1, o, "kf_min_overlap", "must be in (0, 1]")
