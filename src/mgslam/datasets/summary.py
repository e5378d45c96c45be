"""What ``mgslam info`` reports about a sequence: layout, camera, depth statistics, ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgslam.datasets.common_layout import CommonLayoutSequence
from mgslam.datasets.file_sequence import FileSequence
from mgslam.datasets.rosbag import BagSequence

#: Depth percentiles reported, in percent.
DEPTH_PERCENTILES = (1.0, 50.0, 99.0)


@dataclass(frozen=True)
class SequenceSummary:
    """Facts about one opened sequence (see :func:`summarize`)."""

    rows: tuple[tuple[str, str], ...]

    def format(self) -> str:
        """Aligned ``key  value`` lines."""
        width = max(len(key) for key, _ in self.rows)
        return "\n".join(f"{key:<{width}}  {value}" for key, value in self.rows)


def _depth_statistics(sequence: FileSequence, sample_frames: int) -> str:
    picks = np.unique(
        np.linspace(0, len(sequence) - 1, min(sample_frames, len(sequence))).round().astype(int)
    )
    values, total = [], 0
    for index in picks:
        depth = sequence[int(index)].depth
        values.append(depth[depth > 0])
        total += depth.size
    valid = np.concatenate(values)
    if valid.size == 0:
        return f"no valid depth in {len(picks)} sampled frames"
    low, mid, high = np.percentile(valid, DEPTH_PERCENTILES)
    return (
        f"{low:.2f} / {mid:.2f} / {high:.2f} m (p1 / median / p99 over {len(picks)} frames), "
        f"{100.0 * valid.size / total:.0f}% of pixels valid"
    )


def _timing(sequence: FileSequence) -> str:
    stamps = sequence.timestamps
    duration = float(stamps[-1] - stamps[0])
    rate = f", {(len(stamps) - 1) / duration:.1f} Hz" if duration > 0 else ""
    return f"{duration:.2f} s{rate} (timestamps from {sequence.timestamp_source})"


def _ground_truth(sequence: FileSequence) -> str:
    gt = sequence.ground_truth()
    if gt is None:
        return "none"
    stamps, _ = gt
    return f"{len(stamps)} poses, {sequence.frames_with_ground_truth()} of {len(sequence)} frames have one"


def _distortion(sequence: FileSequence) -> str:
    coefficients = sequence.raw_camera.distortion
    if coefficients is None:
        return "none (pinhole)"
    listed = " ".join(f"{c:g}" for c in coefficients)
    return f"{listed} ({'undistorted on loading' if sequence.undistorting else 'kept: undistort is off'})"


def _bag_rows(sequence: BagSequence) -> list[tuple[str, str]]:
    rows = [("topics in use", sequence.topics_in_use())]
    for topic, msgtype, count, rate_hz in sequence.topic_table():
        rate = f", {rate_hz:.1f} Hz" if rate_hz is not None else ""
        rows.append(("topic", f"{topic}  {msgtype}  {count} message{'' if count == 1 else 's'}{rate}"))
    return rows


def summarize(sequence: FileSequence | BagSequence, sample_frames: int = 8) -> SequenceSummary:
    """Summary of ``sequence``; reads ``sample_frames`` frames spread over it for the depth range."""
    cam = sequence.camera
    rows = [
        ("path", str(sequence.path)),
        ("format", sequence.format_name),
        ("frames", str(len(sequence))),
        ("resolution", f"{cam.width}x{cam.height}"),
        (
            "intrinsics",
            f"fx {cam.fx:g}  fy {cam.fy:g}  cx {cam.cx:g}  cy {cam.cy:g}  ({sequence.camera_source})",
        ),
        ("distortion", _distortion(sequence)),
        ("depth scale", f"{sequence.depth_scale:g} units per metre"),
        ("depth range", _depth_statistics(sequence, sample_frames)),
        ("duration", _timing(sequence)),
        ("ground truth", _ground_truth(sequence)),
        ("semantics", "yes" if sequence.has_semantics else "no"),
    ]
    if isinstance(sequence, BagSequence):
        rows.extend(_bag_rows(sequence))
    if isinstance(sequence, CommonLayoutSequence):
        heldout = sequence.heldout_path
        rows.append(
            ("held-out views", "none" if heldout is None else f"{len(sequence.heldout())} ({heldout})")
        )
        rows.append(("scene mesh", str(sequence.scene_mesh_path or "none")))
        rows.append(("manhattan frame", "yes" if sequence.world_from_manhattan() is not None else "no"))
    return SequenceSummary(tuple(rows))
