"""The evaluation protocol that DESIGN.md pins; every report prints it beside its numbers.

The constants here are the protocol: evaluation code takes its defaults from them, and
:func:`trajectory_protocol_line` says so when a run departs from them (Sim(3), another ``max_dt``).
"""

from __future__ import annotations

#: Largest estimate/ground-truth timestamp difference for an association, seconds.
ATE_MAX_DT_S = 0.02
#: Rendering metrics use every N-th frame of the sequence.
RENDER_EVERY_N_FRAMES = 5
#: SSIM window: Gaussian, size × size pixels, standard deviation in pixels (as 3DGS).
SSIM_WINDOW_SIZE = 11
SSIM_SIGMA_PX = 1.5
#: Completion / mesh metrics (NICE-SLAM definitions): points sampled per mesh, threshold (m).
MESH_SAMPLES = 200_000
MESH_THRESHOLD_M = 0.05

_SSIM_WINDOW = f"Gaussian window {SSIM_WINDOW_SIZE}x{SSIM_WINDOW_SIZE}, sigma {SSIM_SIGMA_PX} px, as 3DGS"

EVALUATION_PROTOCOL = f"""\
mgslam evaluation protocol
- ATE: RMSE of translations after SE(3) Umeyama alignment (no scale for RGB-D), all frames,
  estimate and ground-truth timestamps associated one-to-one within {ATE_MAX_DT_S} s; the
  keyframe-only ATE (keyframes aligned on their own) is reported beside it.
- RPE: translation (m) and rotation (deg) error of relative poses over a fixed number of frames
  or metres of ground-truth path, after the same alignment.
- Rendering: PSNR and SSIM ({_SSIM_WINDOW})
  on valid pixels of every {RENDER_EVERY_N_FRAMES}th frame, for training views and for non-keyframes;
  depth L1 in cm of the expected rendered depth (blend / alpha) on pixels valid in both depths (and
  against the true surface where the data set has its scene mesh); LPIPS only when its weights are
  installed locally.
- Held-out views (synthetic data): scored at the ground-truth pose moved into the estimate's frame
  by the ATE alignment, and after localising that pose against the frozen map (6-DoF pose only,
  colour + depth L1); both are reported, with the mean pose correction.
- Completion and mesh: NICE-SLAM definitions ({MESH_SAMPLES} samples; accuracy, completion,
  completion ratio < {MESH_THRESHOLD_M * 100:g} cm), F-score at {MESH_THRESHOLD_M * 100:g} cm.
"""


def trajectory_protocol_line(*, with_scale: bool, max_dt_s: float) -> str:
    """One line stating the trajectory protocol used, and how it departs from the pinned one."""
    alignment = (
        "Sim(3) Umeyama alignment (with scale)" if with_scale else "SE(3) Umeyama alignment (no scale)"
    )
    line = (
        f"protocol: ATE = translation RMSE after {alignment}, all frames, association within {max_dt_s:g} s"
    )
    departures = []
    if with_scale:
        departures.append("Sim(3) instead of SE(3)")
    if abs(max_dt_s - ATE_MAX_DT_S) > 1e-12:
        departures.append(f"max_dt {max_dt_s:g} s instead of {ATE_MAX_DT_S:g} s")
    if departures:
        line += " [departs from the pinned protocol: " + ", ".join(departures) + "]"
    return line


def rendering_protocol_line() -> str:
    """One line stating the rendering protocol (PSNR, SSIM, depth L1, LPIPS)."""
    return (
        f"protocol: PSNR and SSIM ({_SSIM_WINDOW}) on valid pixels, every {RENDER_EVERY_N_FRAMES}th frame, "
        "training views and non-keyframes; "
        "depth L1 (cm) of the expected depth on pixels valid in both; "
        "LPIPS only with locally installed weights"
    )
