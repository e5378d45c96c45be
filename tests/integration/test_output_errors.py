"""A full disk during ``mgslam run``: one stderr line saying what was kept and what is missing, exit
code 2, and every file that was written is complete (writes are atomic, no temporary files remain)."""

from __future__ import annotations

import errno
import os
import re
import subprocess

import pytest
import yaml

from mgslam.cli import main
from mgslam.io.trajectory import read_tum_trajectory
from mgslam.utils import atomic


def _fail_writes_of(monkeypatch, name: str) -> None:
    """fsync of the temporary file behind ``name`` fails as on a full disk (an unnamed ENOSPC)."""
    real_fsync = os.fsync

    def fsync(fd):
        if f".{name}." in os.readlink(f"/proc/self/fd/{fd}"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_fsync(fd)

    monkeypatch.setattr(atomic.os, "fsync", fsync)


def _error_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def _check_complete(out) -> None:
    assert not [p for p in out.rglob("*.tmp")]
    if (out / "trajectory.txt").is_file():
        assert len(read_tum_trajectory(out / "trajectory.txt")[0]) == 40
    if (out / "config.yaml").is_file():
        assert isinstance(yaml.safe_load((out / "config.yaml").read_text()), dict)


def test_a_failed_write_says_what_was_kept_and_what_is_missing(small_room, tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    _fail_writes_of(monkeypatch, "keyframes.txt")
    assert main(["run", str(small_room), "--no-map", "--no-eval", "--out", str(out), "--no-progress"]) == 2
    assert _error_line(capsys) == (
        f"mgslam run: error: {out / 'keyframes.txt'}: cannot write (no space left on the device); kept in "
        f"{out}: config.yaml, checkpoint.npz, tracking_map.npz, trajectory.txt, tracking_states.txt; "
        "not written: "
        "keyframes.txt, metrics.json; "
        "make room, then continue with --resume"
    )
    _check_complete(out)


@pytest.fixture
def full_disk(tmp_path):
    """A 16 KiB tmpfs (root only): a run's outputs do not fit."""
    folder = tmp_path / "small"
    folder.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=16k", "tmpfs", str(folder)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip("no permission to mount a tmpfs")
    yield folder
    subprocess.run(["umount", str(folder)], check=True)


def test_a_really_full_disk(small_room, full_disk, capsys):
    out = full_disk / "run"
    assert main(["run", str(small_room), "--no-map", "--out", str(out), "--no-progress"]) == 2
    line = _error_line(capsys)
    match = re.fullmatch(
        r"mgslam run: error: (\S+): cannot write \(no space left on the device\); "
        rf"kept in {re.escape(str(out))}: (.+); not written: (.+); make room, then continue with --resume",
        line,
    )
    assert match, line
    kept, missing = match.group(2).split(", "), match.group(3).split(", ")
    failed = os.path.basename(match.group(1))
    # the checkpoint is rewritten after each stage: its previous (complete) version is kept
    assert (failed in missing or failed == "checkpoint.npz") and "report.html" in missing
    in_checkpoint = ("checkpoint.npz", "tracking_map.npz")
    kept_paths = [out / "checkpoint" / name if name in in_checkpoint else out / name for name in kept]
    assert all(path.is_file() for path in kept_paths if path.name != "nothing")
    _check_complete(out)
