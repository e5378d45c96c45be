import dataclasses

import pytest

from mgslam.config import config_from_dict, config_to_dict, dump_yaml
from mgslam.config.slam import SLAM_PRESETS, SlamConfig, slam_preset
from mgslam.errors import ConfigError


@pytest.mark.parametrize("name", SLAM_PRESETS)
def test_every_preset_round_trips_through_its_dict(name):
    config = slam_preset(name)
    assert config_from_dict(SlamConfig, config_to_dict(config)) == config
    assert "mapping:" in dump_yaml(config)


def test_preview_maps_faster_than_default():
    assert (
        slam_preset("preview").mapping.iters_per_keyframe < slam_preset("default").mapping.iters_per_keyframe
    )


def test_bad_values_are_named():
    with pytest.raises(ConfigError, match=r"SlamConfig\.mode"):
        dataclasses.replace(SlamConfig(), mode="fastest")
    with pytest.raises(ConfigError, match="unknown preset"):
        slam_preset("nope")
