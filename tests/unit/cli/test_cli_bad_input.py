"""Bad data sets and bad options end with one stderr line naming the file or option, exit code 2."""

import contextlib
import errno
import os
import re
import subprocess
import sys

import pytest
from tests.unit.datasets.bad_inputs import BAD_DATASETS, yaml_syntax_error
from tests.unit.datasets.writers import write_common

from mgslam.cli import main


def _one_error_line(capsys, command: str) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"mgslam {command}: error: "), lines[0]
    return lines[0]


@pytest.mark.parametrize("make_bad", BAD_DATASETS, ids=lambda f: f.__name__)
def test_info_on_a_bad_dataset_prints_one_line_and_exits_2(tmp_path, capsys, make_bad):
    root = write_common(tmp_path / "seq", n=4)
    bad_file, problem = make_bad(root)
    assert main(["info", str(root), "--sample", "1"]) == 2
    line = _one_error_line(capsys, "info")
    assert f"error: {bad_file}" in line and problem in line, line


def test_a_yaml_syntax_error_is_one_line_in_a_subprocess(tmp_path):
    root = write_common(tmp_path / "seq", n=2)
    bad_file, problem = yaml_syntax_error(root)
    result = subprocess.run(
        [sys.executable, "-m", "mgslam", "run", str(root), "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert f"{bad_file}: {problem}" in result.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("option", "value", "problem"),
    [
        ("--seed", "-1", "--seed: must be a whole number from 0 to 4294967295 (2^32 - 1), got -1"),
        (
            "--seed",
            str(2**64),
            f"--seed: must be a whole number from 0 to 4294967295 (2^32 - 1), got {2**64}",
        ),
        ("--seed", str(2**32), "got 4294967296"),
        ("--max-frames", "-3", "--max-frames: must be >= 0, got -3"),
    ],
)
def test_run_refuses_out_of_range_options(tmp_path, capsys, option, value, problem):
    assert main(["run", str(tmp_path / "anything"), option, value]) == 2
    assert _one_error_line(capsys, "run").endswith(problem)


@pytest.mark.parametrize(
    ("options", "problem"),
    [
        (["--seed", "-1"], "--seed: must be >= 0, got -1"),
        (["--width", "100000"], "SynthConfig.width/height: must be 16..8192 pixels, got 100000x480"),
    ],
)
def test_synth_refuses_out_of_range_options(tmp_path, capsys, options, problem):
    assert main(["synth", "--out", str(tmp_path / "s"), *options]) == 2
    assert _one_error_line(capsys, "synth").endswith(problem)
    assert not (tmp_path / "s").exists()


def _out_is_a_file(tmp_path):
    (tmp_path / "taken").write_text("x")
    return tmp_path / "taken", "--out must be a folder, but it is a file"


def _out_under_a_file(tmp_path):
    (tmp_path / "taken").write_text("x")
    return tmp_path / "taken" / "run", f"--out cannot be created because {tmp_path / 'taken'} is a file"


def _out_dangling_link(tmp_path):
    os.symlink(tmp_path / "gone", tmp_path / "link")
    return tmp_path / "link", "--out is a broken or looping symbolic link"


@pytest.mark.parametrize(
    "make_out", [_out_is_a_file, _out_under_a_file, _out_dangling_link], ids=lambda f: f.__name__
)
def test_run_refuses_an_unusable_out_before_writing(tmp_path, capsys, make_out):
    root = write_common(tmp_path / "seq", n=2)
    out, problem = make_out(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["run", str(root), "--out", str(out), "--no-progress"]) == 2
    assert _one_error_line(capsys, "run").endswith(f"error: {out}: {problem}")
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@contextlib.contextmanager
def _read_only_folder(path):
    """A folder the process cannot write: chmod for a normal user, a read-only tmpfs for root."""
    path.mkdir()
    if os.geteuid() != 0:
        path.chmod(0o555)
        try:
            yield path
        finally:
            path.chmod(0o755)
        return
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(path)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip("root without permission to mount a read-only tmpfs")
    try:
        yield path
    finally:
        subprocess.run(["umount", str(path)], check=True)


@pytest.mark.parametrize("below", ["", "new/run"])
def test_run_and_synth_refuse_a_read_only_out(tmp_path, capsys, below):
    root = write_common(tmp_path / "seq", n=2)
    with _read_only_folder(tmp_path / "ro") as folder:
        out = folder / below if below else folder
        reason = "permission denied" if os.geteuid() != 0 else "the file system is read-only"
        assert main(["run", str(root), "--out", str(out), "--no-progress"]) == 2
        assert _one_error_line(capsys, "run").endswith(f"{out}: --out is not writable ({reason} in {folder})")
        assert main(["synth", "--out", str(out)]) == 2
        assert _one_error_line(capsys, "synth").endswith(
            f"{out}: --out is not writable ({reason} in {folder})"
        )


def test_a_full_disk_during_synth_is_one_line(tmp_path, capsys, monkeypatch):
    from mgslam.utils import atomic

    def fsync(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    out = tmp_path / "s"
    assert (
        main(
            ["synth", "--out", str(out), "--frames", "2", "--width", "16", "--height", "16", "--heldout", "0"]
        )
        == 2
    )
    line = capsys.readouterr().err.replace("\r", "\n").strip().splitlines()[-1]
    staged = rf"{re.escape(str(tmp_path))}/\.s\.partial-\d+/\S+"  # synth writes beside --out, then renames
    assert re.fullmatch(rf"mgslam synth: error: {staged}: no space left on the device", line), line
    assert not out.exists() and not list(tmp_path.glob(".s.partial-*"))
