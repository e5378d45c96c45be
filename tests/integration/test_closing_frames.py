"""The end of a sequence: surface first seen by the last frames is mapped before the refinement."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mgslam.config.mapping import MappingConfig
from mgslam.config.mesh import MeshConfig
from mgslam.config.slam import SlamConfig
from mgslam.datasets import open_sequence
from mgslam.eval.image import psnr
from mgslam.io.run_dir import RunDirectory
from mgslam.io.trajectory import read_tum_trajectory
from mgslam.pipeline.system import SlamSystem

MAPPING = MappingConfig(resolution_scale=0.5, iters_per_keyframe=15, refine_iters=30, densify_every=0)
LAST_FRAMES = 3


def _run(sequence, root, closing: float) -> tuple[SlamSystem, float]:
    """One run; returns it and the mean PSNR (dB) of its last frames rendered at their tracked poses."""
    config = SlamConfig(mapping=MAPPING, mesh=MeshConfig(enabled=False),
                        map_closing_min_seen_fraction=closing)
    config = dataclasses.replace(config, structure=dataclasses.replace(config.structure, enabled=False))
    system = SlamSystem(sequence, config, RunDirectory(root))
    system.run(show_progress=False)
    _, poses, _ = system.tracker.trajectory()
    scores = []
    for index in range(len(sequence) - LAST_FRAMES, len(sequence)):
        rendered = system.mapper.render_view(poses[index]).color.numpy()
        scores.append(psnr(rendered, sequence[index].rgb.astype(np.float32) / 255))
    return system, float(np.mean(scores))


@pytest.mark.slow
def test_the_last_frames_new_surface_is_mapped(small_room, tmp_path):
    sequence = open_sequence(small_room)  # its last frames turn towards surface no mapped frame saw
    without, psnr_without = _run(sequence, tmp_path / "without", closing=0.0)
    with_closing, psnr_with = _run(sequence, tmp_path / "with", closing=0.95)
    added = len(with_closing.mapping_frames.frames) - len(without.mapping_frames.frames)
    assert 1 <= added <= with_closing.config.map_closing_max_frames
    mapped_with = read_tum_trajectory(RunDirectory(tmp_path / "with").keyframes)[0]
    mapped_without = read_tum_trajectory(RunDirectory(tmp_path / "without").keyframes)[0]
    assert mapped_with.max() > mapped_without.max()  # keyframes.txt lists the later frame too
    assert psnr_with > psnr_without + 1.0, (psnr_with, psnr_without)
