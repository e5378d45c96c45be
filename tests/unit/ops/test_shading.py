"""Native textured shading against its numpy twin, on a synthetic room seen by the ray caster."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.datasets.synthetic import SynthConfig, build_scene, synth_camera
from mgslam.datasets.synthetic.camera_path import FreeSpace, plan_path
from mgslam.datasets.synthetic.raycast import EXPOSURE, Renderer
from mgslam.ops.shading import shade_textured, shade_textured_reference


@pytest.fixture(scope="module")
def room_hits():
    config = SynthConfig(preset="room", seed=2, width=96, height=72, texture_size_px=128)
    scene = build_scene(config)
    renderer = Renderer(scene, synth_camera(config))
    poses = plan_path(scene, 6, 30.0, np.random.default_rng(0), FreeSpace(scene)).manhattan_from_cam
    return renderer.tables, [renderer.cast(pose) for pose in poses[::2]]


def test_native_shading_matches_the_numpy_twin(room_hits):
    tables, hits = room_hits
    for h in hits:
        prim = h["prim"].copy()
        prim[:3, :5] = -1  # some misses
        native = shade_textured(tables, prim, h["bary"], EXPOSURE / 256.0)
        twin = shade_textured_reference(tables, prim, h["bary"], EXPOSURE / 256.0)
        assert native.shape == twin.shape == (*prim.shape, 3) and native.dtype == np.float32
        assert np.all(native[:3, :5] == 0) and 20 < native.mean() < 250
        # Fused multiply-adds may move a bilinear weight across a 1/16 step on a few pixels.
        close = np.abs(native - twin) <= 1e-3 * np.maximum(twin, 1.0)
        assert close.mean() > 0.995
        assert np.abs(native - twin).max() < 40


def test_shading_rejects_mismatched_shapes(room_hits):
    tables, hits = room_hits
    with pytest.raises(ValueError, match="bary"):
        shade_textured(tables, hits[0]["prim"], hits[0]["bary"][:-1], 1.0)
