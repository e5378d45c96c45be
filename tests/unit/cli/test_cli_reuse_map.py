"""``mgslam run --reuse-map RUN_DIR [--localize-only]``: a second run tracks in the first run's map;
the bad combinations and another camera's map are refused with one sentence and exit code 2."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.cli import main
from mgslam.datasets.synthetic import SynthConfig, synthesize
from mgslam.io.trajectory import read_tum_trajectory


def _synth(root, width: int, height: int):
    config = SynthConfig(preset="room", seed=2, frames=40, width=width, height=height, heldout_views=0)
    synthesize(config, root)
    return root


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    """A synthetic room (40 frames, 320×240) and the folder of a run on its first 30 frames."""
    data = _synth(tmp_path_factory.mktemp("synth") / "room", 320, 240)
    out = tmp_path_factory.mktemp("runs") / "first"
    args = ["run", str(data), "--no-map", "--no-eval", "--no-progress", "--max-frames", "30"]
    assert main([*args, "--out", str(out)]) == 0
    assert (out / "checkpoint" / "tracking_map.npz").is_file()
    return data, out


def _run(data, out, *extra) -> int:
    return main(["run", str(data), "--no-eval", "--no-progress", "--out", str(out), *extra])


def test_localize_only_tracks_every_frame_in_the_saved_map(first_run, tmp_path, capsys):
    data, first = first_run
    out = tmp_path / "second"
    assert _run(data, out, "--reuse-map", str(first), "--localize-only") == 0
    assert "reusing the map of" in capsys.readouterr().out
    states = (out / "tracking_states.txt").read_text().split()
    assert "init" not in states  # no new map was started
    _, before = read_tum_trajectory(first / "trajectory.txt")
    _, after = read_tum_trajectory(out / "trajectory.txt")
    assert len(after) == 40
    # The second run's poses are in the first run's world: the frames both tracked agree.
    assert np.abs(after[5:30, :3, 3] - before[5:30, :3, 3]).max() < 0.02
    assert len(np.loadtxt(first / "keyframes.txt", ndmin=2)) >= 3
    assert not (out / "keyframes.txt").exists()  # no keyframe made (the saved ones are not listed)


def test_bad_reuse_requests_are_refused(first_run, tmp_path, capsys):
    data, first = first_run
    assert _run(data, tmp_path / "a", "--localize-only") == 2
    assert "--localize-only needs --reuse-map" in capsys.readouterr().err
    assert _run(data, tmp_path / "b", "--reuse-map", str(tmp_path)) == 2
    err = capsys.readouterr().err
    assert "holds no saved tracking map" in err and err.count("\n") == 1
    assert _run(data, first, "--reuse-map", str(first), "--overwrite") == 2
    assert "same folder" in capsys.readouterr().err
    other = _synth(tmp_path / "small", 160, 120)
    assert _run(other, tmp_path / "c", "--reuse-map", str(first), "--no-map") == 2
    err = capsys.readouterr().err
    assert "another camera" in err and "160x120" in err and "320x240" in err and err.count("\n") == 1
