"""Configuration of the mesh stage (paper §III-D): SuGaR-style refinement, Poisson, TSDF baseline.

The paper gives the method (flat Gaussians with opacity 1, the SDF and Manhattan floor-normal
regularisers, Poisson reconstruction) but no weights or step counts; the defaults here are sized
for a 2-core CPU, not tuned one by one. Measured on the synthetic 300-frame room (its run's map,
``benchmarks/mesh.py``, load ~24): 150 refinement steps raised F@2cm of the Poisson mesh from
0.682 (no refinement) to 0.740 and lowered its floor normal error from 11.8 to 10.3 degrees; the
default is now 60 steps for time. On the room's preview map (seed 0, 82k Gaussians, load 22-35)
Poisson at depth 9 took 29.5 s of CPU time and at depth 8 7.5 s, F@2cm 0.905 (depth 9) against
0.908 (depth 8 with the floor planarisation), and the floor planarisation lowered the floor normal
error from 7.8 degrees (depth 9, none) to 1.5.
One torch thread ran a refinement step in 0.13-0.14 s of CPU against 2.0 s with two.
"""

from __future__ import annotations

from dataclasses import dataclass

from mgslam.config.base import check, doc_field

_OWNER = "MeshConfig"
MESH_METHODS = ("sugar", "tsdf")


@dataclass(frozen=True)
class MeshConfig:
    """Every knob of :mod:`mgslam.mesh`; lengths in metres."""

    enabled: bool = doc_field(True, "mgslam run builds mesh.ply after mapping (and structure completion)")
    method: str = doc_field("sugar", "sugar: flat Gaussians + Poisson (paper); tsdf: TSDF of rendered depth")
    write_baseline: bool = doc_field(
        True, "a sugar run also writes the TSDF baseline as mesh_tsdf.ply (for the evaluation)"
    )
    resolution_scale: float = doc_field(
        0.25, "views are rendered at this fraction of the camera's image size (refinement and TSDF)"
    )
    max_views: int = doc_field(60, "at most this many keyframes, evenly spread, are rendered (0 = all)")
    threads: int = doc_field(
        1,
        "CPU threads of the refinement and views (torch and the native rasteriser; 0 = leave the "
        "process's count; Poisson always uses every core). "
        "One thread is the default: on a loaded 2-core machine it measured faster than two",
    )
    max_depth_m: float = doc_field(6.0, "rendered depth beyond this is ignored (TSDF and surface points)")
    # --- flat Gaussians (SuGaR) ---------------------------------------------------------------------
    prune_opacity: float = doc_field(
        0.5, "Gaussians below this opacity are removed before the map is made opaque (SuGaR's 0.5)"
    )
    opaque_opacity: float = doc_field(0.995, "paper alpha = 1: every Gaussian's fixed opacity, in (0, 1)")
    flat_scale_m: float = doc_field(
        1e-3, "paper s -> 0: the smallest scale of every Gaussian is set to this and not optimised"
    )
    # --- refinement ---------------------------------------------------------------------------------
    refine_iters: int = doc_field(60, "Adam steps of the regularised refinement (one view each)")
    lambda_color: float = doc_field(1.0, "weight of the colour L1 against the map's own renders")
    lambda_depth: float = doc_field(1.0, "weight of the depth L1 (metres) against the map's own renders")
    lambda_sdf: float = doc_field(0.5, "weight of L_sdf (metres), samples drawn from the Gaussians")
    lambda_normal: float = doc_field(0.1, "weight of the paper's L_normal on floor pixels")
    sdf_samples: int = doc_field(20000, "points drawn from the visible Gaussians per step for L_sdf")
    lr_position_m: float = doc_field(2e-4, "Adam learning rate of the means (metres per step)")
    lr_scale: float = doc_field(1e-3, "learning rate of the in-plane log-scales (paper l_scale)")
    lr_rotation: float = doc_field(
        1e-3,
        "learning rate of the quaternions (paper l_rotat). On partial 1e-2 with lambda_normal 1.0 gave the "
        "same floor normal error (5.6 deg) as the default (5.5) and roughened the box-room test mesh",
    )
    lr_color: float = doc_field(2.5e-3, "learning rate of the colours (paper l_feat)")
    floor_band_m: float = doc_field(
        0.05, "without floor labels, a pixel is floor when its surface lies this close to the floor plane"
    )
    # --- extraction ---------------------------------------------------------------------------------
    floor_planarise: bool = doc_field(
        True,
        "the floor's surface points (before Poisson) and mesh vertices (after) are moved onto one plane "
        "of normal up (the Manhattan prior; needs a floor reference)",
    )
    floor_planarise_band_m: float = doc_field(
        0.03, "a surface point is floor when it lies this close to the floor plane ..."
    )
    floor_planarise_tilt_deg: float = doc_field(
        45.0,
        "... and its normal this close to the up axis (on the room's map a third of the floor Gaussians "
        "were tilted by more than 20 degrees)",
    )
    surface_points: int = doc_field(300_000, "points sampled on the flat Gaussians' level set for Poisson")
    poisson_depth: int = doc_field(8, "octree depth of screened Poisson reconstruction")
    poisson_samples_per_node: float = doc_field(
        1.5, "Poisson: minimum samples per octree node (larger averages more noisy points per cell)"
    )
    poisson_point_weight: float = doc_field(
        2.0, "Poisson screening weight: how strongly the surface interpolates the samples (0 = unscreened)"
    )
    density_trim_quantile: float = doc_field(
        0.03, "Poisson vertices whose density is below this quantile are removed (unsupported surface)"
    )
    support_radius_m: float = doc_field(
        0.05, "Poisson vertices farther than this from every surface point are removed"
    )
    boundary_margin_m: float = doc_field(
        0.1, "vertices farther than this outside the structure boundary are removed"
    )
    # --- TSDF baseline ------------------------------------------------------------------------------
    tsdf_voxel_m: float = doc_field(0.02, "voxel size of the TSDF baseline")
    tsdf_trunc_voxels: float = doc_field(4.0, "truncation distance of the TSDF in voxels")

    def __post_init__(self) -> None:
        def need(cond: bool, name: str, message: str) -> None:
            check(cond, _OWNER, name, f"{message}, got {getattr(self, name)!r}")

        need(self.method in MESH_METHODS, "method", f"must be one of {', '.join(MESH_METHODS)}")
        need(0 < self.resolution_scale <= 1, "resolution_scale", "must be in (0, 1]")
        need(self.max_views >= 0, "max_views", "must be >= 0")
        need(self.threads >= 0, "threads", "must be >= 0")
        need(self.max_depth_m > 0, "max_depth_m", "must be > 0")
        need(0 <= self.prune_opacity < 1, "prune_opacity", "must be in [0, 1)")
        need(0.5 < self.opaque_opacity < 1, "opaque_opacity", "must be in (0.5, 1)")
        need(0 < self.flat_scale_m <= 0.01, "flat_scale_m", "must be in (0, 0.01]")
        need(self.refine_iters >= 0, "refine_iters", "must be >= 0")
        for name in (
            "lambda_color",
            "lambda_depth",
            "lambda_sdf",
            "lambda_normal",
            "lr_position_m",
            "lr_scale",
            "lr_rotation",
            "lr_color",
        ):
            need(getattr(self, name) >= 0, name, "must be >= 0")
        need(self.sdf_samples >= 1, "sdf_samples", "must be >= 1")
        need(self.floor_band_m > 0, "floor_band_m", "must be > 0")
        need(self.floor_planarise_band_m > 0, "floor_planarise_band_m", "must be > 0")
        need(0 < self.floor_planarise_tilt_deg < 90, "floor_planarise_tilt_deg", "must be in (0, 90)")
        need(self.surface_points >= 1000, "surface_points", "must be >= 1000")
        need(5 <= self.poisson_depth <= 12, "poisson_depth", "must be in [5, 12]")
        need(self.poisson_samples_per_node >= 1, "poisson_samples_per_node", "must be >= 1")
        need(self.poisson_point_weight >= 0, "poisson_point_weight", "must be >= 0")
        need(0 <= self.density_trim_quantile < 1, "density_trim_quantile", "must be in [0, 1)")
        need(self.support_radius_m > 0, "support_radius_m", "must be > 0")
        need(self.boundary_margin_m >= 0, "boundary_margin_m", "must be >= 0")
        need(self.tsdf_voxel_m > 0, "tsdf_voxel_m", "must be > 0")
        need(self.tsdf_trunc_voxels >= 1, "tsdf_trunc_voxels", "must be >= 1")
