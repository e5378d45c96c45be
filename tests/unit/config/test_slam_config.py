import dataclasses
import re

import pytest

from mgslam.config import config_from_dict, config_to_dict, dump_yaml
from mgslam.config.slam import SLAM_PRESETS, SlamConfig, load_config, slam_preset
from mgslam.errors import ConfigError


def _write(path, text: str | bytes):
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("name", SLAM_PRESETS)
def test_every_preset_round_trips_through_its_run_config_file(name, tmp_path):
    config = slam_preset(name)
    assert config.preset == name
    assert dump_yaml(config).startswith(f"preset: {name}\n")
    assert load_config(_write(tmp_path / "config.yaml", dump_yaml(config))) == config
    assert config_from_dict(SlamConfig, config_to_dict(config)) == config
    # a changed run config reloads to exactly itself too (every key is in the file)
    changed = dataclasses.replace(
        config,
        seed=7,
        mapping=dataclasses.replace(config.mapping, lr_scale=1.25e-3, background=(0.0, 0.5, 1.0)),
        dataset=dataclasses.replace(config.dataset, depth_scale=1000.0),
    )
    assert load_config(_write(tmp_path / "changed.yaml", dump_yaml(changed))) == changed


def test_a_partial_file_changes_only_its_keys_of_the_preset(tmp_path):
    """Reproducer: `mapping: {iters_per_keyframe: 60}` used to reset resolution_scale 0.5 -> 1.0,
    refine_iters 600 -> 1500 and lambda_depth 0.5 -> 0.1 (the class defaults)."""
    preset = slam_preset("default")
    loaded = load_config(_write(tmp_path / "c.yaml", "mapping: {iters_per_keyframe: 61}\n"))
    assert loaded == dataclasses.replace(
        preset, mapping=dataclasses.replace(preset.mapping, iters_per_keyframe=61)
    )


def test_a_nested_feature_key_keeps_the_preset_feature_counts(tmp_path):
    """Reproducer: `tracking.features.orb.fast_threshold: 20` used to turn 1500 points into 4000."""
    text = "tracking:\n  features:\n    orb:\n      fast_threshold: 25\n"
    loaded = load_config(_write(tmp_path / "c.yaml", text))
    assert loaded.tracking.features.orb.n_features == 1500
    assert loaded.tracking.features.orb.fast_threshold == 25
    assert loaded.tracking.features.lines == slam_preset("default").tracking.features.lines


def test_the_file_names_its_preset(tmp_path):
    loaded = load_config(_write(tmp_path / "c.yaml", "preset: paper\nmapping: {iters_per_keyframe: 61}\n"))
    paper = slam_preset("paper")
    assert loaded == dataclasses.replace(
        paper, mapping=dataclasses.replace(paper.mapping, iters_per_keyframe=61)
    )
    assert load_config(_write(tmp_path / "d.yaml", "seed: 3\n"), preset="preview").mapping.refine_iters == 50
    with pytest.raises(ConfigError, match=r"c.yaml: preset: the file starts from 'paper' but --preset asks"):
        load_config(tmp_path / "c.yaml", preset="default")
    with pytest.raises(ConfigError, match=r"e.yaml: preset: must be one of default, paper, preview, got 'x'"):
        load_config(_write(tmp_path / "e.yaml", "preset: x\n"))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        # types (reproducers: `seed: 1.5` and `mapping_enabled: 'no'` were accepted, the latter truthy)
        (
            "mapping:\n  iters_per_keyframe: lots\n",
            r"mapping.iters_per_keyframe: must be an integer >= 0, got 'lots'",
        ),
        ("seed: 1.5\n", r"seed: must be an integer in \[0, 4294967296\), got 1.5"),
        ("seed: -1\n", r"seed: must be an integer in \[0, 4294967296\), got -1"),
        ("seed: 18446744073709551616\n", r"seed: must be an integer in \[0, 4294967296\)"),
        ("mapping_enabled: 'no'\n", r"mapping_enabled: must be true or false, got 'no'"),
        ("mode: fastest\n", r"mode: must be one of 'offline', 'realtime', got 'fastest'"),
        ("mapping: {backend: cuda}\n", r"mapping.backend: must be one of 'auto', 'cpu', 'torch', 'gsplat'"),
        ("dataset: {depth_scale: 0}\n", r"dataset.depth_scale: must be null or a number > 0, got 0.0"),
        (
            "tracking: {kf_min_frames: 40}\n",
            r"tracking.kf_min_frames: must be <= kf_max_frames \(30\), got 40",
        ),
        (
            "tracking: {features: {lines: {detector: hough}}}\n",
            r"tracking.features.lines.detector: must be one",
        ),
        # YAML tags that yield non-numbers
        (
            "mapping:\n  lr_scale: !!timestamp 2001-12-14\n",
            r"mapping.lr_scale: must be a number >= 0, got datetime",
        ),
        (
            "mapping:\n  lr_scale: !!binary aGVsbG8=\n",
            r"mapping.lr_scale: must be a number >= 0, got b'hello'",
        ),
        (
            "mapping:\n  lr_scale: !!float 481,2\n",
            r"line 2: not valid YAML \(!!float '481,2' is not a valid float",
        ),
        (
            "mapping:\n  iters_per_keyframe: !!int 0x1g\n",
            r"line 2: not valid YAML \(!!int '0x1g' is not a valid int",
        ),
        (
            "!!python/object/apply:os.system [echo hi]\n",
            r"line 1: not valid YAML \(could not determine a constructor",
        ),
        # syntax, structure
        ("mapping:\n  lr_scale: [1, 2\n", r"line 3: not valid YAML \(while parsing a flow sequence"),
        ("seed: 1\n  mode: x\n", r"line 2: not valid YAML"),
        ("- 1\n- 2\n", r"expected a mapping of config keys at the top level, got \[1, 2\]"),
        ("mapping: {iters: 3}\n", r"mapping: unknown key\(s\) iters; did you mean iters_per_keyframe\?"),
    ],
)
def test_bad_config_files_are_one_sentence_naming_the_file(tmp_path, text, message):
    path = _write(tmp_path / "config.yaml", text)
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(path))}: {message}") as info:
        load_config(path)
    assert "\n" not in str(info.value)


def test_non_utf8_config_names_the_line_and_byte(tmp_path):
    path = _write(tmp_path / "config.yaml", b"seed: 1\n# caf\xe9\n")
    with pytest.raises(ConfigError, match=r"config.yaml: line 2: not UTF-8 text \(byte 0xe9 at offset 13\)"):
        load_config(path)


def test_exponent_floats_without_a_dot_are_numbers(tmp_path):
    """PyYAML (YAML 1.1) reads `1e-3` as a string; the loader reads it as YAML 1.2 does."""
    loaded = load_config(_write(tmp_path / "c.yaml", "mapping: {lr_scale: 1e-3, lr_color: 2E-3}\n"))
    assert (loaded.mapping.lr_scale, loaded.mapping.lr_color) == (1e-3, 2e-3)


def test_an_empty_file_is_the_preset(tmp_path):
    assert load_config(_write(tmp_path / "c.yaml", "")) == slam_preset("default")


def test_preview_maps_faster_than_default():
    assert (
        slam_preset("preview").mapping.iters_per_keyframe < slam_preset("default").mapping.iters_per_keyframe
    )


def test_bad_values_are_named():
    with pytest.raises(ConfigError, match=r"SlamConfig\.mode"):
        dataclasses.replace(SlamConfig(), mode="fastest")
    with pytest.raises(ConfigError, match=r"SlamConfig\.seed: must be an integer"):
        dataclasses.replace(SlamConfig(), seed=1.5)
    with pytest.raises(ConfigError, match="unknown preset"):
        slam_preset("nope")
