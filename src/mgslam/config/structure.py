"""Configuration of structure completion (paper §III-C, Algorithms 1 and 2, hyperparameter table)."""

from __future__ import annotations

from dataclasses import dataclass

from mgslam.config.base import check, doc_field

_OWNER = "StructureConfig"
COLOUR_METHODS = ("patch", "knn", "pointnet")
DENSITY_MODES = ("sum", "nearest")


@dataclass(frozen=True)
class StructureConfig:
    """Every knob of :mod:`mgslam.structure`; lengths in metres."""

    enabled: bool = doc_field(
        True, "run structure completion after mapping (map_completed.ply, structure.json)"
    )
    # --- Manhattan calibration (Algorithm 1) -------------------------------------------------
    min_line_length_m: float = doc_field(
        0.08, "paper T_l: 3D lines shorter than this do not vote for the axes"
    )
    min_lines: int = doc_field(
        12, "fewer long lines than this: the axes come from the normals of flat Gaussians instead"
    )
    axis_inlier_deg: float = doc_field(10.0, "a direction this far from every axis does not refine them")
    refine_axes: bool = doc_field(
        False,
        "refine the line-based axes by fitting the floor, ceiling and wall planes to their Gaussians' "
        "positions (exact on a consistent map; off by default: on the synthetic partial room, seed 0, "
        "it measured 0.074 deg against the lines' 0.057 deg, the same completion)",
    )
    refine_band_m: float = doc_field(
        0.15, "axis refinement: Gaussians this close to a plane found with the line-based axes fit it"
    )
    flat_ratio: float = doc_field(
        0.3,
        "a Gaussian is flat (its thinnest axis is a surface normal) below this smallest/middle scale ratio",
    )
    # --- surfaces -------------------------------------------------------------------------------
    plane_band_m: float = doc_field(
        0.06, "Gaussians this close to a floor / ceiling / wall plane belong to it"
    )
    plane_normal_deg: float = doc_field(
        25.0, "geometry path: a flat Gaussian votes for a plane when its normal is this close to the axis"
    )
    height_bin_m: float = doc_field(0.02, "bin width of the height histograms that find the planes")
    min_plane_share: float = doc_field(
        0.02, "geometry path: a plane needs this share of the flat Gaussians facing its axis"
    )
    min_semantic_gaussians: int = doc_field(
        200, "semantic path: a class with fewer Gaussians than this falls back to geometry"
    )
    # --- holes (Algorithm 2) -------------------------------------------------------------------
    grid_spacing_m: float = doc_field(0.04, "spacing of the 2D density grid and of the new Gaussians")
    density_threshold: float = doc_field(0.9, "paper T_density: grid points with less density are holes")
    density: str = doc_field(
        "sum",
        "sum: the alpha-weighted Gaussian density (paper eq. of nu) over the 16 nearest Gaussians; "
        "nearest: its nearest-Gaussian approximation nu* (SuGaR), which flags most points between centres",
    )
    dbscan_eps_m: float = doc_field(0.08, "DBSCAN neighbourhood radius for the outlier removal")
    dbscan_min_samples: int = doc_field(8, "DBSCAN core-point neighbour count")
    new_thickness_m: float = doc_field(0.002, "standard deviation of new Gaussians along the plane normal")
    # --- colours -------------------------------------------------------------------------------
    colour_method: str = doc_field(
        "patch", "colours of new Gaussians: patch (texture inpainting), knn, pointnet (the paper's)"
    )
    knn_k: int = doc_field(8, "knn: neighbours averaged (inverse-distance weights)")
    pointnet_epochs: int = doc_field(25, "paper n_e: PointNet++ training epochs per surface")
    pointnet_batch: int = doc_field(10000, "paper b_G: Gaussians per PointNet++ training batch")
    pointnet_budget_s: float = doc_field(
        30.0, "PointNet++ training stops at the first step past this many seconds (wall) per surface"
    )
    patch_size_px: int = doc_field(9, "patch: side of the texture patches (grid cells)")
    seed: int = doc_field(0, "seed of k-means, PointNet++ and the patch search")

    def __post_init__(self) -> None:
        positive = (
            "min_line_length_m",
            "plane_band_m",
            "height_bin_m",
            "grid_spacing_m",
            "dbscan_eps_m",
            "new_thickness_m",
            "pointnet_budget_s",
            "refine_band_m",
        )
        for name in positive:
            check(getattr(self, name) > 0, _OWNER, name, f"must be > 0, got {getattr(self, name)}")
        check(self.min_lines >= 3, _OWNER, "min_lines", "must be >= 3 (three axes)")
        check(0 < self.axis_inlier_deg < 45, _OWNER, "axis_inlier_deg", "must be in (0, 45)")
        check(0 < self.flat_ratio <= 1, _OWNER, "flat_ratio", "must be in (0, 1]")
        check(0 < self.plane_normal_deg < 90, _OWNER, "plane_normal_deg", "must be in (0, 90)")
        check(0 < self.min_plane_share < 1, _OWNER, "min_plane_share", "must be in (0, 1)")
        check(self.min_semantic_gaussians >= 1, _OWNER, "min_semantic_gaussians", "must be >= 1")
        check(0 < self.density_threshold, _OWNER, "density_threshold", "must be > 0")
        check(self.density in DENSITY_MODES, _OWNER, "density", f"must be one of {', '.join(DENSITY_MODES)}")
        check(self.dbscan_min_samples >= 1, _OWNER, "dbscan_min_samples", "must be >= 1")
        check(
            self.colour_method in COLOUR_METHODS,
            _OWNER,
            "colour_method",
            f"must be one of {', '.join(COLOUR_METHODS)}, got {self.colour_method!r}",
        )
        check(self.knn_k >= 1, _OWNER, "knn_k", "must be >= 1")
        check(self.pointnet_epochs >= 1, _OWNER, "pointnet_epochs", "must be >= 1")
        check(self.pointnet_batch >= 64, _OWNER, "pointnet_batch", "must be >= 64")
        check(
            self.patch_size_px >= 3 and self.patch_size_px % 2 == 1,
            _OWNER,
            "patch_size_px",
            "must be an odd number >= 3",
        )
