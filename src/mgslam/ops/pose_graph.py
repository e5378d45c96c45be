"""SE(3) pose-graph optimisation (loop closure's essential graph): native LM and its numpy twin.

Nodes are ``world_from_cam`` 4×4 poses ``T_i``, perturbed on the right, ``T_i <- T_i exp(δ_i)``
with twists ``(rho, phi)`` (translation first, as :func:`mgslam.geometry.exp_se3`). An edge
``(i, j)`` measures ``i_from_j = Z_ij`` (the pose of node j in node i's frame, e.g. taken from the
poses before a loop correction, or the loop's verified transform); its residual is

    e_ij = log(Z_ij^-1 T_i^-1 T_j)              (6-vector: metres, radians)

with exact Jacobians ``∂e/∂δ_j = J_r^-1(e)`` and ``∂e/∂δ_i = -J_r^-1(e) Ad(T_j^-1 T_i)``
(``J_r`` the SE(3) right Jacobian, Barfoot's closed form). The cost ``1/2 Σ e^T Ω e`` (Ω the
edge's 6×6 information) is minimised by Levenberg–Marquardt over the free nodes (Marquardt
damping of the diagonal, sparse LDLᵀ in the native core; the fixed nodes hold the gauge).

Solver choice: our own LM on Eigen's sparse Cholesky rather than Ceres or g2o: the problem is
one residual type with a closed-form Jacobian, Eigen is already a build dependency (no new system
package, no binding to maintain), and 1000 nodes solve in milliseconds (benchmarks/loop.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.config.loop import PoseGraphConfig
from mgslam.geometry import exp_se3, invert, log_se3
from mgslam.ops.native import core


@dataclass(frozen=True)
class PoseGraphStats:
    """What :func:`optimize_pose_graph` did: LM iterations, cost before and after, convergence."""

    iterations: int
    initial_cost: float
    final_cost: float
    converged: bool


def _inputs(world_from_cam, fixed, edges, i_from_j, information):
    poses = np.array(world_from_cam, dtype=np.float64, order="C", copy=True).reshape(-1, 4, 4)
    n = poses.shape[0]
    fixed = np.ascontiguousarray(fixed, dtype=np.uint8).reshape(-1)
    edges = np.ascontiguousarray(edges, dtype=np.int32).reshape(-1, 2)
    z = np.ascontiguousarray(i_from_j, dtype=np.float64).reshape(-1, 4, 4)
    m = edges.shape[0]
    info = np.ascontiguousarray(information, dtype=np.float64)
    if info.ndim == 1 and info.size == m:
        info = np.ascontiguousarray(info[:, None, None] * np.eye(6))
    info = info.reshape(-1, 6, 6)
    if fixed.shape[0] != n or z.shape[0] != m or info.shape[0] != m:
        raise ValueError(
            f"pose graph: {n} poses need {n} fixed flags, {m} edges need {m} measurements and {m} "
            f"information matrices; got {fixed.shape[0]}, {z.shape[0]}, {info.shape[0]}"
        )
    if n and not fixed.any():
        raise ValueError("pose graph: at least one node must be fixed (it holds the gauge)")
    if m and (edges.min() < 0 or edges.max() >= n or np.any(edges[:, 0] == edges[:, 1])):
        raise ValueError("pose graph: an edge joins a missing node or a node to itself")
    if not (np.isfinite(poses).all() and np.isfinite(z).all() and np.isfinite(info).all()):
        raise ValueError("pose graph: poses, measurements or information are not finite")
    return poses, fixed, edges, z, info


def optimize_pose_graph(
    world_from_cam: np.ndarray,
    fixed: np.ndarray,
    edges: np.ndarray,
    i_from_j: np.ndarray,
    information: np.ndarray,
    settings: PoseGraphConfig | None = None,
) -> tuple[np.ndarray, PoseGraphStats]:
    """Optimises an SE(3) pose graph (native core; the GIL is released).

    Args:
        world_from_cam: N×4×4 initial node poses.
        fixed: N bool, nodes that do not move (at least one).
        edges: E×2 int node indices ``(i, j)``.
        i_from_j: E×4×4 measured relative poses ``Z_ij``.
        information: E×6×6 information matrices (twist order rho, phi), or E scalars (times I).
        settings: LM settings (default: :class:`PoseGraphConfig`).

    Returns:
        ``(world_from_cam, stats)``: the optimised N×4×4 poses (a new array) and the statistics.

    Raises:
        ValueError: shapes that do not fit, no fixed node, an edge to a missing node, NaNs.
    """
    poses, fixed_u8, edges_i, z, info = _inputs(world_from_cam, fixed, edges, i_from_j, information)
    s = settings or PoseGraphConfig()
    out = core().optimize_pose_graph(
        poses, fixed_u8, edges_i, z, info, int(s.iterations), float(s.initial_lambda),
        float(s.function_tolerance), float(s.step_tolerance),
    )  # fmt: skip
    return poses, PoseGraphStats(
        int(out["iterations"]), float(out["initial_cost"]), float(out["final_cost"]), bool(out["converged"])
    )


def pose_graph_edge(
    world_from_i: np.ndarray, world_from_j: np.ndarray, i_from_j: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Native residual (6) of one edge and its 6×6 Jacobians with respect to ``δ_i`` and ``δ_j``."""
    residual, j_i, j_j = np.zeros(6), np.zeros((6, 6)), np.zeros((6, 6))
    core().pose_graph_edge(
        *(np.ascontiguousarray(a, np.float64) for a in (world_from_i, world_from_j, i_from_j)),
        residual,
        j_i,
        j_j,
    )
    return residual, j_i, j_j


# ---------------------------------------------------------------- numpy twin (tests only)


def _hat(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _so3_left_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    th = np.linalg.norm(phi)
    W = _hat(phi)
    if th < 1e-6:
        return np.eye(3) - 0.5 * W + W @ W / 12.0
    return np.eye(3) - 0.5 * W + (1.0 / th**2 - (1.0 + np.cos(th)) / (2.0 * th * np.sin(th))) * W @ W


def _q_matrix(rho: np.ndarray, phi: np.ndarray) -> np.ndarray:
    th = np.linalg.norm(phi)
    P, R = _hat(phi), _hat(rho)
    if th < 1e-4:
        c1, c2, c3 = 1 / 6 - th**2 / 120, 1 / 24 - th**2 / 720, 1 / 120 - th**2 / 2520
    else:
        s, c = np.sin(th), np.cos(th)
        c1 = (th - s) / th**3
        c2 = (th**2 + 2 * c - 2) / (2 * th**4)
        c3 = (2 * th - 3 * s + th * c) / (2 * th**5)
    PRP = P @ R @ P
    return (
        0.5 * R
        + c1 * (P @ R + R @ P + PRP)
        + c2 * (P @ P @ R + R @ P @ P - 3 * PRP)
        + c3 * (PRP @ P + P @ PRP)
    )


def se3_right_jacobian_inverse(xi: np.ndarray) -> np.ndarray:
    """``J_r^-1(ξ)`` of SE(3) for a twist ``(rho, phi)`` (numpy; ``J_r(ξ) = J_l(-ξ)``)."""
    rho, phi = -np.asarray(xi[:3], np.float64), -np.asarray(xi[3:], np.float64)
    j_inv = _so3_left_jacobian_inverse(phi)
    out = np.zeros((6, 6))
    out[:3, :3] = out[3:, 3:] = j_inv
    out[:3, 3:] = -j_inv @ _q_matrix(rho, phi) @ j_inv
    return out


def _adjoint(T: np.ndarray) -> np.ndarray:
    out = np.zeros((6, 6))
    out[:3, :3] = out[3:, 3:] = T[:3, :3]
    out[:3, 3:] = _hat(T[:3, 3]) @ T[:3, :3]
    return out


def pose_graph_edge_reference(
    world_from_i: np.ndarray, world_from_j: np.ndarray, i_from_j: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Numpy twin of :func:`pose_graph_edge`."""
    i_from_j_now = invert(world_from_i) @ world_from_j
    e = log_se3(invert(i_from_j) @ i_from_j_now)
    jr_inv = se3_right_jacobian_inverse(e)
    return e, -jr_inv @ _adjoint(invert(i_from_j_now)), jr_inv


def pose_graph_cost_reference(poses, edges, i_from_j, information) -> float:
    """``1/2 Σ e^T Ω e`` over the edges (numpy)."""
    cost = 0.0
    for (i, j), z, omega in zip(edges, i_from_j, information, strict=True):
        e = log_se3(invert(z) @ invert(poses[i]) @ poses[j])
        cost += 0.5 * float(e @ omega @ e)
    return cost


def optimize_pose_graph_reference(
    world_from_cam, fixed, edges, i_from_j, information, settings: PoseGraphConfig | None = None
) -> tuple[np.ndarray, PoseGraphStats]:
    """Numpy twin of :func:`optimize_pose_graph` (dense normal equations; small graphs only)."""
    settings = settings or PoseGraphConfig()
    poses, fixed_u8, edges_i, z, info = _inputs(world_from_cam, fixed, edges, i_from_j, information)
    free = np.flatnonzero(fixed_u8 == 0)
    var = np.full(poses.shape[0], -1)
    var[free] = np.arange(free.size)
    dim = 6 * free.size
    cost = initial = pose_graph_cost_reference(poses, edges_i, z, info)
    lam = settings.initial_lambda
    iterations, converged = 0, free.size == 0 or edges_i.shape[0] == 0
    while not converged and iterations < settings.iterations:
        H, g = np.zeros((dim, dim)), np.zeros(dim)
        for (i, j), zij, omega in zip(edges_i, z, info, strict=True):
            e, ji, jj = pose_graph_edge_reference(poses[i], poses[j], zij)
            blocks = [(var[i], ji), (var[j], jj)]
            for va, ja in blocks:
                if va < 0:
                    continue
                g[6 * va : 6 * va + 6] += ja.T @ omega @ e
                for vb, jb in blocks:
                    if vb >= 0:
                        H[6 * va : 6 * va + 6, 6 * vb : 6 * vb + 6] += ja.T @ omega @ jb
        if np.abs(g).max() < 1e-14:
            converged = True
            break
        iterations += 1
        accepted = False
        for _ in range(10):
            dx = np.linalg.solve(H + np.diag(lam * (np.diag(H) + 1e-9)), -g)
            trial = poses.copy()
            for node in free:
                trial[node] = poses[node] @ exp_se3(dx[6 * var[node] : 6 * var[node] + 6])
            new_cost = pose_graph_cost_reference(trial, edges_i, z, info)
            if np.isfinite(new_cost) and new_cost < cost:
                decrease = (cost - new_cost) / max(cost, 1e-300)
                poses, cost, lam, accepted = trial, new_cost, max(lam / 3.0, 1e-12), True
                converged = (
                    decrease < settings.function_tolerance or np.linalg.norm(dx) < settings.step_tolerance
                )
                break
            lam *= 4.0
            if np.linalg.norm(dx) < settings.step_tolerance:
                break
        if not accepted:
            converged = True
    return poses, PoseGraphStats(iterations, initial, cost, bool(converged))
