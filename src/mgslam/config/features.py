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

from mgslam.config.base import check, doc_field
from mgslam.errors import ConfigError


@dataclass(frozen=True)
class OrbConfig:
    """ORB keypoints on an image pyramid, spread over the image (ORB-SLAM style)."""

    n_features: int = doc_field(4000, "N_p: total number of keypoints over all pyramid levels")
    n_levels: int = doc_field(8, "number of pyramid levels")
    scale_factor: float = doc_field(1.2, "scale ratio between consecutive pyramid levels")
    fast_threshold: int = doc_field(20, "FAST threshold preferred in each grid cell")
    fast_min_threshold: int = doc_field(
        7, "FAST threshold used in cells where no corner passes fast_threshold (textureless areas)"
    )
    cell_px: int = doc_field(30, "side of the cells (level pixels) where the threshold fallback applies")
    edge_px: int = doc_field(19, "keypoints keep this many level pixels from the level border")

    def __post_init__(self) -> None:
        o = "OrbConfig"
        check(self.n_features >= 0, o, "n_features", f"must be >= 0, got {self.n_features}")
        check(1 <= self.n_levels <= 16, o, "n_levels", f"must be in [1, 16], got {self.n_levels}")
        check(
            1.0 < self.scale_factor <= 2.0, o, "scale_factor", f"must be in (1, 2], got {self.scale_factor}"
        )
        check(
            0 < self.fast_min_threshold <= self.fast_threshold < 255,
            o,
            "fast_threshold",
            f"need 0 < fast_min_threshold <= fast_threshold < 255, got "
            f"{self.fast_min_threshold}, {self.fast_threshold}",
        )
        check(self.cell_px >= 8, o, "cell_px", f"must be >= 8, got {self.cell_px}")
        check(self.edge_px >= 16, o, "edge_px", f"must be >= 16 (ORB patch radius), got {self.edge_px}")


@dataclass(frozen=True)
class LineConfig:
    """Line segment detection (EDLines, LSD fallback) and LBD descriptors."""

    n_lines: int = doc_field(200, "N_l: maximum number of line segments kept (longest first)")
    detector: str = doc_field("edlines", "'edlines' (cv2.ximgproc EdgeDrawing) or 'lsd' (fallback)")
    n_levels: int = doc_field(2, "pyramid levels (octaves) on which segments are detected")
    scale_factor: int = doc_field(
        2, "integer scale ratio between line octaves (LBD's pyramid reduction ratio)"
    )
    min_length_rel: float = doc_field(
        0.08,
        "T_l: segments shorter than this fraction of the image diagonal (after fusion) are dropped",
    )
    detect_min_length_px: int = doc_field(
        10, "shortest segment (octave pixels) the detector reports; fusion joins short pieces"
    )
    lbd_band_width: int = doc_field(7, "LBD band width in pixels")
    cross_octave_px: float = doc_field(
        2.0, "a coarser-octave segment within this distance (px) of a finer one covering it is a duplicate"
    )

    def __post_init__(self) -> None:
        o = "LineConfig"
        check(self.n_lines >= 0, o, "n_lines", f"must be >= 0, got {self.n_lines}")
        check(
            self.detector in ("edlines", "lsd"),
            o,
            "detector",
            f"must be 'edlines' or 'lsd', got {self.detector!r}",
        )
        check(1 <= self.n_levels <= 4, o, "n_levels", f"must be in [1, 4], got {self.n_levels}")
        check(
            self.scale_factor in (2, 3, 4), o, "scale_factor", f"must be 2, 3 or 4, got {self.scale_factor}"
        )
        check(
            0.0 <= self.min_length_rel < 1.0,
            o,
            "min_length_rel",
            f"must be in [0, 1), got {self.min_length_rel}",
        )
        check(self.detect_min_length_px >= 4, o, "detect_min_length_px", "must be >= 4")
        check(self.lbd_band_width >= 3, o, "lbd_band_width", "must be >= 3")
        check(self.cross_octave_px > 0, o, "cross_octave_px", "must be > 0")


@dataclass(frozen=True)
class LineFusionConfig:
    """Fusion of fragmented segments into longer ones (paper §III-A "Line Segment Fusion")."""

    enabled: bool = doc_field(True, "merge fragmented segments")
    max_angle_deg: float = doc_field(1.0, "segments merge only when their directions differ by less")
    max_gap_px: float = doc_field(10.0, "nearest endpoints of the two segments must be closer than this")
    max_perp_px: float = doc_field(
        1.5, "perpendicular distance of each endpoint to the other segment's line must be below this"
    )
    max_overlap_px: float = doc_field(
        0.5, "segments whose projections onto the common direction overlap by more than this do not merge"
    )
    max_rounds: int = doc_field(4, "merge rounds (a chain of k pieces needs about log2(k) rounds)")

    def __post_init__(self) -> None:
        o = "LineFusionConfig"
        check(0 < self.max_angle_deg < 90, o, "max_angle_deg", "must be in (0, 90)")
        check(self.max_gap_px >= 0, o, "max_gap_px", "must be >= 0")
        check(self.max_perp_px > 0, o, "max_perp_px", "must be > 0")
        check(self.max_overlap_px >= 0, o, "max_overlap_px", "must be >= 0")
        check(self.max_rounds >= 1, o, "max_rounds", "must be >= 1")


@dataclass(frozen=True)
class DepthAssociationConfig:
    """How keypoints and segments take depth and become 3D."""

    min_depth_m: float = doc_field(0.1, "depths below this are invalid")
    max_depth_m: float = doc_field(10.0, "depths beyond this are invalid")
    max_rel_jump: float = doc_field(
        0.05,
        "a keypoint whose 3x3 depth neighbourhood spans more than this fraction of its depth "
        "is on a discontinuity",
    )
    line_samples: int = doc_field(32, "depth samples taken along each segment")
    line_inlier_m: float = doc_field(0.01, "RANSAC inlier threshold at 1 m depth (scales with depth squared)")
    line_min_inlier_ratio: float = doc_field(
        0.5, "lines with fewer inlier samples than this fraction get no 3D"
    )
    line_min_inliers: int = doc_field(6, "lines with fewer inlier samples get no 3D")
    line_ransac_iters: int = doc_field(24, "RANSAC hypotheses per segment (two samples each)")
    depth_sigma_m: float = doc_field(
        0.0012, "depth noise at 1 m (grows with depth squared, Kinect model) used in the line uncertainty"
    )
    seed: int = doc_field(0, "RANSAC sampling seed (results are deterministic)")

    def __post_init__(self) -> None:
        o = "DepthAssociationConfig"
        check(
            0 <= self.min_depth_m < self.max_depth_m, o, "min_depth_m", "need 0 <= min_depth_m < max_depth_m"
        )
        check(self.max_rel_jump > 0, o, "max_rel_jump", "must be > 0")
        check(self.line_samples >= 4, o, "line_samples", "must be >= 4")
        check(self.line_inlier_m > 0, o, "line_inlier_m", "must be > 0")
        check(0 < self.line_min_inlier_ratio <= 1, o, "line_min_inlier_ratio", "must be in (0, 1]")
        check(self.line_min_inliers >= 2, o, "line_min_inliers", "must be >= 2")
        check(self.line_ransac_iters >= 1, o, "line_ransac_iters", "must be >= 1")
        check(self.depth_sigma_m >= 0, o, "depth_sigma_m", "must be >= 0")


@dataclass(frozen=True)
class MatchingConfig:
    """Descriptor matching and projection-guided search."""

    point_max_hamming: int = doc_field(50, "ORB matches with a larger Hamming distance are rejected (of 256)")
    point_ratio: float = doc_field(0.8, "Lowe ratio: best distance must be below this times the second best")
    rotation_bins: int = doc_field(30, "bins of the keypoint-rotation histogram (0 disables the check)")
    line_max_hamming: int = doc_field(80, "LBD matches with a larger Hamming distance are rejected (of 256)")
    line_ratio: float = doc_field(0.85, "Lowe ratio for line matches")
    line_max_angle_deg: float = doc_field(20.0, "matched segments differ in image direction by less")
    line_min_length_ratio: float = doc_field(
        0.5, "shorter / longer segment length of a match is at least this"
    )
    line_min_overlap: float = doc_field(
        0.3, "overlap along the line of the two segments, divided by the shorter length, is at least this"
    )
    line_max_perp_px: float = doc_field(
        30.0, "descriptor matching: midpoint of one segment lies within this of the other's line"
    )

    def __post_init__(self) -> None:
        o = "MatchingConfig"
        check(0 < self.point_max_hamming <= 256, o, "point_max_hamming", "must be in (0, 256]")
        check(0 < self.point_ratio <= 1, o, "point_ratio", "must be in (0, 1]")
        check(self.rotation_bins >= 0, o, "rotation_bins", "must be >= 0")
        check(0 < self.line_max_hamming <= 256, o, "line_max_hamming", "must be in (0, 256]")
        check(0 < self.line_ratio <= 1, o, "line_ratio", "must be in (0, 1]")
        check(0 < self.line_max_angle_deg <= 90, o, "line_max_angle_deg", "must be in (0, 90]")
        check(0 <= self.line_min_length_ratio <= 1, o, "line_min_length_ratio", "must be in [0, 1]")
        check(0 <= self.line_min_overlap <= 1, o, "line_min_overlap", "must be in [0, 1]")
        check(self.line_max_perp_px > 0, o, "line_max_perp_px", "must be > 0")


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
    )

    def __post_init__(self) -> None:
        check(self.opencv_threads >= -1, "FeatureConfig", "opencv_threads", "must be >= -1")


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
