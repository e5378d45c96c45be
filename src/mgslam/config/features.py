"""Configuration of point and line feature extraction, fusion, depth association and matching.

Defaults follow the MG-SLAM paper (§III-A and the hyperparameter table): N_p = 4000 ORB points on
an 8-level pyramid with scale factor 1.2, N_l = 200 EDLines segments with LBD descriptors, fusion
of segments within 1 degree whose nearest endpoints are < 10 px apart, and the line filtering
threshold T_l = 0.08. The paper gives T_l "relative to the image size" without naming the length;
we read it as a fraction of the image *diagonal* for the full-resolution length of a segment
(640x480: 0.08 x 800 px = 64 px).

Use :func:`feature_preset` for a named preset (``"default"`` = the paper, ``"fast"`` = fewer
features for real-time CPU tracking).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from mgslam.config.base import check, doc_field, validate_fields
from mgslam.errors import ConfigError


@dataclass(frozen=True)
class OrbConfig:
    """ORB keypoints on an image pyramid, spread over the image (ORB-SLAM style)."""

    n_features: int = doc_field(4000, "N_p: total number of keypoints over all pyramid levels", ge=0)
    n_levels: int = doc_field(8, "number of pyramid levels", ge=1, le=16)
    scale_factor: float = doc_field(1.2, "scale ratio between consecutive pyramid levels", gt=1.0, le=2.0)
    fast_threshold: int = doc_field(20, "FAST threshold preferred in each grid cell", gt=0, lt=255)
    fast_min_threshold: int = doc_field(
        7,
        "FAST threshold used in cells where no corner passes fast_threshold (textureless areas)",
        gt=0,
        lt=255,
    )
    cell_px: int = doc_field(
        30, "side of the cells (level pixels) where the threshold fallback applies", ge=8
    )
    edge_px: int = doc_field(
        19, "keypoints keep this many level pixels from the level border (>= the ORB patch radius)", ge=16
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        check(
            self.fast_min_threshold <= self.fast_threshold,
            "OrbConfig",
            "fast_min_threshold",
            f"must be <= fast_threshold ({self.fast_threshold}), got {self.fast_min_threshold}",
        )


@dataclass(frozen=True)
class LineConfig:
    """Line segment detection (EDLines, LSD fallback) and LBD descriptors."""

    n_lines: int = doc_field(200, "N_l: maximum number of line segments kept (longest first)", ge=0)
    detector: str = doc_field(
        "edlines", "'edlines' (cv2.ximgproc EdgeDrawing) or 'lsd' (fallback)", choices=("edlines", "lsd")
    )
    n_levels: int = doc_field(2, "pyramid levels (octaves) on which segments are detected", ge=1, le=4)
    scale_factor: int = doc_field(
        2, "integer scale ratio between line octaves (LBD's pyramid reduction ratio)", choices=(2, 3, 4)
    )
    min_length_rel: float = doc_field(
        0.08,
        "T_l: segments shorter than this fraction of the image diagonal (after fusion) are dropped",
        ge=0.0,
        lt=1.0,
    )
    detect_min_length_px: int = doc_field(
        10, "shortest segment (octave pixels) the detector reports; fusion joins short pieces", ge=4
    )
    lbd_band_width: int = doc_field(7, "LBD band width in pixels", ge=3)
    cross_octave_px: float = doc_field(
        2.0,
        "a coarser-octave segment within this distance (px) of a finer one covering it is a duplicate",
        gt=0,
    )

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class LineFusionConfig:
    """Fusion of fragmented segments into longer ones (paper §III-A "Line Segment Fusion")."""

    enabled: bool = doc_field(True, "merge fragmented segments")
    max_angle_deg: float = doc_field(
        1.0, "segments merge only when their directions differ by less", gt=0, lt=90
    )
    max_gap_px: float = doc_field(
        10.0, "nearest endpoints of the two segments must be closer than this", ge=0
    )
    max_perp_px: float = doc_field(
        1.5, "perpendicular distance of each endpoint to the other segment's line must be below this", gt=0
    )
    max_overlap_px: float = doc_field(
        0.5,
        "segments whose projections onto the common direction overlap by more than this do not merge",
        ge=0,
    )
    max_rounds: int = doc_field(4, "merge rounds (a chain of k pieces needs about log2(k) rounds)", ge=1)

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class DepthAssociationConfig:
    """How keypoints and segments take depth and become 3D."""

    min_depth_m: float = doc_field(0.1, "depths below this are invalid", ge=0)
    max_depth_m: float = doc_field(10.0, "depths beyond this are invalid", gt=0)
    max_rel_jump: float = doc_field(
        0.05,
        "a keypoint whose 3x3 depth neighbourhood spans more than this fraction of its depth "
        "is on a discontinuity",
        gt=0,
    )
    line_samples: int = doc_field(32, "depth samples taken along each segment", ge=4)
    line_inlier_m: float = doc_field(
        0.01, "RANSAC inlier threshold at 1 m depth (scales with depth squared)", gt=0
    )
    line_min_inlier_ratio: float = doc_field(
        0.5, "lines with fewer inlier samples than this fraction get no 3D", gt=0, le=1
    )
    line_min_inliers: int = doc_field(6, "lines with fewer inlier samples get no 3D", ge=2)
    line_ransac_iters: int = doc_field(24, "RANSAC hypotheses per segment (two samples each)", ge=1)
    depth_sigma_m: float = doc_field(
        0.0012,
        "depth noise at 1 m (grows with depth squared, Kinect model) used in the line uncertainty",
        ge=0,
    )
    seed: int = doc_field(0, "RANSAC sampling seed (results are deterministic)", ge=0)

    def __post_init__(self) -> None:
        validate_fields(self)
        check(
            self.min_depth_m < self.max_depth_m,
            "DepthAssociationConfig",
            "min_depth_m",
            f"must be < max_depth_m ({self.max_depth_m}), got {self.min_depth_m}",
        )


@dataclass(frozen=True)
class MatchingConfig:
    """Descriptor matching and projection-guided search."""

    point_max_hamming: int = doc_field(
        50, "ORB matches with a larger Hamming distance are rejected (of 256)", gt=0, le=256
    )
    point_ratio: float = doc_field(
        0.8, "Lowe ratio: best distance must be below this times the second best", gt=0, le=1
    )
    rotation_bins: int = doc_field(30, "bins of the keypoint-rotation histogram (0 disables the check)", ge=0)
    line_max_hamming: int = doc_field(
        80, "LBD matches with a larger Hamming distance are rejected (of 256)", gt=0, le=256
    )
    line_ratio: float = doc_field(0.85, "Lowe ratio for line matches", gt=0, le=1)
    line_max_angle_deg: float = doc_field(
        20.0, "matched segments differ in image direction by less", gt=0, le=90
    )
    line_min_length_ratio: float = doc_field(
        0.5, "shorter / longer segment length of a match is at least this", ge=0, le=1
    )
    line_min_overlap: float = doc_field(
        0.3,
        "overlap along the line of the two segments, divided by the shorter length, is at least this",
        ge=0,
        le=1,
    )
    line_max_perp_px: float = doc_field(
        30.0, "descriptor matching: midpoint of one segment lies within this of the other's line", gt=0
    )

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class FeatureConfig:
    """Everything :class:`mgslam.features.Extractor` and the matchers need."""

    orb: OrbConfig = field(default_factory=OrbConfig, metadata={"doc": "ORB keypoints"})
    lines: LineConfig = field(
        default_factory=LineConfig, metadata={"doc": "line segments and LBD descriptors"}
    )
    fusion: LineFusionConfig = field(
        default_factory=LineFusionConfig, metadata={"doc": "line segment fusion"}
    )
    depth: DepthAssociationConfig = field(
        default_factory=DepthAssociationConfig, metadata={"doc": "depth association"}
    )
    matching: MatchingConfig = field(default_factory=MatchingConfig, metadata={"doc": "matching"})
    use_lines: bool = doc_field(True, "extract line segments (False: points only)")
    threaded: bool = doc_field(True, "extract points and lines in two threads (OpenCV releases the GIL)")
    opencv_threads: int = doc_field(
        -1,
        "cv2.setNumThreads value the Extractor applies (process-wide!) when it is created; "
        "-1 leaves OpenCV's setting alone",
        ge=-1,
    )

    def __post_init__(self) -> None:
        validate_fields(self)


def feature_preset(name: str) -> FeatureConfig:
    """A named preset: ``"default"`` (the paper's numbers) or ``"fast"`` (fewer features)."""
    if name == "default":
        return FeatureConfig()
    if name == "fast":
        base = FeatureConfig()
        return dataclasses.replace(
            base,
            orb=dataclasses.replace(base.orb, n_features=1500),
            lines=dataclasses.replace(base.lines, n_lines=100, n_levels=1),
            depth=dataclasses.replace(base.depth, line_samples=24, line_ransac_iters=16),
        )
    raise ConfigError(f"unknown feature preset {name!r}; known: default, fast")


FEATURE_PRESETS = ("default", "fast")
