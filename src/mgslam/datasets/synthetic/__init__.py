"""Synthetic Manhattan scenes: furnished rooms ray-cast into RGB-D sequences with full ground truth.

``synthesize(SynthConfig(preset="room", seed=0), out_dir)`` writes a sequence in the shared layout
(rgb, depth, semantic, groundtruth.txt, intrinsics.json) plus ``scene/`` (mesh.ply with per-face
labels, manhattan.json, config.yaml, stats.json) and ``heldout/`` (views off the trajectory).
Modules: textures/atlas (materials), geometry/layout/furniture/decor (the mesh), presets/scene,
camera_path, lighting/raycast (rendering), noise, ply/writer (files), generate (the pipeline),
stats (the summary).
"""

from mgslam.datasets.synthetic.config import DepthNoiseConfig, SynthConfig
from mgslam.datasets.synthetic.generate import build_scene, synth_camera, synthesize
from mgslam.datasets.synthetic.ply import read_labelled_mesh_ply
from mgslam.datasets.synthetic.presets import PRESETS
from mgslam.datasets.synthetic.stats import SynthSummary

__all__ = [
    "PRESETS",
    "DepthNoiseConfig",
    "SynthConfig",
    "SynthSummary",
    "build_scene",
    "read_labelled_mesh_ply",
    "synth_camera",
    "synthesize",
]
