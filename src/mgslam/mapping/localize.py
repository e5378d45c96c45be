"""Localisation of one RGB-D frame against a frozen Gaussian map (photometric + depth pose refinement).

Starting from a pose guess, Adam moves only the 6-DoF camera pose (the twist ``pose_delta`` of
:func:`mgslam.render.render`, left-multiplied on ``cam_from_world``) so that the map rendered there
matches the frame: colour L1 plus ``lambda_depth`` times the alpha-weighted depth L1 (metres) of the
mapping loss (:func:`mgslam.mapping.losses.mapping_loss`). The map itself is not changed.

Evaluation uses it for views the run never tracked (the synthetic held-out views): their
ground-truth pose, moved into the estimate's frame by the global ATE alignment, is off by about the
ATE (centimetres, tenths of a degree), which shifts a render by pixels. Localising the view first
is the test-time pose optimisation of pose-free novel-view-synthesis evaluation (BARF, NoPe-NeRF):
it scores the map, not the residual of the global alignment.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from mgslam.config.mapping import MappingConfig
from mgslam.geometry import invert
from mgslam.mapping.losses import KeyframeTargets, mapping_loss
from mgslam.render import GaussianParams, render
from mgslam.render.pose import exp_se3_torch
from mgslam.types import Camera

#: Defaults of :func:`localize_frame` (evaluation records them in its protocol line).
LOCALIZE_ITERS = 50
LOCALIZE_LAMBDA_DEPTH = 1.0
LOCALIZE_LR = 1e-3


@dataclass(frozen=True)
class LocalizedPose:
    """Result of :func:`localize_frame`.

    Attributes:
        world_from_cam: 4×4 float64 refined pose, metres.
        correction_m: distance between the guessed and the refined camera centres, metres.
        correction_deg: rotation angle between the guessed and the refined orientations, degrees.
        loss_start, loss_end: the loss at the guess and at the returned pose (the lowest one seen).
    """

    world_from_cam: np.ndarray
    correction_m: float
    correction_deg: float
    loss_start: float
    loss_end: float


def localize_frame(
    gaussians: GaussianParams,
    camera: Camera,
    guess_world_from_cam: np.ndarray,
    rgb: np.ndarray,
    depth_m: np.ndarray,
    *,
    iters: int = LOCALIZE_ITERS,
    lambda_depth: float = LOCALIZE_LAMBDA_DEPTH,
    lr: float = LOCALIZE_LR,
    background: tuple[float, float, float] | None = None,
    backend: str = "auto",
) -> LocalizedPose:
    """Refines ``guess_world_from_cam`` so the frozen map rendered there matches the frame; returns
    the pose of the lowest loss seen over the ``iters`` steps (never worse than the guess).

    The optimisation runs at the frame's own resolution: on resized images the render and the
    area-averaged target differ even at the true pose, which biased the pose (an exact map's view
    moved by 1.6 cm at half resolution).

    Args:
        gaussians: the map (not modified; no gradient reaches it).
        camera: intrinsics of ``rgb`` / ``depth_m`` (and the size the map is rendered at).
        guess_world_from_cam: 4×4 starting pose, metres; must be within a few centimetres and a
            degree or so of the truth (Adam moves at most about ``lr`` per step and twist unit).
        rgb: H×W×3 uint8 captured colour.
        depth_m: H×W float32 captured depth, metres, 0 = invalid (no depth term there).
        iters: Adam steps (0 returns the guess).
        lambda_depth: weight of the depth L1 (metres) beside the colour L1.
        lr: Adam learning rate of the twist ``(rho [m], phi [rad])``.
        background: RGB in 0..1 the map is rendered on.
        backend: :func:`mgslam.render.render` backend.
    """
    if rgb.shape[:2] != (camera.height, camera.width) or depth_m.shape != rgb.shape[:2]:
        raise ValueError(
            f"localize_frame: colour {rgb.shape[:2]} and depth {depth_m.shape} must both be the "
            f"camera's {camera.height}x{camera.width}"
        )
    guess = np.asarray(guess_world_from_cam, dtype=np.float64)
    target = KeyframeTargets(rgb=torch.from_numpy(rgb).float() / 255.0,
                             depth_m=torch.from_numpy(np.asarray(depth_m, np.float32)))
    config = replace(MappingConfig(), lambda_depth=lambda_depth, lambda_semantic=0.0)
    g = gaussians
    frozen = GaussianParams(g.means.detach(), g.log_scales.detach(), g.quats_xyzw.detach(),
                            g.opacity_logits.detach(), g.colors.detach())
    delta = torch.zeros(6, requires_grad=True)
    optimiser = torch.optim.Adam([delta], lr=lr)
    loss_start = best_loss = float("nan")
    best_delta = torch.zeros(6)
    for step in range(iters):
        out = render(frozen, camera, guess, pose_delta=delta, background=background, backend=backend)
        loss, _ = mapping_loss(out, target, config)
        value = float(loss.detach())
        if step == 0:
            loss_start = best_loss = value
        elif value < best_loss:
            best_loss, best_delta = value, delta.detach().clone()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    with torch.no_grad():
        cam_from_world = exp_se3_torch(best_delta.double()).numpy() @ invert(guess)
    refined = invert(cam_from_world)
    angle = float(np.degrees(Rotation.from_matrix(guess[:3, :3].T @ refined[:3, :3]).magnitude()))
    return LocalizedPose(
        world_from_cam=refined,
        correction_m=float(np.linalg.norm(refined[:3, 3] - guess[:3, 3])),
        correction_deg=angle,
        loss_start=loss_start,
        loss_end=best_loss,
    )
