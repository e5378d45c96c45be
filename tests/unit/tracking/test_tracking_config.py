"""TrackingConfig: documented fields, validation, presets, YAML round trip."""

from __future__ import annotations

import dataclasses

import pytest

from mgslam.config import config_from_dict, config_to_dict, dump_yaml
from mgslam.config.tracking import TRACKING_PRESETS, TrackingConfig, tracking_preset
from mgslam.errors import ConfigError


def test_every_field_is_documented():
    for f in dataclasses.fields(TrackingConfig):
        assert f.metadata.get("doc"), f.name


def test_presets_and_round_trip():
    assert set(TRACKING_PRESETS) == {"default", "paper"}
    assert tracking_preset("default").features.orb.n_features == 1500
    assert tracking_preset("paper").features.orb.n_features == 4000
    config = tracking_preset("paper")
    assert config_from_dict(TrackingConfig, config_to_dict(config)) == config
    assert "line_beta" in dump_yaml(config)
    with pytest.raises(ConfigError, match="unknown tracking preset"):
        tracking_preset("turbo")


@pytest.mark.parametrize(
    ("field", "value"),
    [("line_beta", 1.5), ("pose_rounds", 0), ("kf_ref_ratio", 0.0), ("min_pose_inliers", 1)],
)
def test_bad_values_name_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        TrackingConfig(**{field: value})
