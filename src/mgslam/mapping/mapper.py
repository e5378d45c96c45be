"""The mapping backend: per-keyframe insertion and optimisation of the Gaussian map (paper §III-B).

For each keyframe the :class:`Mapper` resizes the images to the mapping resolution, inserts
Gaussians where the map does not yet cover the observed depth, then runs ``iters_per_keyframe``
Adam steps, each rendering one view of the window (the new keyframe, its latest predecessors and
random older keyframes) against colour, depth and semantic targets with line pixels re-weighted;
with ``plateau_window`` it stops early once the new keyframe's own loss stops falling.
3DGS densification runs every ``densify_every`` steps (at most ``densify_max_growth`` of the map at a
time). The final refinement takes turns over the keyframes, or (``refine_loss_weighted``) after one
pass draws them by their latest loss, so the worst views get the most steps. Gaussians below
``prune_opacity`` are pruned *before* insertion (and before the final refinement), never as the last
step, so that the holes a prune opens are filled by insertion and repaired by the optimisation that
follows.

Thread-safety: every public method takes the mapper's lock, so a viewer thread may call
:meth:`Mapper.render_view` while the mapping thread optimises; the size queries
(``n_gaussians``, ``map_nbytes``, ``keyframe_nbytes``) and the ``gaussian_map`` property do not
wait for it. Offline runs are deterministic for
a given seed (one CPU ``torch.Generator`` drives every random choice).
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import numpy as np
import torch

from mgslam.config.base import config_to_dict
from mgslam.config.mapping import MappingConfig
from mgslam.geometry import invert
from mgslam.io.ply_gaussians import GaussianArrays, write_gaussian_ply
from mgslam.mapping.densify import GradientStats, densify, prune, reset_opacity
from mgslam.mapping.gaussian_map import GaussianMap, LearningRates
from mgslam.mapping.insertion import new_gaussians, uncovered_mask
from mgslam.mapping.keyframe_window import KeyframeStore, make_keyframe
from mgslam.mapping.losses import KeyframeTargets, mapping_loss, psnr
from mgslam.mapping.semantics import SEMANTIC_DIM
from mgslam.ops.pointcloud import backproject_depth
from mgslam.render import GaussianParams, RenderOutput, render
from mgslam.types import Camera, Frame

logger = logging.getLogger(__name__)

#: Scene extent = this factor times the 95th-percentile distance of the first keyframe's points
#: from their centroid (3DGS uses 1.1 times the camera-centre radius).
_EXTENT_FACTOR = 1.1
#: Opacity below which Gaussians are removed at every densification step (3DGS).
_DENSIFY_MIN_OPACITY = 0.005


def learning_rates(config: MappingConfig) -> LearningRates:
    """The Adam learning rates a :class:`MappingConfig` asks for."""
    return LearningRates(
        position_init=config.lr_position_init, position_final=config.lr_position_final,
        position_max_steps=config.lr_position_max_steps, color=config.lr_color, semantic=config.lr_semantic,
        opacity=config.lr_opacity, scale=config.lr_scale, rotation=config.lr_rotation,
    )


def estimate_scene_extent(depth_m: np.ndarray, camera: Camera) -> float:
    """Extent (metres) of the points of one depth image around their centroid, for the lr scale."""
    v, u = np.nonzero(depth_m > 0)
    if len(v) < 10:
        return 1.0
    z = depth_m[v, u].astype(np.float64)
    points = np.stack([(u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z], axis=1)
    radius = np.linalg.norm(points - points.mean(axis=0), axis=1)
    return float(max(_EXTENT_FACTOR * np.percentile(radius, 95), 0.1))


class Mapper:
    """Builds and optimises the Gaussian map from keyframes.

    Args:
        camera: intrinsics of the (undistorted) frames given to :meth:`add_keyframe`.
        config: mapping settings; ``resolution_scale`` sets the mapping resolution.
        seed: seed of the generator behind every random draw.
    """

    def __init__(self, camera: Camera, config: MappingConfig | None = None, seed: int = 0) -> None:
        self.camera = camera.undistorted()
        self.config = config or MappingConfig()
        self.map_camera = self._scaled(self.config.resolution_scale)
        self.refine_camera = self._scaled(self.config.refine_resolution_scale)
        self._storage_camera = max(self.map_camera, self.refine_camera, key=lambda cam: cam.width)
        self._geometry_camera = self._storage_camera if self.config.full_resolution_depth else self.map_camera
        self.seed = int(seed)
        self.generator = torch.Generator().manual_seed(self.seed)
        self.keyframes = KeyframeStore()
        self._map = GaussianMap(learning_rates(self.config), self.config.scene_extent_m or 1.0, SEMANTIC_DIM)
        self._lock = threading.RLock()
        self._background = torch.tensor(self.config.background, dtype=torch.float32)

    def _scaled(self, factor: float) -> Camera:
        return self.camera if factor == 1.0 else self.camera.scaled(factor)

    # ---------------------------------------------------------------------------- access
    @property
    def gaussian_map(self) -> GaussianMap:
        """The live map (empty before the first keyframe). Reading it does not wait for the lock:
        use it from the mapping thread, or for sizes only; :meth:`render_view` is the safe way to
        look at the map from another thread."""
        return self._map

    @property
    def n_gaussians(self) -> int:
        """Current number of Gaussians (lock-free, for progress displays)."""
        return len(self._map)

    def keyframe_nbytes(self) -> int:
        """Bytes of the stored keyframe images (colour at the larger of mapping and refinement size)."""
        return self.keyframes.nbytes()

    def map_nbytes(self) -> int:
        """Bytes of the Gaussian parameters (what map.ply holds, without optimiser state); lock-free."""
        return self._map.nbytes()

    def render_params(self) -> GaussianParams:
        """The map as differentiable :class:`~mgslam.render.GaussianParams` (live parameters)."""
        gmap = self.gaussian_map
        return GaussianParams(means=gmap.means, log_scales=gmap.log_scales, quats_xyzw=gmap.quats_xyzw,
                              opacity_logits=gmap.opacity_logits, colors=gmap.colors(),
                              features=gmap.semantics)

    def _render(self, camera: Camera, world_from_cam: np.ndarray) -> RenderOutput:
        return render(self.render_params(), camera, world_from_cam, background=self._background,
                      backend=self.config.backend)

    def render_view(self, world_from_cam: np.ndarray, camera: Camera | None = None) -> RenderOutput:
        """Renders the map (no gradients) through ``camera`` (default: the full-resolution camera)."""
        with self._lock, torch.no_grad():
            return self._render(camera or self.camera, np.asarray(world_from_cam, dtype=np.float64))

    # -------------------------------------------------------------------------- keyframes
    def add_keyframe(
        self,
        kf_id: int,
        frame: Frame,
        world_from_cam: np.ndarray,
        line_segments_px: np.ndarray | None = None,
        n_iters: int | None = None,
    ) -> dict:
        """Inserts Gaussians for a new keyframe and optimises the window around it.

        Args:
            kf_id: unique keyframe id (the anchor of the Gaussians it inserts).
            frame: the keyframe's images (``rgb``, ``depth``, optional ``semantics``) at full resolution.
            world_from_cam: 4×4 float64 pose estimate of the keyframe.
            line_segments_px: N×4 fused line segments ``(x0, y0, x1, y1)`` in full-resolution pixels.
            n_iters: optimisation steps (default ``config.iters_per_keyframe``; the realtime mode
                passes fewer when keyframes queue up).

        Returns:
            ``{"n_gaussians", "n_inserted", "n_cloned", "n_split", "n_pruned", "loss", "psnr_db", "ms",
            "ms_per_iter", "iters"}``; ``loss`` and ``psnr_db`` are of the keyframe's own last rendering.
        """
        start = time.perf_counter()
        with self._lock:
            if kf_id in self.keyframes:
                raise ValueError(f"keyframe {kf_id} was already added to the mapper")
            keyframe = make_keyframe(kf_id, frame.rgb, frame.depth, frame.semantics, world_from_cam,
                                     line_segments_px, self.camera, self._storage_camera, self.config,
                                     self._geometry_camera)
            cam = self.map_camera
            targets = keyframe.targets(self.config, cam.width, cam.height)
            if len(self.keyframes) == 0 and self.config.scene_extent_m <= 0:
                extent = estimate_scene_extent(targets.depth_m.numpy(), cam)
                self.gaussian_map.scene_extent_m = extent
                logger.info("mapping: scene extent %.2f m from keyframe %d", extent, kf_id)
            self.keyframes.add(keyframe)
            n_pruned = prune(self._map, self.config)  # first, so that insertion fills what it opens
            n_inserted = self._insert(keyframe.kf_id, targets)
            window = self.keyframes.window(kf_id, self.config.window_recent, self.config.window_random,
                                           self.generator)
            n_iters = self.config.iters_per_keyframe if n_iters is None else int(n_iters)
            stats = self._optimise(window, n_iters, cam, {kf_id: targets}, focus=kf_id,
                                   final_prune_opacity=_DENSIFY_MIN_OPACITY)
            stats["n_pruned"] += n_pruned
            stats.update(n_inserted=n_inserted, n_gaussians=len(self.gaussian_map))
            stats["ms"] = (time.perf_counter() - start) * 1e3
            return stats

    def _insert(self, kf_id: int, targets: KeyframeTargets) -> int:
        keyframe = self.keyframes[kf_id]
        gmap = self.gaussian_map
        alpha = rendered_depth = None
        if len(gmap):
            with torch.no_grad():
                out = self._render(self.map_camera, keyframe.world_from_cam)
            alpha, rendered_depth = out.alpha, out.depth
        mask = uncovered_mask(targets.depth_m, alpha, rendered_depth, self.config)
        cam = self.map_camera
        _, normals, _ = backproject_depth(targets.depth_m.numpy(), cam.fx, cam.fy, cam.cx, cam.cy)
        rows = new_gaussians(targets.rgb, targets.depth_m, targets.semantic_code, mask, cam,
                             keyframe.world_from_cam, self.config, self.generator, SEMANTIC_DIM,
                             normals_in_cam=torch.from_numpy(normals))
        gmap.append(rows, kf_id)
        return int(rows["means"].shape[0])

    def _optimise(self, window: list[int], n_iters: int, camera: Camera,
                  targets: dict[int, KeyframeTargets] | None, focus: int | None,
                  densify_until: int | None = None, reset_every: int = 0,
                  final_prune_opacity: float | None = None) -> dict:
        """``n_iters`` Adam steps over ``window`` rendered through ``camera``.

        ``focus`` gets ``current_fraction`` of the steps and may stop early (``plateau_window``);
        without one the views take turns (or, with ``refine_loss_weighted``, are drawn by loss).
        ``targets`` caches loss targets by keyframe
        (filled on the way); with ``None`` they are rebuilt at every step (bounded memory). Densify
        steps (and opacity resets every ``reset_every`` steps) happen before ``densify_until``. The
        closing prune uses ``final_prune_opacity`` (default ``config.prune_opacity``).
        """
        cfg = self.config
        gmap = self.gaussian_map
        densify_until = n_iters if densify_until is None else densify_until
        grad_stats = GradientStats(len(gmap))
        totals = {"n_cloned": 0, "n_split": 0, "n_pruned": 0, "loss": float("nan"), "psnr_db": float("nan")}
        weighted = focus is None and cfg.refine_loss_weighted
        picker = _ViewPicker(window, focus, cfg, self.generator, weighted=weighted)
        plateau = _Plateau(cfg.plateau_window if focus is not None else 0, cfg.plateau_min_gain)
        start = time.perf_counter()
        done = 0
        for it in range(n_iters):
            kf_id = picker.pick(it)
            target = None if targets is None else targets.get(kf_id)
            if target is None:
                target = self.keyframes[kf_id].targets(cfg, camera.width, camera.height)
                if targets is not None:
                    targets[kf_id] = target
            out = self._render(camera, self.keyframes[kf_id].world_from_cam)
            loss, parts = mapping_loss(out, target, cfg)
            gmap.zero_grad()
            loss.backward()
            grad_stats.accumulate(out, camera.width, camera.height)
            gmap.step()
            done = it + 1
            picker.observed(kf_id, parts["loss"])
            if kf_id == focus or focus is None:
                totals["loss"] = parts["loss"]
                totals["psnr_db"] = psnr(out.color, target.rgb)
                if plateau.add(parts["loss"]):
                    break
            if cfg.densify_every and (it + 1) % cfg.densify_every == 0 and it + 1 < densify_until:
                cloned, split = densify(gmap, grad_stats, cfg, self.generator)
                totals["n_cloned"] += cloned
                totals["n_split"] += split
                totals["n_pruned"] += prune(gmap, cfg, None, opacity_threshold=_DENSIFY_MIN_OPACITY)
                grad_stats = GradientStats(len(gmap))
            if reset_every and (it + 1) % reset_every == 0 and it + 1 < densify_until:
                reset_opacity(gmap, cfg.opacity_reset_value)
        totals["n_pruned"] += prune(gmap, cfg, opacity_threshold=final_prune_opacity)
        elapsed_ms = (time.perf_counter() - start) * 1e3
        totals.update(iters=done, ms_per_iter=elapsed_ms / done if done else 0.0)
        return totals

    # ------------------------------------------------------------------------ pose updates
    def apply_pose_updates(self, updates: dict[int, np.ndarray]) -> int:
        """Moves each updated keyframe and the Gaussians anchored to it; returns Gaussians moved.

        Args:
            updates: ``{kf_id: new world_from_cam}`` (4×4, metres) after bundle adjustment;
                unknown ids are ignored with a warning.
        """
        moved = 0
        with self._lock:
            for kf_id, new_pose in updates.items():
                if kf_id not in self.keyframes:
                    logger.warning("mapping: pose update for unknown keyframe %s ignored", kf_id)
                    continue
                keyframe = self.keyframes[kf_id]
                new_pose = np.asarray(new_pose, dtype=np.float64)
                delta = new_pose @ invert(keyframe.world_from_cam)
                moved += self.gaussian_map.transform_anchored(kf_id, delta)
                keyframe.world_from_cam = new_pose.copy()
        return moved

    # -------------------------------------------------------------------------- refinement
    def refine(self, n_iters: int | None = None) -> dict:
        """Final refinement over every keyframe at ``refine_resolution_scale`` (shuffled round robin;
        with ``refine_loss_weighted``, after one such pass, views drawn in proportion to their loss).

        It starts with the ``prune_opacity`` prune, so the optimisation can fill what it removes
        (pruning last costs PSNR: nothing repairs the holes), and ends with the 3DGS 0.005 one.
        Densification (and opacity resets, every ``opacity_reset_every`` steps) runs during the first
        half, as 3DGS does before its ``densify_until_iter``.
        """
        with self._lock:
            n_iters = self.config.refine_iters if n_iters is None else int(n_iters)
            ids = self.keyframes.ids
            if not ids or n_iters <= 0:
                return {"iters": 0, "n_gaussians": len(self.gaussian_map), "ms": 0.0}
            start = time.perf_counter()
            n_pruned = prune(self._map, self.config)
            order = [ids[i] for i in torch.randperm(len(ids), generator=self.generator).tolist()]
            stats = self._optimise(order, n_iters, self.refine_camera, None, focus=None,
                                   densify_until=n_iters // 2, reset_every=self.config.opacity_reset_every,
                                   final_prune_opacity=_DENSIFY_MIN_OPACITY)
            stats["n_pruned"] += n_pruned
            stats.update(n_gaussians=len(self.gaussian_map), ms=(time.perf_counter() - start) * 1e3)
            return stats

    # ---------------------------------------------------------------------- persistence
    def save_ply(self, path: str | Path) -> None:
        """Writes the map as a 3DGS PLY (atomically)."""
        write_gaussian_ply(path, self.map_arrays())

    def map_arrays(self) -> GaussianArrays:
        """A consistent copy of the map as numpy arrays (takes the lock: safe from any thread)."""
        with self._lock:
            return self.gaussian_map.to_arrays()

    def state_dict(self) -> dict:
        """Everything needed to resume mapping bit-exactly: nested dicts and lists of tensors, arrays
        and numbers (:mod:`mgslam.io.checkpoint_file` stores it without a pickle)."""
        with self._lock:
            return {
                "config": config_to_dict(self.config),
                "seed": self.seed,
                "generator": self.generator.get_state(),
                "map": self._map.state_dict(),
                "keyframes": self.keyframes.state_dict(),
            }

    def load_state_dict(self, state: dict) -> None:
        """Restores :meth:`state_dict` output (the mapper's own config is kept)."""
        with self._lock:
            self.generator.set_state(state["generator"])
            self.keyframes.load_state_dict(state["keyframes"])
            self._map = GaussianMap(learning_rates(self.config), state["map"]["scene_extent_m"], SEMANTIC_DIM)
            self._map.load_state_dict(state["map"])


class _ViewPicker:
    """Which keyframe of ``window`` each optimisation step renders.

    With a ``focus`` keyframe: the focus with probability ``current_fraction``, else a uniformly
    drawn other one. Without: round robin over ``window``; ``weighted`` turns every step after the
    first pass into a draw with probability proportional to each view's latest loss.
    """

    def __init__(self, window: list[int], focus: int | None, config: MappingConfig,
                 generator: torch.Generator, weighted: bool) -> None:
        self.window = window
        self.focus = focus
        self.others = [k for k in window if k != focus]
        self.current_fraction = config.current_fraction
        self.generator = generator
        self.weighted = weighted
        self.last_loss: dict[int, float] = {}

    def pick(self, it: int) -> int:
        if self.focus is None:
            if self.weighted and it >= len(self.window):
                losses = torch.tensor([self.last_loss[k] for k in self.window], dtype=torch.float64)
                draw = torch.multinomial(losses.clamp_min(1e-12), 1, generator=self.generator)
                return self.window[int(draw)]
            return self.window[it % len(self.window)]
        if not self.others:
            return self.focus
        draw = torch.rand((), generator=self.generator)
        if float(draw) < self.current_fraction:
            return self.focus
        return self.others[int(torch.randint(len(self.others), (), generator=self.generator))]

    def observed(self, kf_id: int, loss: float) -> None:
        """Records the loss of the view just rendered."""
        self.last_loss[kf_id] = float(loss)


class _Plateau:
    """Says when a sequence of losses stopped improving: the mean of the last ``window`` values is
    less than ``min_gain`` (relative) below the mean of the ``window`` before (``window`` 0: never)."""

    def __init__(self, window: int, min_gain: float) -> None:
        self.window = window
        self.min_gain = min_gain
        self.losses: list[float] = []

    def add(self, loss: float) -> bool:
        """Adds one loss; True when the losses have plateaued."""
        if self.window <= 0:
            return False
        self.losses.append(float(loss))
        if len(self.losses) < 2 * self.window:
            return False
        recent = float(np.mean(self.losses[-self.window:]))
        before = float(np.mean(self.losses[-2 * self.window:-self.window]))
        return recent > (1.0 - self.min_gain) * before
