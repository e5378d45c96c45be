"""``mgslam info``: the summary of a good sequence; one stderr line and exit code 2 for bad input."""

import subprocess
import sys

import numpy as np
import pytest
from tests.unit.datasets.writers import corrupt_png_data, write_common

from mgslam.cli import main
from mgslam.io.images import write_depth_png


def test_info_prints_the_summary(tmp_path, capsys):
    root = write_common(tmp_path / "seq", n=4, semantics=True)
    assert main(["info", str(root)]) == 0
    out = capsys.readouterr().out
    for expected in (
        "format           common",
        "frames           4",
        "resolution       32x24",
        "fx 30  fy 30  cx 15.5  cy 11.5",
        "distortion       none (pinhole)",
        "depth scale      5000 units per metre",
        "(p1 / median / p99 over 4 frames), 100% of pixels valid",
        "0.10 s, 30.0 Hz",
        "ground truth     4 poses, 4 of 4 frames have one",
        "semantics        yes",
    ):
        assert expected in out, (expected, out)


def test_info_depth_scale_override(tmp_path, capsys):
    root = write_common(tmp_path / "seq", n=2, depth_scale=5000.0)
    assert main(["info", str(root), "--depth-scale", "2500"]) == 0
    out = capsys.readouterr().out
    median = float(out.split("depth range")[1].split("/")[1])
    assert "depth scale      2500 units per metre" in out and 3.8 < median < 4.4  # twice the ~2 m plane


@pytest.mark.shared_data
def test_info_on_tum_fr1_rpy(shared_sequence, capsys):
    assert main(["info", str(shared_sequence("tum_fr1_rpy")), "--sample", "3"]) == 0
    out = capsys.readouterr().out
    assert "frames           300" in out and "undistorted on loading" in out and "1197 poses" in out


def _empty_rgb_list(root):
    (root / "rgb.txt").write_text("# nothing\n")
    return root / "rgb.txt", "lists no frames"


def _small_depth(root):
    write_depth_png(root / "depth" / "000001.png", np.ones((12, 16), np.float32), 5000.0)
    return root / "depth" / "000001.png", "depth image is 16x12 but the colour image"


def _corrupt_png(root):
    corrupt_png_data(root / "rgb" / "000002.png")
    return root / "rgb" / "000002.png", "corrupt PNG"


def _nan_groundtruth(root):
    lines = (root / "groundtruth.txt").read_text().splitlines()
    stamp, _, *rest = lines[2].split()
    lines[2] = " ".join([stamp, "nan", *rest])
    (root / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    return root / "groundtruth.txt", "groundtruth.txt:3: contains NaN or infinite values"


def _missing_folder(root):
    return root / "nope", "dataset folder not found"


def _unknown_layout(root):
    for name in ("rgb.txt", "depth.txt"):
        (root / name).unlink()
    return root, "unknown dataset layout; looked for"


@pytest.mark.parametrize(
    "make_bad",
    [_missing_folder, _empty_rgb_list, _small_depth, _corrupt_png, _nan_groundtruth, _unknown_layout],
    ids=lambda f: f.__name__.strip("_"),
)
def test_bad_input_gives_one_line_naming_the_file_and_exit_2(tmp_path, capsys, make_bad):
    root = write_common(tmp_path / "seq", n=4)
    bad_file, problem = make_bad(root)
    assert main(["info", str(bad_file if bad_file.name == "nope" else root)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("mgslam info: error: ")
    assert str(bad_file) in lines[0] and problem in lines[0], lines[0]
    assert captured.out == ""


def test_corrupt_png_in_a_subprocess_prints_exactly_one_line(tmp_path):
    """Also nothing from the image decoders on the process's own stderr."""
    root = write_common(tmp_path / "seq", n=3)
    corrupt_png_data(root / "depth" / "000000.png")
    result = subprocess.run(
        [sys.executable, "-m", "mgslam", "info", str(root)], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1, result.stderr
    assert f"{root / 'depth' / '000000.png'}: corrupt PNG" in result.stderr
