"""Native line fusion vs its numpy twin: fragments of drawn lines and real EDLines output."""

import cv2
import numpy as np
import pytest

from mgslam.ops.fusion import fuse_segments, fuse_segments_reference

CRITERIA = dict(max_angle_deg=1.0, max_gap_px=10.0, max_perp_px=1.5, max_overlap_px=0.5, max_rounds=4)


def _fragments(rng, n_lines: int) -> np.ndarray:
    """Lines broken into 1-6 pieces with small gaps, jitter and random piece direction."""
    out = []
    for _ in range(n_lines):
        p0 = rng.uniform(0, 600, 2)
        u = np.array([np.cos(a := rng.uniform(0, np.pi)), np.sin(a)])
        s = 0.0
        for _ in range(rng.integers(1, 7)):
            length = rng.uniform(8, 60)
            a, b = p0 + s * u, p0 + (s + length) * u
            a, b = a + rng.normal(0, 0.3, 2), b + rng.normal(0, 0.3, 2)
            out.append(np.concatenate([a, b] if rng.random() < 0.5 else [b, a]))
            s += length + rng.uniform(-1, 12)
    return rng.permutation(np.array(out, np.float32))


def _assert_same(segs: np.ndarray) -> None:
    native = fuse_segments(segs, **CRITERIA)
    reference = fuse_segments_reference(segs, **CRITERIA)
    assert native.shape == reference.shape and native.dtype == np.float32
    np.testing.assert_allclose(native, reference, atol=1e-3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_native_matches_numpy_twin_on_fragments(seed):
    segs = _fragments(np.random.default_rng(seed), 60)
    assert len(fuse_segments(segs, **CRITERIA)) < len(segs)
    _assert_same(segs)


def test_native_matches_numpy_twin_on_edlines(shared_sequence):
    from mgslam.config.features import LineConfig
    from mgslam.datasets import open_sequence
    from mgslam.features.lines import LineDetector, octave_pyramid

    seq = open_sequence(shared_sequence("icl_office_kt0"))
    detector = LineDetector(LineConfig())
    for index in (0, 150, 300):
        gray = cv2.cvtColor(seq[index].rgb, cv2.COLOR_RGB2GRAY)
        for segs in detector.detect(octave_pyramid(gray, 2, 2)):
            _assert_same(segs)


def test_degenerate_input():
    for segs in (np.zeros((0, 4), np.float32), np.array([[1, 2, 3, 4]], np.float32)):
        np.testing.assert_array_equal(fuse_segments(segs, **CRITERIA), segs)
    # Zero-length and duplicate segments never merge into NaN.
    segs = np.array([[5, 5, 5, 5], [5, 5, 5, 5], [0, 0, 50, 0], [0, 0, 50, 0]], np.float32)
    out = fuse_segments(segs, **CRITERIA)
    assert np.isfinite(out).all()
    _assert_same(segs)
    with pytest.raises(ValueError, match="K×4"):
        fuse_segments(np.zeros(6, np.float32), **CRITERIA)
