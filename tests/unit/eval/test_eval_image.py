import numpy as np
import pytest
import torch

from mgslam.errors import EvaluationError
from mgslam.eval import lpips as lpips_module
from mgslam.eval.image import (
    LPIPS_NOT_AVAILABLE,
    ImageMetrics,
    depth_l1_cm,
    evaluate_view,
    format_rendering_table,
    psnr,
    ssim,
    ssim_map,
)


def _reference_ssim_map(a, b, size=11, sigma=1.5):
    """Straightforward SSIM: zero-padded images, one explicit weighted window per pixel."""
    offsets = np.arange(size) - size // 2
    g = np.exp(-(offsets**2) / (2 * sigma**2))
    window = np.outer(g, g) / np.outer(g, g).sum()
    pad = size // 2
    height, width, channels = a.shape
    pa = np.pad(a, ((pad, pad), (pad, pad), (0, 0)))
    pb = np.pad(b, ((pad, pad), (pad, pad), (0, 0)))
    out = np.zeros_like(a)
    for y in range(height):
        for x in range(width):
            for c in range(channels):
                wa = pa[y : y + size, x : x + size, c]
                wb = pb[y : y + size, x : x + size, c]
                mu_a, mu_b = np.sum(window * wa), np.sum(window * wb)
                var_a = np.sum(window * wa * wa) - mu_a**2
                var_b = np.sum(window * wb * wb) - mu_b**2
                cov = np.sum(window * wa * wb) - mu_a * mu_b
                c1, c2 = 0.01**2, 0.03**2
                out[y, x, c] = ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / (
                    (mu_a**2 + mu_b**2 + c1) * (var_a + var_b + c2)
                )
    return out


def test_psnr_of_a_known_mse(rng):
    reference = rng.uniform(0.2, 0.8, size=(30, 40, 3))
    assert psnr(reference + 0.1, reference) == pytest.approx(20.0, abs=1e-9)  # MSE 0.01
    mask = np.zeros((30, 40), dtype=bool)
    mask[5:20, 10:30] = True
    rendered = reference + np.where(mask[..., None], 0.01, 0.3)
    assert psnr(rendered, reference, mask) == pytest.approx(40.0, abs=1e-9)  # MSE 1e-4 on the mask
    ref_u8 = rng.integers(0, 250, size=(8, 8, 3), dtype=np.uint8)
    assert psnr(ref_u8 + 5, ref_u8) == pytest.approx(20 * np.log10(255 / 5), abs=1e-9)
    assert psnr(reference, reference) == float("inf")


def test_ssim_is_one_for_identical_images(rng):
    image = rng.uniform(size=(32, 48, 3))
    assert ssim(image, image) == pytest.approx(1.0, abs=1e-12)
    assert ssim(image[..., 0], image[..., 0]) == pytest.approx(1.0, abs=1e-12)


def test_ssim_matches_a_straightforward_implementation(rng):
    a = rng.uniform(size=(18, 23, 3))
    b = np.clip(a + rng.normal(0, 0.1, size=a.shape), 0, 1)
    expected = _reference_ssim_map(a, b)
    np.testing.assert_allclose(ssim_map(a, b), expected, atol=1e-10)
    mask = rng.uniform(size=(18, 23)) > 0.4
    assert ssim(a, b, mask) == pytest.approx(expected[mask].mean(), abs=1e-10)
    assert 0.5 < ssim(a, b) < 0.99


def test_ssim_uint8_input_is_scaled_to_unit_range(rng):
    a = rng.integers(0, 256, size=(16, 16, 3), dtype=np.uint8)
    b = rng.integers(0, 256, size=(16, 16, 3), dtype=np.uint8)
    assert ssim(a, b) == pytest.approx(ssim(a / 255.0, b / 255.0), abs=1e-12)


def test_depth_l1_on_pixels_valid_in_both():
    reference = np.full((10, 12), 2.0, dtype=np.float32)
    rendered = np.full((10, 12), 2.03, dtype=np.float32)
    rendered[0, :] = 0.0  # invalid in the rendering
    reference[1, :] = 0.0  # invalid in the reference
    rendered[2, :] = 7.0
    reference[2, :] = np.nan
    assert depth_l1_cm(rendered, reference) == pytest.approx(3.0, abs=1e-4)
    mask = np.zeros((10, 12), dtype=bool)
    mask[5, 5] = True
    assert depth_l1_cm(rendered, reference, mask) == pytest.approx(3.0, abs=1e-4)
    with pytest.raises(EvaluationError, match="no pixel"):
        depth_l1_cm(np.zeros((4, 4)), np.ones((4, 4)))


@pytest.mark.parametrize(
    ("a", "b"),
    [
        (np.zeros((4, 4, 3)), np.zeros((4, 5, 3))),
        (np.full((4, 4), np.nan), np.zeros((4, 4))),
        (np.zeros((4, 4), dtype=np.int32), np.zeros((4, 4), dtype=np.int32)),
    ],
)
def test_bad_images_raise(a, b):
    with pytest.raises(EvaluationError):
        psnr(a, b)


@pytest.fixture
def no_lpips_weights(tmp_path, monkeypatch):
    """A search path with nothing in it (no env dir, empty torch hub cache)."""
    monkeypatch.delenv("MGSLAM_LPIPS_DIR", raising=False)
    monkeypatch.setattr(torch.hub, "get_dir", lambda: str(tmp_path / "hub"))
    return tmp_path


def _write_random_lpips_weights(directory, seed=0):
    torch.manual_seed(seed)
    model = lpips_module.LpipsAlex()
    backbone = {}
    for conv, index in zip(model.convs, (0, 3, 6, 8, 10), strict=True):
        backbone[f"features.{index}.weight"] = conv.weight.detach().clone()
        backbone[f"features.{index}.bias"] = conv.bias.detach().clone()
    heads = {
        f"lin{k}.model.1.weight": head.weight.detach().abs().clone() for k, head in enumerate(model.heads)
    }
    directory.mkdir(parents=True, exist_ok=True)
    torch.save(backbone, directory / lpips_module.BACKBONE_FILE)
    torch.save(heads, directory / lpips_module.HEADS_FILE)


def test_lpips_is_none_without_weights_and_reports_say_so(no_lpips_weights, rng):
    image = rng.integers(0, 256, size=(64, 64, 3), dtype=np.uint8)
    assert lpips_module.lpips_distance(image, image) is None
    metrics = evaluate_view(image, image)
    assert metrics.lpips is None and metrics.psnr_db == float("inf")
    table = format_rendering_table({"training views": [metrics]})
    assert LPIPS_NOT_AVAILABLE in table and "protocol:" in table


def test_lpips_with_local_weights(no_lpips_weights, rng, monkeypatch):
    weights_dir = no_lpips_weights / "lpips"
    _write_random_lpips_weights(weights_dir)
    a = rng.integers(0, 256, size=(64, 80, 3), dtype=np.uint8)
    b = np.clip(a.astype(int) + rng.integers(-40, 40, size=a.shape), 0, 255).astype(np.uint8)
    assert lpips_module.lpips_distance(a, a, weights_dir=weights_dir) == pytest.approx(0.0, abs=1e-7)
    d_ab = lpips_module.lpips_distance(a, b, weights_dir=weights_dir)
    assert d_ab > 0
    assert lpips_module.lpips_distance(b, a, weights_dir=weights_dir) == pytest.approx(d_ab, rel=1e-5)
    # Also found through the environment variable, and used by evaluate_view.
    monkeypatch.setenv("MGSLAM_LPIPS_DIR", str(weights_dir))
    assert evaluate_view(a, b).lpips == pytest.approx(d_ab, rel=1e-6)


def test_lpips_rejects_weights_of_the_wrong_shape(no_lpips_weights, rng):
    weights_dir = no_lpips_weights / "bad"
    _write_random_lpips_weights(weights_dir)
    torch.save({"lin0.model.1.weight": torch.zeros(1, 3, 1, 1)}, weights_dir / lpips_module.HEADS_FILE)
    image = rng.integers(0, 256, size=(64, 64, 3), dtype=np.uint8)
    with pytest.raises(EvaluationError, match="lin0"):
        lpips_module.lpips_distance(image, image, weights_dir=weights_dir)


def test_rendering_table_means_per_group():
    views = [ImageMetrics(30.0, 0.9, 1.0, None), ImageMetrics(20.0, 0.7, 3.0, None)]
    table = format_rendering_table({"non-keyframes": views, "empty": []})
    row = next(line for line in table.splitlines() if line.startswith("non-keyframes"))
    assert row.split()[1:5] == ["2", "25.000", "0.8000", "n/a"] and row.split()[-1] == "2.000"
    assert "empty" not in table
