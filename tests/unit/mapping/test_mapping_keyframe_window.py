from dataclasses import replace

import numpy as np
import torch

from mgslam.config.mapping import MappingConfig
from mgslam.mapping.keyframe_window import KeyframeStore, make_keyframe, resize_depth
from mgslam.types import Camera


def test_resize_depth_averages_and_drops_edges_and_holes():
    depth = np.full((4, 6), 2.0, np.float32)
    depth[:2, 4:] = 3.0  # a depth edge inside the block at (0, 2)
    depth[3, 0] = 0.0  # a hole inside the block at (1, 0)
    depth[2:, 2:4] = [[1.0, 1.01], [1.02, 1.03]]  # a gentle slope: averaged
    out = resize_depth(depth, 3, 2)
    np.testing.assert_allclose(out, [[2.0, 2.0, 3.0], [0.0, 1.015, 2.0]], rtol=1e-6)
    depth[:2, 4] = 2.0  # now the block at (0, 2) straddles 2 m and 3 m
    assert resize_depth(depth, 3, 2)[0, 2] == 0.0


def test_make_keyframe_at_half_resolution_draws_scaled_lines():
    camera = Camera(fx=100, fy=100, cx=31.5, cy=23.5, width=64, height=48)
    half = camera.scaled(0.5)
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
    labels = np.full((48, 64), 3, np.uint8)
    kf = make_keyframe(7, rgb, np.full((48, 64), 1.5, np.float32), labels, np.eye(4),
                       np.array([[0.0, 20.5, 63.0, 20.5]]), camera, half, MappingConfig())
    assert kf.size == (32, 24) and kf.depth_m.shape == (24, 32) and kf.semantics.shape == (24, 32)
    np.testing.assert_allclose(kf.rgb, rgb.reshape(24, 2, 32, 2, 3).mean(axis=(1, 3)), atol=0.51)
    np.testing.assert_allclose(kf.segments_px, [[-0.25, 10.0, 31.25, 10.0]])
    targets = kf.targets(MappingConfig())
    rows = np.nonzero((targets.pixel_weight > 1).any(dim=1).numpy())[0]
    assert rows.tolist() == [9, 10, 11]  # (20.5 + 0.5) * 0.5 - 0.5 = 10, three pixels wide
    assert set(torch.unique(targets.pixel_weight).tolist()) == {1.0, 1.25}
    assert targets.semantic_code.shape == (24, 32, 3)
    assert kf.targets(replace(MappingConfig(), lambda_line=0.0)).pixel_weight is None
    # Targets at another resolution are resized from the stored images.
    quarter = kf.targets(MappingConfig(), 16, 12)
    assert quarter.rgb.shape == (12, 16, 3) and quarter.depth_m.shape == (12, 16)
    torch.testing.assert_close(quarter.depth_m, torch.full((12, 16), 1.5))
    assert np.nonzero((quarter.pixel_weight > 1).any(dim=1).numpy())[0].tolist() == [4, 5, 6]


def test_window_is_current_recent_and_random_older():
    store = KeyframeStore()
    camera = Camera(fx=10, fy=10, cx=1.5, cy=1.5, width=4, height=4)
    for kf_id in range(10):
        store.add(make_keyframe(kf_id, np.zeros((4, 4, 3), np.uint8), np.ones((4, 4), np.float32), None,
                                np.eye(4), None, camera, camera, MappingConfig()))
    window = store.window(9, 3, 2, torch.Generator().manual_seed(0))
    assert window[:4] == [9, 6, 7, 8]
    assert len(window) == 6 and all(k < 6 for k in window[4:]) and len(set(window)) == 6
    assert store.window(9, 3, 2, torch.Generator().manual_seed(0)) == window
    assert store.window(0, 3, 2, torch.Generator())[0] == 0
    assert store.window(3, 0, 0, torch.Generator()) == [3]
    again = KeyframeStore()
    again.load_state_dict(store.state_dict())
    assert again.ids == store.ids and again.nbytes() == store.nbytes() == 10 * (48 + 64)
