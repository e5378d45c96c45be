"""LBD descriptors: native vs numpy twin, endpoint order, brightness and rotation, border, empty."""

import cv2
import numpy as np
import pytest

from mgslam.ops.lbd import BAND_PAIRS, N_BYTES, N_FLOATS, lbd_describe, lbd_describe_reference

H, W = 240, 320


@pytest.fixture(scope="module")
def image() -> np.ndarray:
    """A drawn scene (values in [10, 215]: an offset of 40 does not saturate)."""
    img = np.full((H, W), 70, np.uint8)
    cv2.rectangle(img, (40, 30), (150, 120), 190, -1)
    cv2.fillPoly(img, [np.array([[200, 40], [300, 90], [230, 200]], np.int32)], 140)
    cv2.rectangle(img, (60, 150), (180, 220), 25, -1)
    cv2.line(img, (10, 230), (310, 140), 120, 3)
    noise = np.random.default_rng(0).normal(0, 6, img.shape)
    img = cv2.GaussianBlur(np.clip(img + noise, 10, 215).astype(np.uint8), (3, 3), 0.8)
    return img


# Edges of the drawn shapes (x0, y0, x1, y1).
EDGES = np.array(
    [
        [40, 30, 150, 30],
        [150, 30, 150, 120],
        [40, 120, 150, 120],
        [40, 30, 40, 120],
        [200, 40, 300, 90],
        [300, 90, 230, 200],
        [230, 200, 200, 40],
        [60, 150, 180, 150],
        [180, 150, 180, 220],
        [10, 230, 310, 140],
    ],
    np.float32,
)


def _random_segments(rng, n: int) -> np.ndarray:
    p0 = rng.uniform([-20, -20], [W + 20, H + 20], (n, 2))
    angle = rng.uniform(0, 2 * np.pi, n)
    length = rng.uniform(0, 150, n)
    p1 = p0 + length[:, None] * np.stack([np.cos(angle), np.sin(angle)], 1)
    return np.concatenate([p0, p1], 1).astype(np.float32)


def _hamming(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.unpackbits(a ^ b, axis=-1).sum(-1)


@pytest.mark.parametrize("band_width", [7, 5])
def test_native_matches_numpy_twin(image, rng, band_width):
    segs = np.concatenate([EDGES, _random_segments(rng, 40), [[5, 5, 5.5, 5], [np.nan, 1, 2, 3]]])
    bits, valid, floats = lbd_describe(image, segs, band_width=band_width)
    ref_bits, ref_valid, ref_floats = lbd_describe_reference(image, segs, band_width=band_width)
    np.testing.assert_array_equal(valid, ref_valid)
    assert valid[: len(EDGES)].all() and 20 < valid.sum() < len(segs)
    np.testing.assert_allclose(floats, ref_floats, atol=2e-5)
    # Bits may differ only where the two compared components are equal to float tolerance.
    pairs = np.array(BAND_PAIRS)
    f = ref_floats.reshape(-1, 9, 8)
    ambiguous = np.abs(f[:, pairs[:, 0]] - f[:, pairs[:, 1]]) < 1e-4  # K×32×8, byte p bit q
    differ = np.unpackbits(bits ^ ref_bits, axis=1, bitorder="little").reshape(-1, 32, 8).astype(bool)
    assert not (differ & ~ambiguous).any()
    assert not bits[~valid].any() and not floats[~valid].any()


def test_descriptor_layout_is_normalised(image):
    _, valid, floats = lbd_describe(image, EDGES)
    f = floats[valid].reshape(-1, 9, 8)
    for half in (f[:, :, :4], f[:, :, 4:]):
        np.testing.assert_allclose(np.linalg.norm(half.reshape(len(f), -1), axis=1), 1.0, rtol=1e-5)
        assert half.min() >= 0


def test_reversed_endpoints_give_the_same_descriptor(image, rng):
    segs = np.concatenate([EDGES, _random_segments(rng, 20)])
    a = lbd_describe(image, segs)
    b = lbd_describe(image, segs[:, [2, 3, 0, 1]])
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_brightness_offset_does_not_change_the_descriptor(image):
    bits, valid, floats = lbd_describe(image, EDGES)
    bits2, valid2, floats2 = lbd_describe(image + np.uint8(40), EDGES)
    np.testing.assert_array_equal(valid, valid2)
    np.testing.assert_allclose(floats, floats2, atol=1e-5)
    assert _hamming(bits, bits2).max() <= 2


def test_rotation_about_the_segment_centre(image, rng):
    # np.rot90 maps pixel (x, y) to (y, W - 1 - x); the descriptor follows the segment's polarity.
    rotated = np.ascontiguousarray(np.rot90(image))
    segs = EDGES
    turned = np.stack([segs[:, 1], W - 1 - segs[:, 0], segs[:, 3], W - 1 - segs[:, 2]], 1)
    bits, valid, _ = lbd_describe(image, segs)
    bits_r, valid_r, _ = lbd_describe(rotated, turned)
    assert valid.all() and valid_r.all()
    same = _hamming(bits, bits_r)
    random_bits, random_valid, _ = lbd_describe(image, _random_segments(rng, 40))
    others = _hamming(bits_r[:, None], random_bits[random_valid][None, :])
    print(f"rot90: Hamming {same.max()} (max) vs random segments {np.median(others)} (median)")
    assert same.max() <= 4 and np.median(others) > 60
    # A 30-degree rotation resamples the image: still far closer than other segments.
    centre = ((W - 1) / 2, (H - 1) / 2)
    m = cv2.getRotationMatrix2D(centre, 30, 1.0)
    warped = cv2.warpAffine(image, m, (W, H), flags=cv2.INTER_LINEAR, borderValue=70)
    moved = np.concatenate([segs[:, :2] @ m[:, :2].T + m[:, 2], segs[:, 2:] @ m[:, :2].T + m[:, 2]], 1)
    bits_w, valid_w, _ = lbd_describe(warped, moved.astype(np.float32))
    ok = valid_w
    assert ok.sum() >= 8 and np.median(_hamming(bits[ok], bits_w[ok])) < 25


def test_distinct_segments_in_a_real_image_are_far_apart(shared_sequence):
    from mgslam.config.features import LineConfig, LineFusionConfig
    from mgslam.datasets import open_sequence
    from mgslam.features.fusion import fuse_segments
    from mgslam.features.lines import LineDetector

    seq = open_sequence(shared_sequence("icl_office_kt0"))
    gray = cv2.cvtColor(seq[0].rgb, cv2.COLOR_RGB2GRAY)
    segs = fuse_segments(LineDetector(LineConfig()).detect([gray])[0], LineFusionConfig())
    segs = segs[np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]) > 40]
    bits, valid, _ = lbd_describe(gray, segs)
    assert len(segs) > 50 and valid.mean() > 0.9
    d = _hamming(bits[valid][:, None], bits[valid][None, :])[np.triu_indices(int(valid.sum()), 1)]
    assert np.median(d) > 75 and np.mean(d < 30) < 0.02


def test_border_degenerate_and_blank_segments_are_invalid(image):
    segs = np.array(
        [
            [100, 100, 200, 100],  # valid
            [400, 50, 500, 60],  # off the image
            [20, 0.5, 300, 0.5],  # along the border: half of its region is off the image
            [-30, 100, -5, 150],  # just left of the image
            [50, 50, 51, 50],  # 1 px long
            [np.nan, 10, 20, 30],
            [-1e9, 5, 1e9, 5],  # far longer than the image
            [np.inf, 0, 0, 0],
        ],
        np.float32,
    )
    bits, valid, floats = lbd_describe(image, segs)
    assert valid.tolist() == [True] + [False] * 7
    assert not bits[1:].any() and not floats[1:].any()
    _, valid, _ = lbd_describe(np.full((H, W), 90, np.uint8), segs[:1])  # no gradient
    assert not valid.any()
    for tiny in (np.zeros((1, 1), np.uint8), np.zeros((1, 50), np.uint8)):
        _, valid, _ = lbd_describe(tiny, segs[:2])
        assert not valid.any()


def test_empty_input_and_bad_input(image):
    bits, valid, floats = lbd_describe(image, np.zeros((0, 4), np.float32))
    assert bits.shape == (0, N_BYTES) and valid.shape == (0,) and floats.shape == (0, N_FLOATS)
    with pytest.raises(ValueError, match="H×W uint8"):
        lbd_describe(image.astype(np.float32), EDGES)
    with pytest.raises(ValueError, match="band_width"):
        lbd_describe(image, EDGES, band_width=0)


def test_threads_give_the_same_result(image, rng):
    segs = np.concatenate([EDGES, _random_segments(rng, 30)])
    for x, y in zip(lbd_describe(image, segs), lbd_describe(image, segs, n_threads=2), strict=True):
        np.testing.assert_array_equal(x, y)
