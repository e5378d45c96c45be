"""`mgslam run` / `mgslam demo` --config: a partial file onto its preset, overrides saved with the run."""

from __future__ import annotations

import dataclasses

import pytest

from mgslam.cli import main
from mgslam.config.slam import load_config, slam_preset
from mgslam.errors import DatasetError


def _write(path, text):
    path.write_text(text, encoding="utf-8")
    return path


def test_run_saves_the_dataset_overrides_and_its_config_reloads_exactly(small_room, tmp_path, capsys):
    partial = _write(tmp_path / "partial.yaml", "preset: preview\nmapping_enabled: false\n")
    out = tmp_path / "run"
    argv = ["run", str(small_room), "--config", str(partial), "--depth-scale", "5000", "--max-frames", "4"]
    assert main([*argv, "--out", str(out), "--no-eval", "--no-progress"]) == 0
    expected = dataclasses.replace(
        slam_preset("preview"),
        mapping_enabled=False,
        max_frames=4,
        dataset=dataclasses.replace(slam_preset("preview").dataset, depth_scale=5000.0),
    )
    saved = load_config(out / "config.yaml")
    assert saved == expected
    assert "depth_scale: 5000.0" in (out / "config.yaml").read_text()


def test_run_opens_the_sequence_with_the_config_dataset_settings(tmp_path, monkeypatch):
    """Reproducer: --depth-scale went to open_sequence only and was lost from the run's config."""
    seen = {}

    def fake_open_sequence(path, **kwargs):
        seen.update(kwargs)
        raise DatasetError(f"{path}: stop here")

    monkeypatch.setattr("mgslam.datasets.open_sequence", fake_open_sequence)
    config = _write(tmp_path / "c.yaml", "dataset: {depth_scale: 1000, undistort: false}\n")
    assert main(["run", str(tmp_path), "--config", str(config)]) == 2
    assert seen["depth_scale"] == 1000.0 and seen["undistort"] is False
    assert main(["run", str(tmp_path), "--config", str(config), "--depth-scale", "4000"]) == 2
    assert seen["depth_scale"] == 4000.0 and seen["undistort"] is False


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("seed: 1.5\n", "c.yaml: seed: must be an integer in [0, 4294967296), got 1.5"),
        ("mapping_enabled: 'no'\n", "c.yaml: mapping_enabled: must be true or false, got 'no'"),
        ("preset: paper\n", "c.yaml: preset: the file starts from 'paper' but --preset asks for 'preview'"),
    ],
)
def test_bad_config_is_one_line_and_exit_2(tmp_path, capsys, text, message):
    config = _write(tmp_path / "c.yaml", text)
    assert main(["run", str(tmp_path), "--config", str(config), "--preset", "preview"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_seed_override_out_of_range_is_exit_2(tmp_path, capsys):
    assert main(["run", str(tmp_path), "--seed", "-1"]) == 2
    assert "--seed: must be a whole number from 0 to 4294967295 (2^32 - 1), got -1" in capsys.readouterr().err


def test_demo_uses_its_config(tmp_path, capsys):
    """Reproducer: `mgslam demo --config` did not exist / was ignored (the preset alone was used)."""
    config = _write(tmp_path / "c.yaml", "preset: preview\nmapping_enabled: false\nmax_frames: 4\n")
    out = tmp_path / "demo"
    argv = ["demo", "--out", str(out), "--config", str(config), "--frames", "6", "--width", "160"]
    assert main([*argv, "--height", "120", "--heldout", "1", "--write-threads", "0"]) == 0
    assert load_config(out / "run" / "config.yaml") == load_config(config)
