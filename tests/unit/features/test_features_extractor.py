"""The Extractor: bad input, threaded == sequential, presets and config validation."""

import dataclasses

import cv2
import feature_scenes as fs
import numpy as np
import pytest

from mgslam.config import config_from_dict, config_to_dict
from mgslam.config.features import FeatureConfig, LineConfig, OrbConfig, feature_preset
from mgslam.errors import ConfigError, MgslamError
from mgslam.features import Extractor, FeatureInputError, extract
from mgslam.features.lines import LineDetector

CAM = fs.CAMERA


@pytest.fixture(scope="module")
def frame():
    return fs.render(fs.office_scene(), fs.look_pose(3.0, (0.1, 0.0, 0.2)))


@pytest.mark.parametrize(
    "image, message",
    [
        (np.zeros((0, 0, 3), np.uint8), "empty"),
        (np.zeros((480, 640), np.uint8), "H×W×3 RGB"),
        (np.zeros((480, 640, 4), np.uint8), "H×W×3 RGB"),
        (np.zeros((480, 640, 3), np.float32), "uint8"),
        (np.zeros((240, 320, 3), np.uint8), "camera is 640x480"),
    ],
)
def test_bad_images_raise_a_named_error(image, message):
    with pytest.raises(FeatureInputError, match=message) as info:
        extract(image, None, CAM)
    assert isinstance(info.value, MgslamError)


def test_bad_depth_raises_or_is_cleaned(frame):
    rgb, depth = frame
    with pytest.raises(FeatureInputError, match="does not match"):
        extract(rgb, depth[:100], CAM)
    with pytest.raises(FeatureInputError, match="float metres"):
        extract(rgb, (depth * 1000).astype(np.uint16), CAM)
    bad = depth.copy()
    bad[:, :320] = np.nan
    bad[:50] = -1.0
    f = extract(rgb, bad, CAM)
    assert np.all(np.isfinite(f.points.points_in_cam)) and np.all(np.isfinite(f.lines.endpoints_in_cam))
    assert not np.any(f.points.has_depth & (f.points.keypoints_px[:, 0] < 318))


def test_all_zero_depth_and_blank_images_give_empty_results(frame):
    rgb, _ = frame
    f = extract(rgb, np.zeros((480, 640), np.float32), CAM)
    assert len(f.points) > 100 and len(f.lines) > 10
    assert not f.points.has_depth.any() and not f.lines.valid_3d.any()
    for blank in (np.zeros((480, 640, 3), np.uint8), np.full((480, 640, 3), 255, np.uint8)):
        f = extract(blank, np.ones((480, 640), np.float32), CAM)
        assert len(f.points) == 0 and len(f.lines) == 0
        assert f.points.descriptors.shape == (0, 32) and f.lines.endpoints_in_cam.shape == (0, 6)
    f = extract(rgb, None, CAM)
    assert not f.points.has_depth.any()


def test_threaded_equals_sequential(frame):
    rgb, depth = frame
    base = FeatureConfig(orb=OrbConfig(n_features=800))
    with Extractor(base) as threaded, Extractor(dataclasses.replace(base, threaded=False)) as sequential:
        a = threaded.extract(rgb, depth, CAM)
        b = sequential.extract(rgb, depth, CAM)
    for name in ("keypoints_px", "descriptors", "points_in_cam"):
        np.testing.assert_array_equal(getattr(a.points, name), getattr(b.points, name))
    for name in ("endpoints_px", "descriptors", "endpoints_in_cam", "valid_3d"):
        np.testing.assert_array_equal(getattr(a.lines, name), getattr(b.lines, name))
    assert {"points", "line_detect", "line_fusion", "line_describe", "line_depth", "total"} <= set(
        a.timings_ms
    )


def test_points_only_and_line_limits(frame):
    rgb, depth = frame
    f = extract(rgb, depth, CAM, dataclasses.replace(FeatureConfig(), use_lines=False))
    assert len(f.lines) == 0 and len(f.points) > 0
    config = FeatureConfig()
    few = dataclasses.replace(config, lines=dataclasses.replace(config.lines, n_lines=5))
    g = extract(rgb, depth, CAM, few)
    assert len(g.lines) == 5
    assert np.all(np.diff(g.lines.length_px) <= 1e-3)  # longest first
    lsd = dataclasses.replace(config, lines=dataclasses.replace(config.lines, detector="lsd"))
    h = extract(rgb, depth, CAM, lsd)
    assert len(h.lines) >= 10 and h.lines.valid_3d.mean() > 0.7


def test_presets_and_config_round_trip():
    default, fast = feature_preset("default"), feature_preset("fast")
    assert (default.orb.n_features, default.orb.n_levels, default.orb.scale_factor) == (4000, 8, 1.2)
    assert (default.lines.n_lines, default.lines.min_length_rel) == (200, 0.08)
    assert default.fusion.max_angle_deg == 1.0 and default.fusion.max_gap_px == 10.0
    assert fast.orb.n_features < default.orb.n_features
    assert config_from_dict(FeatureConfig, config_to_dict(fast)) == fast
    with pytest.raises(ConfigError, match="unknown feature preset"):
        feature_preset("turbo")
    with pytest.raises(ConfigError, match=r"OrbConfig\.scale_factor"):
        OrbConfig(scale_factor=0.9)
    with pytest.raises(ConfigError, match="detector"):
        config_from_dict(FeatureConfig, {"lines": {"detector": "hough"}})


def test_lsd_is_the_fallback_without_ximgproc(monkeypatch, frame, caplog):
    monkeypatch.setattr(cv2, "ximgproc", None)
    detector = LineDetector(LineConfig())
    assert detector.detector == "lsd" and "using LSD" in caplog.text
    segs = detector.detect([np.ascontiguousarray(frame[0][..., 0])])[0]
    assert segs.shape[1] == 4 and len(segs) > 10
