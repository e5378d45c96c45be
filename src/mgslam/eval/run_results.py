"""Typed results of a run's evaluation (:func:`mgslam.eval.run_evaluation.evaluate_run`).

Each part is a dataclass with ``to_dict()`` (the JSON of metrics.json's ``evaluation``) and, where
the report reads it back from metrics.json, ``from_dict()``. :class:`RunEvaluation` holds the
fixed parts (dataset, run, trajectory, rendering) and a list of further ``sections``: an
evaluation module of its own (structure completion, mesh) adds a section object with a ``key``
(its name in the JSON), a ``title`` and ``to_dict()``, and one report function in
:data:`mgslam.eval.report.SECTION_REPORTS` under the same key.

Infinite values (the PSNR of an exact render) are written as the string ``"inf"`` so the file
stays strict JSON.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

import numpy as np

from mgslam.eval.image import LPIPS_NOT_AVAILABLE, ImageMetrics
from mgslam.eval.trajectory import TrajectoryEvaluation

#: Group keys of the rendering results, in report order, with their labels.
VIEW_GROUPS = {
    "training_views": "training views",
    "non_keyframes": "non-keyframes",
    "keyframes": "every keyframe",
    "heldout_views": "held-out views",
    "heldout_at_gt_pose": "held-out at GT pose",
}
#: Kinds of the held-out records: localised against the map, and at the aligned ground-truth pose.
HELDOUT_KINDS = {"heldout": "heldout_views", "heldout_at_gt_pose": "heldout_at_gt_pose"}
#: What :attr:`RunInfo.completeness` says of a run interrupted before its final outputs.
PARTIAL_RUN_NOTE = (
    "PARTIAL RUN: the run was interrupted before its final outputs; these figures score what it had "
    "written (continue it with `mgslam run ... --resume`)"
)


def jsonable_float(value: float | None) -> float | str | None:
    """``value`` as strict JSON: infinities become ``"inf"``/``"-inf"``, NaN ``"nan"``."""
    if value is None or math.isfinite(value):
        return value
    return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")


def view_groups(kind: str, sampled: bool) -> list[str]:
    """The keys of :data:`VIEW_GROUPS` a view of ``kind`` (see :class:`ViewRecord`) counts in."""
    if kind in HELDOUT_KINDS:
        return [HELDOUT_KINDS[kind]]
    groups = ["keyframes"] if kind == "keyframe" else []
    if sampled:
        groups.append("training_views" if kind == "keyframe" else "non_keyframes")
    return groups


class EvaluationSection(Protocol):
    """A further part of a run's evaluation (see the module docstring)."""

    key: str
    title: str

    def to_dict(self) -> dict: ...


@dataclass
class ViewRecord:
    """The scores of one rendered view.

    Attributes:
        frame_index, timestamp_s: the frame in its sequence (the held-out one for held-out kinds).
        kind: ``"keyframe"``, ``"non_keyframe"``, ``"heldout"`` (localised) or ``"heldout_at_gt_pose"``.
        sampled: one of the protocol's every-N-th frames.
        metrics: PSNR, SSIM, depth L1, LPIPS.
        pose_correction_cm, pose_correction_deg, world_from_cam: localised held-out views only:
            how far localisation moved the pose, and the 4×4 pose it was scored at.
    """

    frame_index: int
    timestamp_s: float
    kind: str
    sampled: bool
    metrics: ImageMetrics
    pose_correction_cm: float | None = None
    pose_correction_deg: float | None = None
    world_from_cam: np.ndarray | None = None

    @property
    def groups(self) -> list[str]:
        return view_groups(self.kind, self.sampled)

    @property
    def psnr_db(self) -> float:
        return self.metrics.psnr_db

    def to_dict(self) -> dict:
        record = {
            "frame_index": self.frame_index,
            "timestamp_s": self.timestamp_s,
            "kind": self.kind,
            "sampled": self.sampled,
            "psnr_db": jsonable_float(self.metrics.psnr_db),
            "ssim": self.metrics.ssim,
            "depth_l1_cm": self.metrics.depth_l1_cm,
            "true_depth_l1_cm": self.metrics.true_depth_l1_cm,
            "lpips": self.metrics.lpips,
        }
        if self.world_from_cam is not None:
            record |= {
                "pose_correction_cm": self.pose_correction_cm,
                "pose_correction_deg": self.pose_correction_deg,
                "world_from_cam": np.asarray(self.world_from_cam).tolist(),
            }
        return record

    @classmethod
    def from_dict(cls, record: dict) -> ViewRecord:
        pose = record.get("world_from_cam")
        return cls(
            frame_index=int(record["frame_index"]),
            timestamp_s=float(record["timestamp_s"]),
            kind=record["kind"],
            sampled=bool(record["sampled"]),
            metrics=ImageMetrics(
                psnr_db=float(record["psnr_db"]),
                ssim=float(record["ssim"]),
                depth_l1_cm=record["depth_l1_cm"],
                lpips=record["lpips"],
                true_depth_l1_cm=record.get("true_depth_l1_cm"),
            ),
            pose_correction_cm=record.get("pose_correction_cm"),
            pose_correction_deg=record.get("pose_correction_deg"),
            world_from_cam=None if pose is None else np.asarray(pose, dtype=np.float64),
        )


@dataclass
class GroupSummary:
    """Means over a group's views; None where no view has the figure; ``lpips`` is
    :data:`~mgslam.eval.image.LPIPS_NOT_AVAILABLE` without weights; the pose corrections only for
    localised views."""

    n: int
    psnr_db: float | None = None
    ssim: float | None = None
    depth_l1_cm: float | None = None
    true_depth_l1_cm: float | None = None
    lpips: float | str | None = None
    pose_correction_cm: float | None = None
    pose_correction_deg: float | None = None

    @classmethod
    def of(cls, records: list[ViewRecord]) -> GroupSummary:
        if not records:
            return cls(n=0)
        metrics = [r.metrics for r in records]

        def mean(values: list) -> float | None:
            values = [v for v in values if v is not None]
            return float(np.mean(values)) if values else None

        lpips = mean([m.lpips for m in metrics])
        return cls(
            n=len(records),
            psnr_db=float(np.mean([m.psnr_db for m in metrics])),
            ssim=mean([m.ssim for m in metrics]),
            depth_l1_cm=mean([m.depth_l1_cm for m in metrics]),
            true_depth_l1_cm=mean([m.true_depth_l1_cm for m in metrics]),
            lpips=LPIPS_NOT_AVAILABLE if lpips is None else lpips,
            pose_correction_cm=mean([r.pose_correction_cm for r in records]),
            pose_correction_deg=mean([r.pose_correction_deg for r in records]),
        )

    def to_dict(self) -> dict:
        if not self.n:
            return {"n": 0}
        out = asdict(self) | {"psnr_db": jsonable_float(self.psnr_db)}
        return {k: v for k, v in out.items() if not (k.startswith("pose_correction") and v is None)}


def group_records(views: list[ViewRecord]) -> dict[str, list[ViewRecord]]:
    """The views by group key (:data:`VIEW_GROUPS` order)."""
    groups: dict[str, list[ViewRecord]] = {key: [] for key in VIEW_GROUPS}
    for record in views:
        for key in record.groups:
            groups[key].append(record)
    return groups


@dataclass
class RenderingEvaluation:
    """The rendering part: how views were rendered and scored, and every view's record.

    Attributes:
        protocol: this run's rendering protocol line (departures from the pinned one named).
        heldout_localization: how held-out views were localised (None without held-out views).
        every, resolution_scale, backend: the every-N-th frame, image scale and render backend.
        colour_pixels, depth, true_depth, lpips: rules of the metrics (``true_depth`` None
            without a scene mesh).
        views: one record per rendered view; ``unreadable_views``: frames that could not be read
            (``frame_index``, ``kind``, ``error``); ``heldout_note``: why held-out views are missing.
    """

    protocol: str
    heldout_localization: str | None
    every: int
    resolution_scale: float
    backend: str
    colour_pixels: str
    depth: str
    true_depth: str | None
    lpips: str
    views: list[ViewRecord]
    unreadable_views: list[dict] = field(default_factory=list)
    heldout_note: str = ""

    @property
    def groups(self) -> dict[str, GroupSummary]:
        return {key: GroupSummary.of(items) for key, items in group_records(self.views).items()}

    def to_dict(self) -> dict:
        out = asdict(self) | {"views": [v.to_dict() for v in self.views]}
        return out | {"groups": {key: group.to_dict() for key, group in self.groups.items()}}

    @classmethod
    def from_dict(cls, data: dict) -> RenderingEvaluation:
        fields = {k: v for k, v in data.items() if k not in ("groups", "views")}
        return cls(**fields, views=[ViewRecord.from_dict(v) for v in data["views"]])


@dataclass
class DatasetInfo:
    """The dataset evaluated against."""

    path: str
    name: str
    format: str
    n_frames: int
    n_heldout: int
    camera: dict

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class RunInfo:
    """The run folder evaluated; ``completeness`` is :meth:`mgslam.io.run_dir.RunDirectory.completeness`."""

    path: str
    n_poses: int
    n_keyframes: int
    n_gaussians: int
    map_ply_mb: float | None
    completeness: str = "unknown"

    @property
    def partial(self) -> bool:
        return self.completeness == "partial"

    def to_dict(self) -> dict:
        return asdict(self) | {"partial": self.partial}

    @classmethod
    def from_dict(cls, data: dict) -> RunInfo:
        return cls(**{k: v for k, v in data.items() if k != "partial"})


@dataclass
class RunEvaluation:
    """Everything :func:`~mgslam.eval.run_evaluation.evaluate_run` measured.

    Attributes:
        protocol: the pinned evaluation protocol text.
        dataset, run: what was evaluated.
        trajectory: ATE/RPE (None without ground truth); ``trajectory_note`` says why, or why the
            keyframe ATE is missing. When read back from metrics.json it is None and
            ``trajectory_dict`` holds its JSON.
        rendering: None without map.ply; ``rendering_note`` says why.
        elapsed_s: evaluation time.
        sections: further parts (see the module docstring).
    """

    protocol: str
    dataset: DatasetInfo
    run: RunInfo
    trajectory: TrajectoryEvaluation | None
    trajectory_note: str
    rendering: RenderingEvaluation | None
    rendering_note: str
    elapsed_s: float
    sections: list[Any] = field(default_factory=list)
    trajectory_dict: dict | None = None

    @property
    def partial_note(self) -> str:
        """:data:`PARTIAL_RUN_NOTE` for an interrupted run, else empty."""
        return PARTIAL_RUN_NOTE if self.run.partial else ""

    def to_dict(self) -> dict:
        trajectory = self.trajectory.to_dict() if self.trajectory is not None else self.trajectory_dict
        return {
            "protocol": self.protocol,
            "dataset": self.dataset.to_dict(),
            "run": self.run.to_dict(),
            "trajectory": trajectory,
            "trajectory_note": self.trajectory_note,
            "rendering": None if self.rendering is None else self.rendering.to_dict(),
            "rendering_note": self.rendering_note,
            "elapsed_s": self.elapsed_s,
            "sections": [section.key for section in self.sections],
        } | {section.key: section.to_dict() for section in self.sections}

    @classmethod
    def from_dict(cls, data: dict) -> RunEvaluation:
        """Reads metrics.json's ``evaluation`` back (``trajectory`` None, its JSON kept; further
        sections are not rebuilt)."""
        rendering = data.get("rendering")
        return cls(
            protocol=data["protocol"],
            dataset=DatasetInfo(**data["dataset"]),
            run=RunInfo.from_dict(data["run"]),
            trajectory=None,
            trajectory_note=data.get("trajectory_note", ""),
            rendering=None if rendering is None else RenderingEvaluation.from_dict(rendering),
            rendering_note=data.get("rendering_note", ""),
            elapsed_s=float(data.get("elapsed_s", math.nan)),
            trajectory_dict=data.get("trajectory"),
        )
