"""The Gaussian map: per-Gaussian torch parameters, their Adam optimiser and anchor keyframes.

Each Gaussian has a mean (world, metres), log-scales, an xyzw quaternion (unnormalised), an
opacity logit, SH degree-0 colour coefficients (``rgb = 0.5 + C0 * sh_dc``, as the 3DGS PLY
stores them) and a semantic feature, plus the id of the keyframe that inserted it (its anchor:
a pose update of that keyframe moves it rigidly). Rows are added and removed together with their
Adam moments, as 3D Gaussian Splatting does when it densifies and prunes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from mgslam.geometry import matrix_to_quat_xyzw
from mgslam.io.ply_gaussians import SH_C0, GaussianArrays

#: Parameter name → number of columns (``semantics`` uses the map's semantic width).
_WIDTHS = {"means": 3, "log_scales": 3, "quats_xyzw": 4, "opacity_logits": 0, "sh_dc": 3, "semantics": -1}
PARAM_NAMES = tuple(_WIDTHS)


@dataclass(frozen=True)
class LearningRates:
    """Adam learning rates per parameter; positions scale with the scene extent and decay (3DGS).

    ``position_init`` and ``position_final`` are multiplied by the scene extent; the position rate
    decays exponentially from one to the other over ``position_max_steps`` optimiser steps.
    """

    position_init: float = 1.6e-4
    position_final: float = 1.6e-6
    position_max_steps: int = 30000
    color: float = 2.5e-3
    semantic: float = 2.5e-3
    opacity: float = 0.05
    scale: float = 1e-3
    rotation: float = 1e-3

    def position(self, step: int, scene_extent_m: float) -> float:
        """Position learning rate at optimiser step ``step`` (metres per unit Adam step)."""
        t = min(max(step / self.position_max_steps, 0.0), 1.0)
        if self.position_init <= 0 or self.position_final <= 0:
            return self.position_init * (1 - t) * scene_extent_m
        log_lr = (1 - t) * math.log(self.position_init) + t * math.log(self.position_final)
        return math.exp(log_lr) * scene_extent_m


def quat_multiply_xyzw(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of xyzw quaternions (broadcasting ``…×4``, float64)."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, np.float64), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, np.float64), -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


class GaussianMap:
    """N Gaussians as ``torch.nn.Parameter`` rows with one Adam optimiser.

    Attributes (all N rows, float32 unless noted): ``means`` N×3, ``log_scales`` N×3,
    ``quats_xyzw`` N×4, ``opacity_logits`` N, ``sh_dc`` N×3, ``semantics`` N×F; ``anchor_kf`` N int64
    (not optimised); ``birth_iter`` N int64, the optimiser step at which each Gaussian was inserted
    or its opacity last reset (pruning spares young Gaussians).

    Args:
        learning_rates: Adam rates per parameter.
        scene_extent_m: scene size that scales the position learning rate and densification.
        semantic_dim: width F of the semantic feature.
        device: torch device of every tensor.
    """

    def __init__(self, learning_rates: LearningRates, scene_extent_m: float, semantic_dim: int = 3,
                 device: str | torch.device = "cpu") -> None:
        if not scene_extent_m > 0:
            raise ValueError(f"scene_extent_m must be positive, got {scene_extent_m}")
        self.learning_rates = learning_rates
        self.scene_extent_m = float(scene_extent_m)
        self.semantic_dim = int(semantic_dim)
        self.device = torch.device(device)
        self.step_count = 0
        self.anchor_kf = torch.empty(0, dtype=torch.int64, device=self.device)
        self.birth_iter = torch.empty(0, dtype=torch.int64, device=self.device)
        self._params = {name: torch.nn.Parameter(self._empty(name)) for name in PARAM_NAMES}
        rates = {"means": learning_rates.position(0, self.scene_extent_m), "log_scales": learning_rates.scale,
                 "quats_xyzw": learning_rates.rotation, "opacity_logits": learning_rates.opacity,
                 "sh_dc": learning_rates.color, "semantics": learning_rates.semantic}
        self.optimizer = torch.optim.Adam(
            [{"params": [self._params[name]], "lr": rates[name], "name": name} for name in PARAM_NAMES],
            eps=1e-15,
        )

    # ----------------------------------------------------------------------------- access
    def _width(self, name: str) -> int:
        width = _WIDTHS[name]
        return self.semantic_dim if width < 0 else width

    def _empty(self, name: str, n: int = 0) -> torch.Tensor:
        width = self._width(name)
        shape = (n,) if width == 0 else (n, width)
        return torch.zeros(shape, dtype=torch.float32, device=self.device)

    def __len__(self) -> int:
        return int(self._params["means"].shape[0])

    def __getattr__(self, name: str) -> torch.nn.Parameter:
        params = self.__dict__.get("_params")
        if params is not None and name in params:
            return params[name]
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")

    def parameters(self) -> dict[str, torch.nn.Parameter]:
        """The optimised tensors by name (the live parameters, not copies)."""
        return dict(self._params)

    def colors(self) -> torch.Tensor:
        """N×3 RGB in [0, 1] of the SH degree-0 coefficients (differentiable, clamped as 3DGS)."""
        return (self._params["sh_dc"] * SH_C0 + 0.5).clamp(0.0, 1.0)

    def opacities(self) -> torch.Tensor:
        """N opacities in (0, 1) (differentiable)."""
        return torch.sigmoid(self._params["opacity_logits"])

    def nbytes(self, *, with_optimizer: bool = False) -> int:
        """Bytes held by the map's tensors (with the two Adam moments per parameter if asked)."""
        total = sum(p.numel() * p.element_size() for p in self._params.values())
        total += self.anchor_kf.numel() * 8 + self.birth_iter.numel() * 8
        if with_optimizer:
            for p in self._params.values():
                state = self.optimizer.state.get(p, {})
                total += sum(v.numel() * v.element_size() for k, v in state.items() if k != "step")
        return total

    # --------------------------------------------------------------------- optimisation
    def zero_grad(self) -> None:
        self.optimizer.zero_grad(set_to_none=True)

    def step(self) -> None:
        """One Adam step with the position learning rate of the current step count (3DGS decay)."""
        for group in self.optimizer.param_groups:
            if group["name"] == "means":
                group["lr"] = self.learning_rates.position(self.step_count, self.scene_extent_m)
        self.optimizer.step()
        self.step_count += 1

    def _replace(self, name: str, value: torch.Tensor, exp_avg: torch.Tensor | None,
                 exp_avg_sq: torch.Tensor | None) -> None:
        """Swaps parameter ``name`` for ``value`` and its Adam moments (zeros where ``None``)."""
        old = self._params[name]
        state = self.optimizer.state.pop(old, None)
        new = torch.nn.Parameter(value.detach().contiguous())
        for group in self.optimizer.param_groups:
            if group["name"] == name:
                group["params"] = [new]
        if state is not None and "exp_avg" in state:
            state["exp_avg"] = torch.zeros_like(new) if exp_avg is None else exp_avg.contiguous()
            state["exp_avg_sq"] = torch.zeros_like(new) if exp_avg_sq is None else exp_avg_sq.contiguous()
            self.optimizer.state[new] = state
        self._params[name] = new

    def _moments(self, name: str) -> tuple[torch.Tensor, torch.Tensor] | None:
        state = self.optimizer.state.get(self._params[name])
        if state is None or "exp_avg" not in state:
            return None
        return state["exp_avg"], state["exp_avg_sq"]

    def append(self, rows: dict[str, torch.Tensor], anchor_kf: torch.Tensor | int) -> None:
        """Adds M Gaussians; ``rows`` holds every name of :data:`PARAM_NAMES` (M rows each).

        New rows start with zero Adam moments and ``birth_iter`` = the current step count.
        """
        m = int(rows["means"].shape[0])
        for name in PARAM_NAMES:
            expected = self._empty(name, m).shape
            if tuple(rows[name].shape) != tuple(expected):
                got = tuple(rows[name].shape)
                raise ValueError(f"append: {name} must have shape {tuple(expected)}, got {got}")
        for name in PARAM_NAMES:
            value = torch.cat([self._params[name].detach(), rows[name].to(self.device, torch.float32)])
            moments = self._moments(name)
            if moments is None:
                self._replace(name, value, None, None)
            else:
                zeros = self._empty(name, m)
                self._replace(name, value, torch.cat([moments[0], zeros]), torch.cat([moments[1], zeros]))
        anchors = torch.as_tensor(anchor_kf, dtype=torch.int64, device=self.device).expand(m)
        self.anchor_kf = torch.cat([self.anchor_kf, anchors])
        self.birth_iter = torch.cat([self.birth_iter, torch.full((m,), self.step_count, dtype=torch.int64,
                                                                 device=self.device)])

    def keep(self, mask: torch.Tensor) -> None:
        """Keeps the rows where the N-bool ``mask`` is true (with their Adam moments)."""
        mask = mask.to(self.device, torch.bool)
        if mask.shape != (len(self),):
            raise ValueError(f"keep: mask must have shape ({len(self)},), got {tuple(mask.shape)}")
        for name in PARAM_NAMES:
            moments = self._moments(name)
            value = self._params[name].detach()[mask]
            if moments is None:
                self._replace(name, value, None, None)
            else:
                self._replace(name, value, moments[0][mask], moments[1][mask])
        self.anchor_kf = self.anchor_kf[mask]
        self.birth_iter = self.birth_iter[mask]

    def set_rows(self, name: str, mask: torch.Tensor, values: torch.Tensor) -> None:
        """Overwrites parameter ``name`` where ``mask`` is true and zeroes its Adam moments there."""
        with torch.no_grad():
            self._params[name][mask] = values.to(self.device, torch.float32)
        moments = self._moments(name)
        if moments is not None:
            moments[0][mask] = 0
            moments[1][mask] = 0

    # ----------------------------------------------------------------------- pose updates
    def transform_anchored(self, kf_id: int, world_new_from_world_old: np.ndarray) -> int:
        """Moves the Gaussians anchored to ``kf_id`` by a rigid world transform; returns how many.

        Means become ``R @ mean + t`` and rotations ``q(R) ⊗ q`` (computed in float64); nothing
        else changes. Used when bundle adjustment moves the keyframe:
        ``world_new_from_world_old = world_from_cam_new @ inv(world_from_cam_old)``.

        The Adam moments of the moved rows turn with them, so the next steps continue in the new
        frame as they would have in the old: the first moments of means and quaternions (gradients,
        which transform like the parameters: ``R`` and the left multiplication ``L(q(R))``, both
        orthogonal) are multiplied by that matrix, the second (per-coordinate squares) by its
        element-wise square, which keeps their sum and is exact for axis permutations.
        """
        delta = np.asarray(world_new_from_world_old, dtype=np.float64)
        mask = self.anchor_kf == int(kf_id)
        count = int(mask.sum())
        if count == 0:
            return 0
        with torch.no_grad():
            means = self._params["means"][mask].double().cpu().numpy()
            moved = means @ delta[:3, :3].T + delta[:3, 3]
            quats = self._params["quats_xyzw"][mask].double().cpu().numpy()
            rotated = quat_multiply_xyzw(matrix_to_quat_xyzw(delta[:3, :3])[None], quats)
            self._params["means"][mask] = torch.from_numpy(moved).to(self.device, torch.float32)
            self._params["quats_xyzw"][mask] = torch.from_numpy(rotated).to(self.device, torch.float32)
        left = quat_multiply_xyzw(matrix_to_quat_xyzw(delta[:3, :3])[None], np.eye(4)).T  # L(q) @ b = q ⊗ b
        for name, matrix in (("means", delta[:3, :3]), ("quats_xyzw", left)):
            moments = self._moments(name)
            if moments is None:
                continue
            first = torch.from_numpy(matrix.T).to(self.device, torch.float32)
            moments[0][mask] = moments[0][mask] @ first
            moments[1][mask] = moments[1][mask] @ (first * first)
        return count

    # ------------------------------------------------------------------- (de)serialisation
    def to_arrays(self) -> GaussianArrays:
        """The map as numpy arrays (what :func:`mgslam.io.ply_gaussians.write_gaussian_ply` writes)."""
        p = {name: value.detach().cpu().numpy().copy() for name, value in self._params.items()}
        return GaussianArrays(means=p["means"], log_scales=p["log_scales"], quats_xyzw=p["quats_xyzw"],
                              opacity_logits=p["opacity_logits"], sh_dc=p["sh_dc"], semantics=p["semantics"],
                              anchor_kf=self.anchor_kf.cpu().numpy().astype(np.int32))

    def load_arrays(self, arrays: GaussianArrays) -> None:
        """Replaces the whole map by ``arrays`` (fresh Adam moments, anchors -1 when absent)."""
        n = len(arrays)
        semantics = arrays.semantics if arrays.semantics is not None else np.zeros((n, self.semantic_dim))
        if semantics.shape[1] != self.semantic_dim:
            raise ValueError(f"load_arrays: semantic width {semantics.shape[1]} != map's {self.semantic_dim}")
        self.keep(torch.zeros(len(self), dtype=torch.bool))
        rows = {"means": arrays.means, "log_scales": arrays.log_scales, "quats_xyzw": arrays.quats_xyzw,
                "opacity_logits": arrays.opacity_logits, "sh_dc": arrays.sh_dc, "semantics": semantics}
        anchors = arrays.anchor_kf if arrays.anchor_kf is not None else np.full(n, -1)
        self.append({k: torch.as_tensor(np.asarray(v, np.float32)) for k, v in rows.items()},
                    torch.as_tensor(anchors.astype(np.int64)))

    def state_dict(self) -> dict:
        """Everything needed to resume optimisation bit-exactly (tensors are copies)."""
        moments = {name: self._moments(name) for name in PARAM_NAMES}
        steps = {name: self.optimizer.state[self._params[name]]["step"].clone()
                 for name in PARAM_NAMES if moments[name] is not None}
        return {
            "params": {name: p.detach().clone() for name, p in self._params.items()},
            "exp_avg": {name: m[0].clone() for name, m in moments.items() if m is not None},
            "exp_avg_sq": {name: m[1].clone() for name, m in moments.items() if m is not None},
            "adam_step": steps,
            "anchor_kf": self.anchor_kf.clone(),
            "birth_iter": self.birth_iter.clone(),
            "step_count": self.step_count,
            "scene_extent_m": self.scene_extent_m,
            "semantic_dim": self.semantic_dim,
        }

    def load_state_dict(self, state: dict) -> None:
        """Restores a :meth:`state_dict` (learning rates stay this map's own)."""
        if int(state["semantic_dim"]) != self.semantic_dim:
            raise ValueError(
                f"load_state_dict: semantic width {state['semantic_dim']} != {self.semantic_dim}"
            )
        self.scene_extent_m = float(state["scene_extent_m"])
        self.step_count = int(state["step_count"])
        self.optimizer.state.clear()
        for name in PARAM_NAMES:
            self._replace(name, state["params"][name].to(self.device), None, None)
            if name in state["exp_avg"]:
                self.optimizer.state[self._params[name]] = {
                    "step": state["adam_step"][name].clone(),
                    "exp_avg": state["exp_avg"][name].to(self.device).clone(),
                    "exp_avg_sq": state["exp_avg_sq"][name].to(self.device).clone(),
                }
        self.anchor_kf = state["anchor_kf"].to(self.device).clone()
        self.birth_iter = state["birth_iter"].to(self.device).clone()
