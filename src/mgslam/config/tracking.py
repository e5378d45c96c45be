"""Configuration of the point + line tracker (paper §III-A; ORB-SLAM2 RGB-D / PLVS behaviour).

Defaults follow ORB-SLAM2's RGB-D settings where the paper is silent: a virtual stereo baseline of
8 cm (``bf = 0.08 fx``), "close" points nearer than 40 baselines, four pose-optimisation rounds of
ten iterations with the 95% chi-square thresholds, keyframes when fewer than 75% of the reference
keyframe's landmarks are tracked, keyframe culling at 90% redundancy with 3 observers.

Features: the default uses the ``"fast"`` feature preset (1500 ORB points, 100 line segments),
which measured both faster and at least as accurate as the paper's N_p = 4000 / N_l = 200 (ATE,
final trajectory: ICL office kt0 0.28 vs 0.39 cm, synthetic room 0.40 vs 0.89 cm, TUM fr1/rpy 2.8
vs 2.6 cm, synthetic textureless 0.96 vs 0.93 cm); :func:`tracking_preset` ``"paper"`` gives the
paper's counts.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from mgslam.config.base import check, doc_field, validate_fields
from mgslam.config.depth_term import DepthTermConfig
from mgslam.config.features import FeatureConfig, feature_preset
from mgslam.errors import ConfigError


@dataclass(frozen=True)
class TrackingConfig:
    """Everything :class:`mgslam.tracking.Tracker` needs."""

    features: FeatureConfig = field(
        default_factory=lambda: feature_preset("fast"),
        metadata={"doc": "point and line features (default: the 'fast' feature preset)"},
    )
    depth: DepthTermConfig = field(
        default_factory=DepthTermConfig,
        metadata={"doc": "the dense point-to-plane term of pose optimisation (depth alignment)"},
    )
    lost_min_eigenvalue: float = doc_field(
        2e3,
        "a frame is lost when the smallest eigenvalue of its pose problem's Hessian (1/m^2 and 1/rad^2) "
        "falls below this: the pose is ill-determined (2e3 = about 2 cm / 1.3 deg standard deviation)",
    )
    use_line_reprojection: bool = doc_field(
        True, "use the 2D line reprojection error (when lines are extracted)"
    )
    use_line_backprojection: bool = doc_field(True, "use the 3D line back-projection error e_3D + beta e_P")
    line_beta: float = doc_field(
        0.05, "beta: weight of the endpoint distance e_P in the 3D line error", ge=0.0, le=1.0
    )
    line_sigma_3d_floor_m: float = doc_field(
        0.003, "lower bound of the 3D line error's sigma at 1 m depth (grows with depth squared)", gt=0
    )
    use_stereo_coordinate: bool = doc_field(
        False,
        "add ORB-SLAM2's RGB-D stereo coordinate u_r = u - bf / z of close points as a separate 1-dof "
        "residual (off by default: with it ATE was worse on real depth, ICL office kt0 0.40 -> 0.69 cm, "
        "TUM fr1/rpy 2.6 -> 3.1 cm; depth then enters through the landmarks and the 3D line error)",
    )
    stereo_baseline_m: float = doc_field(
        0.08,
        "virtual stereo baseline of the RGB-D stereo coordinate u_r = u - fx b / z (ORB-SLAM2: bf / fx)",
        gt=0,
    )
    close_depth_baselines: float = doc_field(
        40.0,
        "points closer than this many baselines are 'close' (ORB-SLAM2 ThDepth); farther ones are mono",
        gt=0,
    )
    max_depth_m: float = doc_field(8.0, "keypoints farther than this create no landmark", gt=0)
    pose_rounds: int = doc_field(4, "outlier-rejection rounds of pose optimisation", ge=1)
    pose_iterations: int = doc_field(10, "LM iterations per pose-optimisation round", ge=1)
    ba_rounds: int = doc_field(2, "outlier-rejection rounds of local bundle adjustment", ge=1)
    ba_iterations: int = doc_field(8, "LM iterations per local-BA round", ge=1)
    ba_threads: int = doc_field(
        1, "OpenMP threads of local BA (the tracking thread uses the other core)", ge=1
    )
    local_ba_keyframes: int = doc_field(20, "covisible keyframes optimised with each new keyframe", ge=1)
    local_ba_fixed_keyframes: int = doc_field(
        10, "most keyframes held fixed in local BA (those sharing most points)", ge=1
    )
    motion_radius_px: float = doc_field(
        15.0, "search radius of motion-model tracking (times the octave scale)", gt=0
    )
    local_map_radius_px: float = doc_field(
        3.0, "search radius of local-map tracking (times the octave scale)", gt=0
    )
    local_map_radius_wide_px: float = doc_field(
        10.0, "local-map search radius right after a relocalisation (times the octave scale)", gt=0
    )
    line_radius_px: float = doc_field(
        20.0, "line projection search: endpoint distance to the predicted line", gt=0
    )
    projection_max_hamming: int = doc_field(
        100,
        "ORB Hamming distance accepted by projection searches (ORB-SLAM's TH_HIGH); "
        "descriptor matching keeps the feature config's",
        gt=0,
        le=256,
    )
    vo_points: int = doc_field(
        0,
        "motion-model tracking also matches up to this many of the last frame's unmapped keypoints "
        "with depth, closest first (temporary points of ORB-SLAM2 RGB-D); 0 disables",
        ge=0,
    )
    min_motion_matches: int = doc_field(
        20, "motion-model tracking needs this many matches (else widen, then fall back)", ge=3
    )
    min_reference_matches: int = doc_field(
        15, "reference-keyframe tracking needs this many descriptor matches", ge=3
    )
    min_pose_inliers: int = doc_field(10, "a pose estimate with fewer point+line inliers is rejected", ge=3)
    min_local_map_inliers: int = doc_field(
        30, "tracking is lost below this many inliers after the local map", ge=3
    )
    min_relocalisation_inliers: int = doc_field(
        50, "a relocalisation is accepted with this many inliers", ge=3
    )
    local_keyframes: int = doc_field(40, "most keyframes whose landmarks form the local map", ge=1)
    covisible_per_keyframe: int = doc_field(10, "best covisible neighbours added per local keyframe", ge=0)
    kf_max_frames: int = doc_field(30, "a keyframe is due after this many frames (about one second)", ge=1)
    kf_min_frames: int = doc_field(0, "no keyframe within this many frames of the last one", ge=0)
    kf_ref_ratio: float = doc_field(
        0.75,
        "a keyframe is needed when tracked inliers fall below this fraction of the reference keyframe's",
        gt=0,
        le=1,
    )
    kf_close_tracked: int = doc_field(
        100, "too few close points: fewer tracked close points than this ...", ge=0
    )
    kf_close_untracked: int = doc_field(
        70, "... and more untracked close points than this (ORB-SLAM2 RGB-D)", ge=0
    )
    kf_cull_redundancy: float = doc_field(
        0.9,
        "a keyframe whose landmarks are seen by enough other keyframes at this fraction is culled",
        gt=0,
        le=1,
    )
    kf_cull_observers: int = doc_field(
        3, "other keyframes that must see a landmark for it to count as redundant", ge=1
    )
    landmark_min_found_ratio: float = doc_field(
        0.25,
        "recent landmarks found in fewer than this fraction of the frames they were visible in are culled",
        ge=0,
        le=1,
    )
    new_points_per_keyframe: int = doc_field(
        1000, "most new point landmarks created from depth per keyframe (closest first)", ge=0
    )
    min_init_points: int = doc_field(
        100, "the map starts at the first frame with this many points with depth", ge=3
    )
    min_valid_depth_fraction: float = doc_field(
        0.05, "a frame with less valid depth than this fraction is marked lost (not tracked)", ge=0, lt=1
    )
    min_image_std: float = doc_field(
        3.0, "a frame whose grey-level standard deviation is below this (black) is lost", ge=0
    )
    relocalisation_candidates: int = doc_field(12, "keyframes tried per frame when relocalising", ge=1)
    offline: bool = doc_field(
        True, "local mapping runs synchronously inside track() (deterministic); False: on its own thread"
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        check(
            self.kf_min_frames <= self.kf_max_frames,
            "TrackingConfig",
            "kf_min_frames",
            f"must be <= kf_max_frames ({self.kf_max_frames}), got {self.kf_min_frames}",
        )
        o = "TrackingConfig"
        check(0 < self.kf_ref_ratio <= 1, o, "kf_ref_ratio", "must be in (0, 1]")
        check(0 < self.kf_cull_redundancy <= 1, o, "kf_cull_redundancy", "must be in (0, 1]")
        check(self.kf_cull_observers >= 1, o, "kf_cull_observers", "must be >= 1")
        check(0 <= self.landmark_min_found_ratio <= 1, o, "landmark_min_found_ratio", "must be in [0, 1]")
        check(self.new_points_per_keyframe >= 0, o, "new_points_per_keyframe", "must be >= 0")
        check(0 <= self.min_valid_depth_fraction < 1, o, "min_valid_depth_fraction", "must be in [0, 1)")
        check(self.min_image_std >= 0, o, "min_image_std", "must be >= 0")
        check(self.relocalisation_candidates >= 1, o, "relocalisation_candidates", "must be >= 1")
        check(self.lost_min_eigenvalue >= 0, o, "lost_min_eigenvalue", "must be >= 0")


def tracking_preset(name: str) -> TrackingConfig:
    """A named preset: ``"default"`` (1500 points, 100 lines) or ``"paper"`` (4000 points, 200 lines)."""
    if name == "default":
        return TrackingConfig()
    if name == "paper":
        return dataclasses.replace(TrackingConfig(), features=feature_preset("default"))
    raise ConfigError(f"unknown tracking preset {name!r}; known: {', '.join(TRACKING_PRESETS)}")


TRACKING_PRESETS = ("default", "paper")
