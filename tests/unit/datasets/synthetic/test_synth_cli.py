"""``mgslam synth`` and ``mgslam demo`` end to end (tiny sizes)."""

from __future__ import annotations

from dataclasses import replace

import pytest

import mgslam.cli.demo
import mgslam.cli.synth
from mgslam.cli import main
from mgslam.datasets import open_sequence


@pytest.fixture(autouse=True)
def small_textures(monkeypatch):
    """The commands with 256 px textures instead of 1024 px, to keep the tests fast."""
    original = mgslam.cli.synth.config_from_args

    def config_from_args(*args):
        return replace(original(*args), texture_size_px=256)

    monkeypatch.setattr(mgslam.cli.synth, "config_from_args", config_from_args)
    monkeypatch.setattr(mgslam.cli.demo, "config_from_args", config_from_args)


def test_synth_command_writes_a_readable_sequence(tmp_path, capsys):
    out = tmp_path / "loop"
    args = ["synth", "--preset", "loop", "--seed", "2", "--out", str(out), "--frames", "6"]
    rc = main([*args, "--width", "160", "--height", "120", "--heldout", "1", "--no-noise"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "frames            6 + 1 held-out views" in text and "resolution        160x120" in text
    seq = open_sequence(out)
    assert len(seq) == 6 and seq.has_semantics and len(seq.heldout()) == 1
    assert seq.camera.width == 160 and seq.scene_mesh_path is not None


def test_synth_command_reports_bad_input_in_one_line(tmp_path, capsys):
    assert main(["synth", "--preset", "attic", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "mgslam synth: error: unknown synthetic preset 'attic'; choose one of room, textureless, "
        "partial, loop, multiroom, two_rooms_same_layout, bare, bare_fast"
    ]
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    assert main(["synth", "--out", str(tmp_path / "mine"), "--frames", "2"]) == 2
    assert "not a synthetic data set" in capsys.readouterr().err
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"


def test_demo_synthesises_the_default_room_and_prints_its_summary(tmp_path, capsys):
    rc = main(
        [
            "demo",
            "--out",
            str(tmp_path / "demo"),
            "--frames",
            "4",
            "--width",
            "160",
            "--height",
            "120",
            "--heldout",
            "1",
            "--preset",
            "preview",
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "[1/3] synthesise the default scene (room, seed 0)" in text
    assert (tmp_path / "demo" / "run" / "report.html").is_file()
    for key in ("frames", "resolution", "extent", "floor", "ORB keypoints", "materials seen"):
        assert key in text
    assert len(open_sequence(tmp_path / "demo" / "data")) == 4
    # Running it again replaces the data set.
    assert (
        main(
            [
                "demo",
                "--out",
                str(tmp_path / "demo"),
                "--frames",
                "3",
                "--width",
                "160",
                "--height",
                "120",
                "--heldout",
                "0",
                "--preset",
                "preview",
            ]
        )
        == 0
    )
    rerun = open_sequence(tmp_path / "demo" / "data")
    assert len(rerun) == 3 and rerun.heldout() is None  # no held-out views asked for: no heldout/ folder
