"""Configuration of place recognition, loop-candidate verification and pose-graph optimisation.

Defaults follow ORB-SLAM2 where it has the same step: candidates share more than 80% of the best
candidate's words, covisibility groups of 10 keyframes, groups above 75% of the best are kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from mgslam.config.base import check, doc_field


@dataclass(frozen=True)
class CandidateConfig:
    """Filters of the keyframe database's loop and relocalisation candidate searches."""

    min_common_ratio: float = doc_field(
        0.8, "a candidate shares more than this share of the words the best candidate shares"
    )
    group_size: int = doc_field(10, "best covisible keyframes summed into a candidate's group score")
    group_ratio: float = doc_field(0.75, "groups scoring above this share of the best group are kept")
    consistent_detections: int = doc_field(
        3, "a loop candidate is accepted once its covisibility group was detected this many times in a row"
    )

    def __post_init__(self) -> None:
        o = "CandidateConfig"
        check(
            0 <= self.min_common_ratio < 1,
            o,
            "min_common_ratio",
            f"must be in [0, 1), got {self.min_common_ratio}",
        )
        check(self.group_size >= 0, o, "group_size", f"must be >= 0, got {self.group_size}")
        check(0 <= self.group_ratio <= 1, o, "group_ratio", f"must be in [0, 1], got {self.group_ratio}")
        check(self.consistent_detections >= 1, o, "consistent_detections", "must be >= 1")


@dataclass(frozen=True)
class VerificationConfig:
    """RANSAC + Umeyama (no scale) verification of a candidate from 3D-3D matches."""

    tolerance_m: float = doc_field(0.03, "inlier residual at zero depth, metres")
    tolerance_per_depth2: float = doc_field(
        0.005, "added inlier tolerance per squared metre of depth (RGB-D noise grows with z^2)"
    )
    min_inliers: int = doc_field(20, "inlier matches needed to accept the candidate")
    confidence: float = doc_field(
        0.999, "RANSAC stops when an all-inlier sample was drawn with this probability"
    )
    max_iterations: int = doc_field(300, "the most RANSAC samples")
    refine_rounds: int = doc_field(5, "the most refits on the inlier set after RANSAC")
    seed: int = doc_field(0, "seed of the RANSAC samples")

    def __post_init__(self) -> None:
        o = "VerificationConfig"
        check(self.tolerance_m > 0, o, "tolerance_m", f"must be > 0, got {self.tolerance_m}")
        check(self.tolerance_per_depth2 >= 0, o, "tolerance_per_depth2", "must be >= 0")
        check(self.min_inliers >= 3, o, "min_inliers", f"must be >= 3, got {self.min_inliers}")
        check(0 < self.confidence < 1, o, "confidence", f"must be in (0, 1), got {self.confidence}")
        check(self.max_iterations >= 1, o, "max_iterations", "must be >= 1")
        check(self.refine_rounds >= 0, o, "refine_rounds", "must be >= 0")


@dataclass(frozen=True)
class PoseGraphConfig:
    """Levenberg-Marquardt on the SE(3) essential graph."""

    iterations: int = doc_field(50, "the most LM iterations")
    initial_lambda: float = doc_field(1e-4, "initial damping, relative to the normal equations' diagonal")
    function_tolerance: float = doc_field(1e-12, "stop when a step lowers the cost by less than this share")
    step_tolerance: float = doc_field(1e-12, "stop when the step's norm falls below this")

    def __post_init__(self) -> None:
        o = "PoseGraphConfig"
        check(self.iterations >= 1, o, "iterations", f"must be >= 1, got {self.iterations}")
        check(self.initial_lambda > 0, o, "initial_lambda", "must be > 0")
        check(
            self.function_tolerance >= 0 and self.step_tolerance >= 0, o, "function_tolerance", "must be >= 0"
        )


@dataclass(frozen=True)
class LoopConfig:
    """Place recognition (relocalisation, always on) and loop closure (``enabled``)."""

    enabled: bool = doc_field(True, "close loops (False: --no-loop; relocalisation still uses the database)")
    vocabulary: str = doc_field(
        "", "vocabulary file (mgslam vocab train); empty = the one shipped in the package"
    )
    min_covisibility_weight: int = doc_field(
        100, "covisibility edges of the essential graph share at least this many landmarks (ORB-SLAM2)"
    )
    min_projected_matches: int = doc_field(
        40, "a verified loop is accepted once this many candidate-side landmarks match by projection"
    )
    global_ba: bool = doc_field(
        False, "a bundle adjustment of every keyframe and landmark follows each loop correction"
    )
    min_keyframe_gap: int = doc_field(
        10, "loops are searched only among keyframes at least this many ids older than the query"
    )
    candidates: CandidateConfig = field(
        default_factory=CandidateConfig, metadata={"doc": "candidate searches"}
    )
    verification: VerificationConfig = field(
        default_factory=VerificationConfig, metadata={"doc": "SE(3) candidate verification"}
    )
    pose_graph: PoseGraphConfig = field(
        default_factory=PoseGraphConfig, metadata={"doc": "pose-graph solver"}
    )

    def __post_init__(self) -> None:
        o = "LoopConfig"
        check(self.min_covisibility_weight >= 1, o, "min_covisibility_weight", "must be >= 1")
        check(self.min_projected_matches >= 1, o, "min_projected_matches", "must be >= 1")
        check(self.min_keyframe_gap >= 0, o, "min_keyframe_gap", "must be >= 0")
