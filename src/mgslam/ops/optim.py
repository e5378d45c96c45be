"""Pose optimisation and local bundle adjustment with point and line residuals (native core).

Residual blocks (paper §III-A; "predicted minus observed", whitened by one information value
``1 / sigma^2`` per block, Huber on the block's chi2, rejected when chi2 exceeds its chi-square
threshold):

- point: ``(u, v) - obs`` in pixels; information ``1 / 1.2^(2 octave)``.
- point stereo coordinate (ORB-SLAM2 RGB-D), a separate 1-row block when the observed
  ``u_r >= 0``: ``u - bf / z - u_r``, same information.
- line 2D: for each projected 3D endpoint, its signed pixel distance to the observed image line
  ``l = p̄ × q̄`` normalised so that ``l0² + l1² = 1`` (2 rows).
- line 3D: for each endpoint ``x`` (camera frame), ``|(x - a) × (x - b)| / |a - b| + beta |x - own|``
  with ``a, b`` the observed segment's back-projected endpoints and ``own`` the one matching ``x``
  (the paper's ``e_3D + beta e_P``; metres; 2 rows).

The 2D blocks (point, line reprojection) decide whether an observation is an inlier; the
depth-based ones (stereo coordinate, 3D line) are gated on their own, so bad depth only drops
them (an observation without a 2D block is decided by its depth-based block).

The dense depth term (:class:`DepthProblem`, optional in :func:`optimize_pose`): point-to-plane
residuals ``n · (y - q)`` (metres) of source points sampled from the current frame's depth
pyramid against the vertex ``q`` and normal ``n`` maps of the nearest keyframes, associated
projectively at every evaluation (a target must lie within 3 gates of the point and its normal
agree with the point's to ``normal_cos``), information ``weight / (sigma_src² + sigma_tgt²)``, Huber on the
whitened residual, rejected beyond a gate (``gate_m`` at level 0, doubled per level); the first
``coarse_rounds`` rounds use the coarsest level. See csrc/optim/depth_term.h.

Poses are ``cam_from_world`` 4×4 float64 and are updated by a left-multiplied twist
``exp((rho, phi)) @ cam_from_world``. All arrays are float64 (the problems are small; sub-mm
accuracy needs double precision). The numpy ``*_reference`` functions are the tests' twins.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from mgslam.ops.native import core

#: 95% chi-square quantiles with 1 and 2 degrees of freedom.
CHI2_1DOF = 3.841
CHI2_2DOF = 5.991

#: Block kinds of :func:`linearize_block`.
KIND_POINT, KIND_LINE_2D, KIND_LINE_3D, KIND_POINT_DEPTH = 0, 1, 2, 3


def _to_native(settings, native):
    """Copies every field of a settings dataclass onto its native twin (ints stay ints)."""
    for f in dataclasses.fields(settings):
        value = getattr(settings, f.name)
        setattr(native, f.name, int(value) if isinstance(value, int) else float(value))
    return native


@dataclass(frozen=True)
class SolverSettings:
    """Camera and solver settings shared by :func:`optimize_pose` and :func:`local_bundle_adjustment`.

    Attributes:
        fx, fy, cx, cy: pinhole intrinsics, pixels.
        bf: RGB-D virtual stereo baseline times fx (pixels·metres); ``u_r = u - bf / z``.
        beta: weight of the endpoint distance e_P in the 3D line error.
        chi2_mono, chi2_depth, chi2_line: rejection thresholds of point reprojection, stereo
            coordinate and line blocks; their square roots are the Huber thresholds.
        min_depth_m: a block whose point is closer to the camera than this is invalid (outlier).
        rounds: outlier-rejection rounds; iterations: LM iterations per round; robust_rounds: the
            first rounds that use Huber (later ones are plain least squares on the inliers).
        num_threads: OpenMP threads of the bundle adjustment.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    bf: float = 40.0
    beta: float = 0.1
    chi2_mono: float = CHI2_2DOF
    chi2_depth: float = CHI2_1DOF
    chi2_line: float = CHI2_2DOF
    min_depth_m: float = 1e-3
    rounds: int = 4
    iterations: int = 10
    robust_rounds: int = 2
    num_threads: int = 1

    def native(self):
        return _to_native(self, core().OptimSettings())


@dataclass(frozen=True)
class DepthSettings:
    """Settings of the dense point-to-plane term (see the module docstring).

    Attributes:
        weight: scale of every residual's information ``1 / (sigma_src² + sigma_tgt²)``.
        gate_m: association and rejection gate at pyramid level 0 (doubles per level), metres.
        huber_delta: Huber threshold on the whitened residual.
        normal_cos: a target's normal must agree with the source point's to this cosine.
        coarse_rounds: rounds (of :class:`SolverSettings`) that use the coarsest level.
        num_threads: OpenMP threads of the accumulation.
    """

    weight: float = 1.0
    gate_m: float = 0.02
    huber_delta: float = 1.96
    normal_cos: float = 0.8
    coarse_rounds: int = 1
    num_threads: int = 1

    def native(self):
        return _to_native(self, core().DepthSettings())


@dataclass
class DepthProblem:
    """Sources and targets of the dense term.

    Attributes:
        points: N×3 float32 source points in the current camera frame (m); normals: N×3 unit.
        sigma: N float32 depth-noise sigma of each source point (m).
        level: N int32 pyramid level of each source point (0 = finest).
        vertex: K×H×W×3 float32 target vertex maps, each in its keyframe's camera frame; z <= 0 =
            no vertex. normal: K×H×W×3 float32 unit normals. target_sigma: K×H×W float32 (m).
        kf_from_world: K×4×4 float64 target poses; intrinsics: ``(fx, fy, cx, cy)`` of the maps.
    """

    points: np.ndarray
    normals: np.ndarray
    sigma: np.ndarray
    level: np.ndarray
    vertex: np.ndarray
    normal: np.ndarray
    target_sigma: np.ndarray
    kf_from_world: np.ndarray
    intrinsics: tuple[float, float, float, float]

    def arrays(self) -> tuple[np.ndarray, ...]:
        """The checked, contiguous arrays in the order of the native calls."""
        pts = np.ascontiguousarray(self.points, np.float32).reshape(-1, 3)
        n = pts.shape[0]
        normals = np.ascontiguousarray(self.normals, np.float32).reshape(-1, 3)
        sigma = np.ascontiguousarray(self.sigma, np.float32).reshape(-1)
        level = np.ascontiguousarray(self.level, np.int32).reshape(-1)
        if normals.shape[0] != n or sigma.shape[0] != n or level.shape[0] != n:
            raise ValueError("depth points, normals, sigma and level must have the same length")
        vertex = np.ascontiguousarray(self.vertex, np.float32)
        normal = np.ascontiguousarray(self.normal, np.float32)
        tsig = np.ascontiguousarray(self.target_sigma, np.float32)
        poses = np.ascontiguousarray(self.kf_from_world, np.float64).reshape(-1, 4, 4)
        if vertex.ndim != 4 or vertex.shape[3] != 3 or normal.shape != vertex.shape:
            raise ValueError(
                f"target vertex and normal maps must be K×H×W×3, got {vertex.shape}, {normal.shape}"
            )
        if tsig.shape != vertex.shape[:3] or poses.shape[0] != vertex.shape[0]:
            raise ValueError("target sigma must be K×H×W and there must be one kf_from_world per target")
        intr = np.asarray(self.intrinsics, np.float64).reshape(4)
        return pts, normals, sigma, level, vertex, normal, tsig, poses, intr


def empty_depth() -> DepthProblem:
    """A dense term with no sources and no targets (off)."""
    return DepthProblem(
        np.zeros((0, 3), np.float32),
        np.zeros((0, 3), np.float32),
        np.zeros(0, np.float32),
        np.zeros(0, np.int32),
        np.zeros((0, 1, 1, 3), np.float32),
        np.zeros((0, 1, 1, 3), np.float32),
        np.zeros((0, 1, 1), np.float32),
        np.zeros((0, 4, 4)),
        (1.0, 1.0, 0.0, 0.0),
    )


@dataclass(frozen=True)
class PosePrior:
    """A Gaussian prior on the pose of :func:`optimize_pose` (the motion model's prediction).

    Residual ``(rho, phi)``: the left twist ``log(cam_from_world @ inv(prior))`` (metres, radians),
    linearised with the identity Jacobian; cost ``e^T information e / 2``, not robust. It holds the
    directions the data leave undetermined and is left out of ``stats["min_eigenvalue"]``.

    Attributes:
        cam_from_world: 4×4 float64 prior pose.
        information: 6×6 float64 information of ``(rho, phi)`` (1/m², 1/rad²).
    """

    cam_from_world: np.ndarray
    information: np.ndarray

    @staticmethod
    def isotropic(cam_from_world: np.ndarray, sigma_m: float, sigma_rad: float) -> PosePrior:
        """A prior with independent sigmas: ``sigma_m`` per translation axis, ``sigma_rad`` per
        rotation axis."""
        info = np.diag([sigma_m**-2] * 3 + [sigma_rad**-2] * 3)
        return PosePrior(np.asarray(cam_from_world, np.float64), info)


@dataclass
class PointObservations:
    """Point correspondences of one frame (pose optimisation) or many (BA, with ``index``).

    Attributes:
        obs: P×3 ``(u, v, u_r)`` pixels; ``u_r < 0`` = no stereo coordinate.
        info: P information values ``1 / sigma²`` (0 = ignore the observation).
        index: P×2 int32 ``(pose, point)`` for bundle adjustment, ``None`` in pose optimisation.
    """

    obs: np.ndarray
    info: np.ndarray
    index: np.ndarray | None = None


@dataclass
class LineObservations:
    """Line observations: 2D image lines and/or back-projected 3D segments.

    Attributes:
        obs_2d: Q×3 normalised image lines (``l0² + l1² = 1``); a NaN row = no 2D block.
        info_2d: Q information values of the 2D block (1 / pixel²).
        obs_3d: Q×6 back-projected endpoints ``(a, b)`` in the camera frame, metres; NaN = no 3D block.
        info_3d: Q information values of the 3D block (1 / m²).
        index: Q×2 int32 ``(pose, line)`` for bundle adjustment, ``None`` in pose optimisation.
    """

    obs_2d: np.ndarray
    info_2d: np.ndarray
    obs_3d: np.ndarray
    info_3d: np.ndarray
    index: np.ndarray | None = None


@dataclass
class OptimResult:
    """What a solve returns: inlier flags per observation and solver statistics."""

    point_inlier: np.ndarray
    line_inlier: np.ndarray
    stats: dict = field(default_factory=dict)


def _f64(a, shape_tail: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        raise ValueError(f"{name} must have shape (N, {', '.join(map(str, shape_tail))}), got {arr.shape}")
    return arr


def _flags(use: np.ndarray | None, n: int, name: str) -> np.ndarray:
    if use is None:
        return np.ones(n, np.uint8)
    flags = np.ascontiguousarray(use, dtype=np.uint8)
    if flags.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {flags.shape}")
    return flags.copy()


def empty_points() -> PointObservations:
    return PointObservations(np.zeros((0, 3)), np.zeros(0), np.zeros((0, 2), np.int32))


def empty_lines() -> LineObservations:
    return LineObservations(
        np.zeros((0, 3)), np.zeros(0), np.zeros((0, 6)), np.zeros(0), np.zeros((0, 2), np.int32)
    )


def _check_points(p: PointObservations, n: int | None) -> tuple[np.ndarray, np.ndarray]:
    obs = _f64(p.obs, (3,), "point obs")
    info = np.ascontiguousarray(p.info, dtype=np.float64).reshape(-1)
    if info.shape[0] != obs.shape[0] or (n is not None and obs.shape[0] != n):
        raise ValueError("point obs, info and landmarks must have the same length")
    return obs, info


def _check_lines(q: LineObservations, n: int | None) -> tuple[np.ndarray, ...]:
    obs_2d = _f64(q.obs_2d, (3,), "line obs_2d")
    obs_3d = _f64(q.obs_3d, (6,), "line obs_3d")
    info_2d = np.ascontiguousarray(q.info_2d, dtype=np.float64).reshape(-1)
    info_3d = np.ascontiguousarray(q.info_3d, dtype=np.float64).reshape(-1)
    m = obs_2d.shape[0]
    if not (obs_3d.shape[0] == info_2d.shape[0] == info_3d.shape[0] == m) or (n is not None and m != n):
        raise ValueError("line obs_2d, obs_3d, info_2d, info_3d and landmarks must have the same length")
    return obs_2d, info_2d, obs_3d, info_3d


def optimize_pose(
    settings: SolverSettings,
    cam_from_world: np.ndarray,
    points_in_world: np.ndarray,
    points: PointObservations,
    lines_in_world: np.ndarray | None = None,
    lines: LineObservations | None = None,
    point_use: np.ndarray | None = None,
    line_use: np.ndarray | None = None,
    depth: DepthProblem | None = None,
    depth_settings: DepthSettings | None = None,
    prior: PosePrior | None = None,
) -> tuple[np.ndarray, OptimResult]:
    """Pose-only Levenberg-Marquardt with Huber loss and chi-square rejection rounds (native).

    Args:
        settings: camera and solver settings.
        cam_from_world: 4×4 initial pose.
        points_in_world: N×3 landmarks matched to ``points`` (N observations, no index).
        lines_in_world: M×6 line landmarks ``(P, Q)`` in the world frame matched to ``lines``.
        point_use, line_use: optional N / M flags, 0 = leave the observation out.
        depth: the dense point-to-plane term (None = off); depth_settings: its settings.
        prior: a Gaussian prior on the pose (None = off), see :class:`PosePrior`.

    Returns:
        ``(cam_from_world, result)``: the optimised 4×4 pose and inlier flags (bool, N and M; a
        line is an inlier when its 2D or its 3D block passes, each block being gated on its own).
        ``result.stats`` holds ``min_eigenvalue`` (smallest eigenvalue of the Gauss-Newton
        Hessian over the final inliers, twist in metres and radians: how well the pose is
        determined), ``depth_inliers`` and ``depth_points`` (dense term, level 0).
    """
    pose = np.ascontiguousarray(cam_from_world, dtype=np.float64).copy()
    if pose.shape != (4, 4):
        raise ValueError(f"cam_from_world must be 4×4, got {pose.shape}")
    pts = _f64(points_in_world, (3,), "points_in_world")
    obs, info = _check_points(points, pts.shape[0])
    if lines is None:
        lines, lines_in_world = empty_lines(), np.zeros((0, 6))
    lns = _f64(lines_in_world, (6,), "lines_in_world")
    obs_2d, info_2d, obs_3d, info_3d = _check_lines(lines, lns.shape[0])
    p_flags = _flags(point_use, pts.shape[0], "point_use")
    l_flags = _flags(line_use, lns.shape[0], "line_use")
    dense = (depth or empty_depth()).arrays()
    if prior is None:
        prior_pose, prior_info = np.zeros((0, 0)), np.zeros((0, 0))
    else:
        prior_pose = np.ascontiguousarray(prior.cam_from_world, dtype=np.float64)
        prior_info = np.ascontiguousarray(prior.information, dtype=np.float64)
        if prior_pose.shape != (4, 4) or prior_info.shape != (6, 6):
            shapes = f"{prior_pose.shape}, {prior_info.shape}"
            raise ValueError(f"the pose prior must be 4×4 with a 6×6 information, got {shapes}")
    stats = core().optimize_pose(
        settings.native(),
        pose,
        pts,
        obs,
        info,
        p_flags,
        lns,
        obs_2d,
        info_2d,
        obs_3d,
        info_3d,
        l_flags,
        (depth_settings or DepthSettings()).native(),
        *dense,
        prior_pose,
        prior_info,
    )
    return pose, OptimResult(p_flags.astype(bool), l_flags.astype(bool), dict(stats))


def local_bundle_adjustment(
    settings: SolverSettings,
    cams_from_world: np.ndarray,
    fixed: np.ndarray,
    points_in_world: np.ndarray,
    points: PointObservations,
    lines_in_world: np.ndarray | None = None,
    lines: LineObservations | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, OptimResult]:
    """Local bundle adjustment over poses, points and line endpoints (native, Schur complement).

    Args:
        cams_from_world: K×4×4 poses; ``fixed`` K flags (nonzero = held constant; fix at least one).
        points_in_world: N×3; ``points`` with ``index`` P×2 ``(pose, point)``.
        lines_in_world: L×6 endpoints ``(P, Q)``; ``lines`` with ``index`` Q×2 ``(pose, line)``.

    Returns:
        ``(cams_from_world, points_in_world, lines_in_world, result)``: new arrays (inputs are not
        modified) and per-observation inlier flags of the final round.
    """
    poses = np.ascontiguousarray(cams_from_world, dtype=np.float64).copy()
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"cams_from_world must be K×4×4, got {poses.shape}")
    fixed_flags = np.ascontiguousarray(fixed, dtype=np.uint8).reshape(-1)
    if fixed_flags.shape[0] != poses.shape[0]:
        raise ValueError("fixed must have one flag per pose")
    pts = _f64(points_in_world, (3,), "points_in_world").copy()
    obs, info = _check_points(points, None)
    pidx = np.ascontiguousarray(points.index, dtype=np.int32).reshape(-1, 2)
    if lines is None:
        lines, lines_in_world = empty_lines(), np.zeros((0, 6))
    lns = _f64(lines_in_world, (6,), "lines_in_world").copy()
    obs_2d, info_2d, obs_3d, info_3d = _check_lines(lines, None)
    lidx = np.ascontiguousarray(lines.index, dtype=np.int32).reshape(-1, 2)
    if pidx.shape[0] != obs.shape[0] or lidx.shape[0] != obs_2d.shape[0]:
        raise ValueError("every observation needs a (pose, landmark) index row")
    p_flags = np.ones(obs.shape[0], np.uint8)
    l_flags = np.ones(obs_2d.shape[0], np.uint8)
    stats = core().local_bundle_adjustment(
        settings.native(),
        poses,
        fixed_flags,
        pts,
        lns,
        pidx,
        obs,
        info,
        p_flags,
        lidx,
        obs_2d,
        info_2d,
        obs_3d,
        info_3d,
        l_flags,
    )
    return poses, pts, lns, OptimResult(p_flags.astype(bool), l_flags.astype(bool), dict(stats))


def linearize_block(
    settings: SolverSettings,
    kind: int,
    cam_from_world: np.ndarray,
    x0_in_world: np.ndarray,
    x1_in_world: np.ndarray,
    obs: np.ndarray,
    info: float = 1.0,
    robust: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """One residual block with its analytic Jacobians (native; for tests and diagnostics).

    Returns:
        ``(residual[:dim], j_pose dim×6, j_landmark dim×3, info)``: row ``r`` of ``j_landmark`` is
        with respect to ``x0`` for points and line row 0, ``x1`` for line row 1; ``info`` holds
        ``dim, valid, chi2, weight_info, cost``.
    """
    residual = np.zeros(3)
    j_pose = np.zeros((3, 6))
    j_lm = np.zeros((3, 3))
    out = dict(
        core().linearize_block(
            settings.native(),
            int(kind),
            np.ascontiguousarray(cam_from_world, dtype=np.float64),
            np.ascontiguousarray(x0_in_world, dtype=np.float64).reshape(3),
            np.ascontiguousarray(x1_in_world, dtype=np.float64).reshape(3),
            np.ascontiguousarray(obs, dtype=np.float64).reshape(-1),
            float(info),
            bool(robust),
            residual,
            j_pose,
            j_lm,
        )
    )
    d = out["dim"]
    return residual[:d], j_pose[:d], j_lm[:d], out


def depth_residuals(
    settings: DepthSettings, cam_from_world: np.ndarray, depth: DepthProblem, gate_m: float
) -> dict[str, np.ndarray]:
    """Point-to-plane residuals of every source point at one pose (native; tests, diagnostics).

    Returns:
        ``residual`` N (m), ``info`` N (1/m²), ``jacobian`` N×6 (d r / d twist of cam_from_world,
        left-multiplied, ``(rho, phi)``), ``target`` N (keyframe index, -1 = not associated) and
        ``inlier`` N bool (associated and ``|r| <= gate_m``).
    """
    arrays = depth.arrays()
    n = arrays[0].shape[0]
    out = {
        "residual": np.zeros(n),
        "info": np.zeros(n),
        "jacobian": np.zeros((n, 6)),
        "target": np.zeros(n, np.int32),
        "inlier": np.zeros(n, np.uint8),
    }
    core().depth_residuals(
        settings.native(),
        np.ascontiguousarray(cam_from_world, np.float64),
        *arrays,
        float(gate_m),
        out["residual"],
        out["info"],
        out["jacobian"],
        out["target"],
        out["inlier"],
    )
    out["inlier"] = out["inlier"].astype(bool)
    return out


def depth_residuals_reference(
    settings: DepthSettings, cam_from_world: np.ndarray, depth: DepthProblem, gate_m: float
) -> dict[str, np.ndarray]:
    """Numpy twin of :func:`depth_residuals` (tests only): the same association and residuals."""
    pts, src_normals, sigma, _, vertex, normal, tsig, poses, (fx, fy, cx, cy) = depth.arrays()
    R, t = cam_from_world[:3, :3], cam_from_world[:3, 3]
    n = len(pts)
    out = {
        "residual": np.zeros(n),
        "info": np.zeros(n),
        "jacobian": np.zeros((n, 6)),
        "target": np.full(n, -1, np.int32),
        "inlier": np.zeros(n, bool),
    }
    point_gate = 3.0 * gate_m
    _, h, w, _ = vertex.shape
    for i, p in enumerate(pts.astype(np.float64)):
        x_w = R.T @ (p - t)
        s_src = float(sigma[i])
        out["info"][i] = settings.weight / max(2 * s_src**2, 1e-12)
        for k, kf in enumerate(poses):
            y = kf[:3, :3] @ x_w + kf[:3, 3]
            if not y[2] > 1e-3:
                continue
            u = int(np.floor(fx * y[0] / y[2] + cx + 0.5))
            v = int(np.floor(fy * y[1] / y[2] + cy + 0.5))
            if not (0 <= u < w and 0 <= v < h) or not vertex[k, v, u, 2] > 0:
                continue
            diff = y - vertex[k, v, u].astype(np.float64)
            if diff @ diff > point_gate**2:
                continue
            nk = normal[k, v, u].astype(np.float64)
            n_c = R @ kf[:3, :3].T @ nk
            if n_c @ src_normals[i] < settings.normal_cos:
                continue
            r = float(nk @ diff)
            out["residual"][i] = r
            out["info"][i] = settings.weight / max(s_src**2 + float(tsig[k, v, u]) ** 2, 1e-12)
            out["jacobian"][i] = np.concatenate([-n_c, np.cross(n_c, p)])
            out["target"][i] = k
            out["inlier"][i] = abs(r) <= gate_m
            break
    return out


def search_by_projection(
    cam_from_world: np.ndarray,
    intrinsics: tuple[float, float, float, float],
    image_size: tuple[int, int],
    points_in_world: np.ndarray,
    landmark_descriptors: np.ndarray,
    keypoints_px: np.ndarray,
    keypoint_descriptors: np.ndarray,
    radius_px: float,
    *,
    landmark_octave: np.ndarray | None = None,
    keypoint_octave: np.ndarray | None = None,
    scale_factors: np.ndarray | None = None,
    octave_window: int = 1,
    max_hamming: int = 100,
    ratio: float = 0.8,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Matches 3D landmarks to the keypoints near their projections (native, grid + popcount).

    Args:
        cam_from_world: 4×4 predicted pose; intrinsics ``(fx, fy, cx, cy)``; image_size ``(w, h)``.
        points_in_world: N×3; landmark_descriptors: N×32 uint8.
        keypoints_px: K×2 level-0 pixels; keypoint_descriptors: K×32 uint8.
        radius_px: search radius, times ``scale_factors[landmark_octave]`` when octaves are given.
        landmark_octave: N predicted octaves (-1 = any); keypoint_octave: K; a candidate's octave
            must lie within ``octave_window`` of the landmark's.
        max_hamming, ratio: accept the best distance if ``<= max_hamming`` and ``< ratio`` times
            the second best near the same projection.

    Returns:
        ``(landmark_index, keypoint_index, distance)`` K' int32 arrays, each keypoint at most once
        (the smallest distance wins).
    """
    pts = _f64(points_in_world, (3,), "points_in_world")
    n = pts.shape[0]
    kp = np.ascontiguousarray(keypoints_px, dtype=np.float32).reshape(-1, 2)
    k = kp.shape[0]
    l_oct = (
        np.full(n, -1, np.int32)
        if landmark_octave is None
        else np.ascontiguousarray(landmark_octave, np.int32)
    )
    k_oct = (
        np.zeros(k, np.int32) if keypoint_octave is None else np.ascontiguousarray(keypoint_octave, np.int32)
    )
    scales = (
        np.ones(1, np.float32) if scale_factors is None else np.ascontiguousarray(scale_factors, np.float32)
    )
    match = np.empty(n, np.int32)
    distance = np.empty(n, np.int32)
    fx, fy, cx, cy = (float(v) for v in intrinsics)
    core().search_by_projection(
        np.ascontiguousarray(cam_from_world, dtype=np.float64),
        fx,
        fy,
        cx,
        cy,
        int(image_size[0]),
        int(image_size[1]),
        pts,
        np.ascontiguousarray(landmark_descriptors, np.uint8),
        l_oct,
        kp,
        k_oct,
        np.ascontiguousarray(keypoint_descriptors, np.uint8),
        scales,
        float(radius_px),
        int(octave_window),
        int(max_hamming),
        float(ratio),
        match,
        distance,
    )
    hit = np.flatnonzero(match >= 0).astype(np.int32)
    return hit, match[hit], distance[hit]


def search_by_projection_reference(
    cam_from_world,
    intrinsics,
    image_size,
    points_in_world,
    landmark_descriptors,
    keypoints_px,
    keypoint_descriptors,
    radius_px,
    *,
    landmark_octave=None,
    keypoint_octave=None,
    scale_factors=None,
    octave_window=1,
    max_hamming=100,
    ratio=0.8,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Brute-force numpy twin of :func:`search_by_projection` (tests only).

    Like the native op it refuses a radius that is not a finite number >= 0 and caps the search
    radius at ``w + h`` (which covers the image from any projection inside it).
    """
    if not (np.isfinite(radius_px) and radius_px >= 0):
        raise ValueError(f"search_by_projection: radius_px must be finite and >= 0, got {radius_px}")
    fx, fy, cx, cy = intrinsics
    w, h = image_size
    x = np.asarray(points_in_world, np.float64) @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    kp = np.asarray(keypoints_px, np.float32).astype(np.float64)
    bits = np.unpackbits(np.asarray(landmark_descriptors, np.uint8), axis=1).astype(np.int32)
    kbits = np.unpackbits(np.asarray(keypoint_descriptors, np.uint8), axis=1).astype(np.int32)
    dist = (bits[:, None, :] != kbits[None, :, :]).sum(axis=2)
    best = {}
    for j in range(len(x)):
        if x[j, 2] <= 0:
            continue
        u, v = fx * x[j, 0] / x[j, 2] + cx, fy * x[j, 1] / x[j, 2] + cy
        if not (0 <= u <= w - 1 and 0 <= v <= h - 1):
            continue
        r = radius_px
        oct_j = -1 if landmark_octave is None else int(landmark_octave[j])
        if oct_j >= 0 and scale_factors is not None:
            r *= float(np.float32(scale_factors[min(oct_j, len(scale_factors) - 1)]))
        r = min(r, float(w + h))
        near = ((kp[:, 0] - u) ** 2 + (kp[:, 1] - v) ** 2) <= r * r
        if oct_j >= 0 and keypoint_octave is not None:
            near &= np.abs(np.asarray(keypoint_octave) - oct_j) <= octave_window
        cand = np.flatnonzero(near)
        if len(cand) == 0:
            continue
        d = dist[j, cand]
        order = np.argsort(d, kind="stable")
        b = int(d[order[0]])
        second = int(d[order[1]]) if len(cand) > 1 else None
        if b > max_hamming or (second is not None and not b < ratio * second):
            continue
        i = int(cand[order[0]])
        if i not in best or b < best[i][1] or (b == best[i][1] and j < best[i][0]):
            best[i] = (j, b)
    rows = sorted((j, i, d) for i, (j, d) in best.items())
    out = np.array(rows, np.int32).reshape(-1, 3)
    return out[:, 0], out[:, 1], out[:, 2]


# ---- helpers shared by callers -------------------------------------------------------------------


def image_lines(p_px: np.ndarray, q_px: np.ndarray) -> np.ndarray:
    """Normalised image lines through segment endpoints: N×3 ``p̄ × q̄`` scaled to ``l0² + l1² = 1``.

    Args:
        p_px, q_px: N×2 endpoints in pixels.
    """
    p = np.concatenate([np.asarray(p_px, np.float64).reshape(-1, 2), np.ones((len(p_px), 1))], axis=1)
    q = np.concatenate([np.asarray(q_px, np.float64).reshape(-1, 2), np.ones((len(q_px), 1))], axis=1)
    line = np.cross(p, q)
    norm = np.linalg.norm(line[:, :2], axis=1, keepdims=True)
    return line / np.where(norm > 0, norm, 1.0)


# ---- numpy twins (tests only) ------------------------------------------------------------------------


def _to_cam(cam_from_world: np.ndarray, x_in_world: np.ndarray) -> np.ndarray:
    return cam_from_world[:3, :3] @ np.asarray(x_in_world, np.float64) + cam_from_world[:3, 3]


def point_residual_reference(settings: SolverSettings, cam_from_world, x_in_world, obs) -> np.ndarray:
    """Twin of the point block: ``(u, v) - obs[:2]``."""
    x = _to_cam(cam_from_world, x_in_world)
    u = settings.fx * x[0] / x[2] + settings.cx
    v = settings.fy * x[1] / x[2] + settings.cy
    return np.array([u - obs[0], v - obs[1]])


def point_depth_residual_reference(settings: SolverSettings, cam_from_world, x_in_world, obs) -> np.ndarray:
    """Twin of the stereo-coordinate block: ``u - bf / z - obs[2]`` (1 value)."""
    x = _to_cam(cam_from_world, x_in_world)
    return np.array([settings.fx * x[0] / x[2] + settings.cx - settings.bf / x[2] - obs[2]])


def line2d_residual_reference(
    settings: SolverSettings, cam_from_world, p_in_world, q_in_world, line
) -> np.ndarray:
    """Twin of the 2D line block: the pixel distances of the projected endpoints to ``line``."""
    out = []
    for x_w in (p_in_world, q_in_world):
        x = _to_cam(cam_from_world, x_w)
        uv1 = np.array(
            [settings.fx * x[0] / x[2] + settings.cx, settings.fy * x[1] / x[2] + settings.cy, 1.0]
        )
        out.append(float(np.dot(line, uv1)))
    return np.array(out)


def line3d_residual_reference(
    settings: SolverSettings, cam_from_world, p_in_world, q_in_world, obs
) -> np.ndarray:
    """Twin of the 3D line block: ``e_3D + beta e_P`` per endpoint (metres)."""
    a, b = np.asarray(obs[:3], np.float64), np.asarray(obs[3:6], np.float64)
    out = []
    for x_w, own in ((p_in_world, a), (q_in_world, b)):
        x = _to_cam(cam_from_world, x_w)
        e3d = np.linalg.norm(np.cross(x - a, x - b)) / np.linalg.norm(a - b)
        out.append(e3d + settings.beta * np.linalg.norm(x - own))
    return np.array(out)
