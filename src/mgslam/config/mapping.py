"""Configuration of the Gaussian mapping backend (paper §III-B and its hyperparameter table).

Defaults follow the paper's table (n_map = 150, r_d = 8, learning rates, loss weights) and the
original 3D Gaussian Splatting densification schedule; :data:`MAPPING_PRESETS` holds the faster
settings this 2-core CPU machine uses.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from mgslam.config.base import doc_field, validate_fields


@dataclass(frozen=True)
class MappingConfig:
    """Every knob of :class:`mgslam.mapping.Mapper`; all lengths in metres, image sizes in pixels."""

    # --- resolution and schedule -------------------------------------------------------------
    resolution_scale: float = doc_field(
        1.0, "images are resized by this factor before mapping (0.5 = half width and height)", gt=0, le=1
    )
    refine_resolution_scale: float = doc_field(
        1.0,
        "resolution factor of the final refinement (1.0 = full size, so full-size renders stay sharp)",
        gt=0,
        le=1,
    )
    full_resolution_depth: bool = doc_field(
        False,
        "keyframe depth and labels are kept at the refinement resolution like the colour (True), "
        "else at the mapping resolution and upsampled for the refinement (half the memory at half scale)",
    )
    iters_per_keyframe: int = doc_field(
        150, "optimisation iterations after each keyframe (paper n_map)", ge=0
    )
    refine_iters: int = doc_field(
        1500, "iterations of the final refinement over all keyframes when refine() gets no count", ge=0
    )
    window_recent: int = doc_field(3, "most recent past keyframes in the optimisation window", ge=0)
    window_random: int = doc_field(3, "random older keyframes added to the window (against forgetting)", ge=0)
    current_fraction: float = doc_field(
        0.5,
        "share of a keyframe's iterations that render the new keyframe itself; the rest cycle the window",
        ge=0,
        le=1,
    )
    plateau_window: int = doc_field(
        0,
        "a keyframe's optimisation stops early once the mean loss of its own last this-many renders "
        "improved by less than plateau_min_gain on the previous as many (0 = always the full count)",
        ge=0,
    )
    plateau_min_gain: float = doc_field(
        0.01, "relative loss improvement between two plateau windows below which the loss has plateaued",
        ge=0, lt=1,
    )
    refine_loss_weighted: bool = doc_field(
        False,
        "after one pass over every keyframe, the final refinement draws views with probability "
        "proportional to their last loss (the worst views get the most steps; False = round robin)",
    )
    # --- insertion ----------------------------------------------------------------------------
    downsample_ratio: int = doc_field(
        8, "paper r_d: one Gaussian is inserted per r_d uncovered pixels (uniform random subset)", ge=1
    )
    insert_alpha_threshold: float = doc_field(
        0.5, "a pixel whose rendered alpha is below this is uncovered and receives new Gaussians", gt=0, le=1
    )
    insert_depth_margin_rel: float = doc_field(
        0.1,
        "a pixel is also uncovered where the observed depth lies this fraction in front of the "
        "rendered (alpha-normalised) depth",
        ge=0,
    )
    depth_sigma_rel: float = doc_field(
        0.01, "depth noise model sigma_D = depth_sigma_rel * D used for the insertion jitter", ge=0
    )
    depth_jitter: float = doc_field(
        0.2, "new means are sampled along the ray from N(D, depth_jitter * sigma_D)", ge=0
    )
    fill_invalid_depth: bool = doc_field(
        True, "uncovered pixels without depth get Gaussians at N(mean D, invalid_depth_jitter * std D)"
    )
    invalid_depth_jitter: float = doc_field(
        0.5, "paper: 0.5 sigma around the mean depth for invalid pixels", ge=0
    )
    max_depth_m: float = doc_field(
        0.0, "observed depth beyond this is treated as invalid (0 = no limit)", ge=0
    )
    init_opacity: float = doc_field(0.9, "opacity of new Gaussians, in (0, 1)", gt=0, lt=1)
    init_scale_factor: float = doc_field(
        0.5,
        "initial isotropic scale = factor * sqrt(r_d) * pixel footprint (D / f) of the new Gaussian",
        gt=0,
    )
    init_flatness: float = doc_field(
        0.1,
        "where depth gives a surface normal, new Gaussians are flat: normal-axis scale = this * in-plane",
        gt=0,
        le=1,
    )
    # --- learning rates (paper table; positions as 3DGS) -------------------------------------------
    lr_position_init: float = doc_field(
        1.6e-4, "initial position learning rate, times the scene extent", ge=0
    )
    lr_position_final: float = doc_field(1.6e-6, "final position learning rate, times the scene extent", ge=0)
    lr_position_max_steps: int = doc_field(
        30000, "mapping iterations of the exponential position-lr decay", gt=0
    )
    lr_color: float = doc_field(
        2.5e-3, "learning rate of the SH degree-0 colour coefficients (paper l_feat)", ge=0
    )
    lr_semantic: float = doc_field(2.5e-3, "learning rate of the 3-channel semantic feature", ge=0)
    lr_opacity: float = doc_field(0.05, "learning rate of the opacity logits (paper l_opacity)", ge=0)
    lr_scale: float = doc_field(1e-3, "learning rate of the log-scales (paper l_scale)", ge=0)
    lr_rotation: float = doc_field(1e-3, "learning rate of the quaternions (paper l_rotat)", ge=0)
    scene_extent_m: float = doc_field(
        0.0,
        "scene extent scaling position lr and densification; 0 = estimated from the first keyframe depth",
        ge=0,
    )
    # --- loss -----------------------------------------------------------------------------------------
    lambda_depth: float = doc_field(0.1, "paper lambda_D: weight of the L1 depth term (metres)", ge=0)
    depth_loss_alpha_weighted: bool = doc_field(
        True, "compare the blended depth with alpha * observed depth (unbiased; False = the paper's plain L1)"
    )
    lambda_semantic: float = doc_field(0.1, "paper lambda_S: weight of the L1 semantic term", ge=0)
    lambda_line: float = doc_field(
        0.25, "paper lambda_l: extra weight of pixels on fused line segments", ge=0
    )
    line_width_px: int = doc_field(
        2, "cv2.line thickness of the line-segment mask at mapping resolution (2 draws a 3-pixel band)", ge=1
    )
    # --- densification and pruning (3DGS) -------------------------------------------------------------
    densify_every: int = doc_field(50, "iterations between densify/prune steps (0 = never densify)", ge=0)
    densify_grad_threshold: float = doc_field(
        2e-4,
        "mean screen-space gradient norm (NDC units, as 3DGS) above which a Gaussian is cloned or split",
        ge=0,
    )
    percent_dense: float = doc_field(
        0.01,
        "Gaussians larger than this fraction of the scene extent are split, smaller ones cloned",
        gt=0,
        lt=1,
    )
    densify_max_growth: float = doc_field(
        0.0,
        "one densification step adds at most this fraction of the map's size, the Gaussians with the "
        "largest gradients first (0 = no limit but max_gaussians)",
        ge=0,
    )
    max_gaussians: int = doc_field(
        2_000_000, "densification stops when the map holds this many Gaussians", gt=0
    )
    prune_opacity: float = doc_field(
        0.1,
        "before each insertion and the refinement, mature Gaussians below this opacity are removed "
        "(paper 0.6; 0.1 measured +1.3 dB full-resolution PSNR on icl_office_kt0, benchmarks/mapping.py)",
        ge=0,
    )
    prune_min_age_iters: int = doc_field(
        100,
        "a Gaussian is pruned by opacity only this many iterations after insertion or opacity reset",
        ge=0,
    )
    prune_max_scale_frac: float = doc_field(
        0.1, "Gaussians whose largest scale exceeds this fraction of the scene extent are removed", gt=0
    )
    prune_max_screen_px: float = doc_field(
        0.0, "Gaussians with a screen radius above this are removed at densification (0 = off)", ge=0
    )
    opacity_reset_every: int = doc_field(
        0,
        "final-refinement iterations between opacity resets while it densifies (0 = never); keyframe "
        "optimisation never resets: Gaussians outside its window would stay transparent",
        ge=0,
    )
    opacity_reset_value: float = doc_field(0.01, "opacity is clamped to at most this at a reset", gt=0, lt=1)
    # --- rendering ------------------------------------------------------------------------------------
    background: tuple[float, float, float] = doc_field(
        (0.0, 0.0, 0.0), "background colour RGB in [0, 1]", ge=0, le=1
    )
    backend: str = doc_field(
        "auto",
        "mgslam.render backend: auto, cpu, torch or gsplat",
        choices=("auto", "cpu", "torch", "gsplat"),
    )

    def __post_init__(self) -> None:
        validate_fields(self)


#: Named presets: ``paper`` is the paper's table (and its 0.6 pruning threshold); ``cpu`` the
#: 2-core-CPU setting that ``benchmarks/mapping.py`` and ``benchmarks/slam.py`` measure:
#: half-resolution keyframe optimisation, fewer iterations and a 600-step full-resolution
#: refinement (through ``mgslam run`` +0.9 dB on the synthetic room's training views and +0.7 dB
#: on aicl_livingroom1_micro over 300 steps, for 53 s and 45 s more), and a depth weight of 0.5
#: instead of the paper's 0.1 (``benchmarks/mapping.py --keyframes`` on the room's 34 mapped frames
#: at ground-truth poses: held-out views 32.9 -> 33.9 dB, training views 40.3 -> 40.1 dB; through
#: ``mgslam run``: depth L1 of the training views 0.53 -> 0.35 cm on icl_office_kt0 and
#: 0.95 -> 0.41 cm on aicl_livingroom1_micro, for 0.7 and 0.2 dB of training-view PSNR).
#:
#: The schedule levers (``benchmarks/mapping_schedule.py --frames 60 --width 160 --parallel 7``, the
#: room's first 60 frames at 160x120, load 20-32, each against main's schedule in the same run):
#: depth and labels at mapping resolution: keyframe images 0.5x, PSNR +0.1 dB (on by default);
#: ``plateau_window=8``: CPU 0.96x, PSNR +0.1 dB; ``refine_loss_weighted``: -0.7 dB (off);
#: ``densify_max_growth=0.05``: CPU 0.26x, 0.06x Gaussians, but -4.4 dB on training views (off).
MAPPING_PRESETS: dict[str, MappingConfig] = {
    "paper": replace(MappingConfig(), prune_opacity=0.6),
    "cpu": replace(MappingConfig(), resolution_scale=0.5, iters_per_keyframe=60, refine_iters=600,
                   lambda_depth=0.5),
}
