"""The run folder: the lock, the folder checks, the log file, metrics sections, file modes."""

from __future__ import annotations

import json
import os
import stat

import pytest
from tests.unit.io.lock_holder import held_lock

from mgslam.io.checkpoint_file import write_checkpoint
from mgslam.io.run_dir import RUN_COMPLETE, RUN_PARTIAL, RUN_UNKNOWN, RunDirectory, RunFolderError
from mgslam.io.run_lock import RunLock, RunLockedError
from mgslam.utils.atomic import FILE_MODE, atomic_write_text


def test_a_second_owner_is_refused_with_the_first_ones_pid(tmp_path):
    run = RunDirectory(tmp_path / "run")
    with held_lock(run.lock) as holder, pytest.raises(RunLockedError, match=f"pid {holder.pid}"):
        RunLock(run.lock).acquire()
    # The holder died without releasing: its lock is stale and taken over.
    with RunLock(run.lock):
        assert f"pid {os.getpid()}" in run.lock.read_text()
    assert not run.lock.exists()


def test_a_stale_lock_file_is_taken_over_with_a_warning(tmp_path, caplog):
    run = RunDirectory(tmp_path / "run")
    run.lock.write_text("pid 999999 on elsewhere\n")
    with RunLock(run.lock):
        pass
    assert "stale lock" in caplog.text and "pid 999999" in caplog.text


def test_the_lock_never_follows_a_symlink(tmp_path):
    run = RunDirectory(tmp_path / "run")
    target = tmp_path / "victim"
    target.write_text("keep")
    run.lock.symlink_to(target)
    with pytest.raises(Exception, match="lock file"):
        RunLock(run.lock).acquire()
    assert target.read_text() == "keep"


def test_folder_entries_ignore_the_lock_temporaries_and_an_empty_checkpoint(tmp_path):
    run = RunDirectory(tmp_path / "run")
    (run.root / ".trajectory.txt.abc.tmp").write_text("half")
    run.lock.write_text("pid 1\n")
    assert run.entries() == []
    run.trajectory.write_text("x")
    assert run.entries() == ["trajectory.txt"]
    run.remove_temporaries()
    assert not (run.root / ".trajectory.txt.abc.tmp").exists()


def test_clear_removes_the_run_files_and_refuses_foreign_ones(tmp_path):
    run = RunDirectory(tmp_path / "run")
    for path in (run.trajectory, run.metrics, run.report, run.checkpoint_file):
        path.write_text("old")
    run.clear()
    assert run.entries() == [] and run.checkpoint_dir.is_dir()
    (run.root / "thesis.tex").write_text("mine")
    run.trajectory.write_text("old")
    with pytest.raises(RunFolderError, match=r"thesis\.tex"):
        run.clear()
    assert (run.root / "thesis.tex").is_file() and run.trajectory.is_file()


def test_a_file_in_place_of_the_folder_is_one_sentence(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(RunFolderError, match="not a folder"):
        RunDirectory(tmp_path / "file")


def test_the_log_is_appended_never_through_a_symlink(tmp_path):
    run = RunDirectory(tmp_path / "run")
    with run.open_log() as log:
        log.write("one\n")
    with run.open_log() as log:
        log.write("two\n")
    assert run.log.read_text() == "one\ntwo\n"
    run.log.unlink()
    target = tmp_path / "victim"
    target.write_text("keep")
    run.log.symlink_to(target)
    with pytest.raises(RunFolderError, match="symbolic link"):
        run.open_log()
    assert target.read_text() == "keep"


def test_outputs_and_the_log_have_the_same_mode(tmp_path):
    run = RunDirectory(tmp_path / "run")
    atomic_write_text(run.trajectory, "x\n")
    run.open_log().close()
    modes = {stat.S_IMODE(p.stat().st_mode) for p in (run.trajectory, run.log)}
    assert modes == {FILE_MODE}
    assert FILE_MODE & 0o044  # readable like any file open() makes (umask 022 here), not 0600


def test_metrics_sections_the_run_drops_stale_evaluation_and_a_corrupt_file_is_rebuilt(tmp_path):
    run = RunDirectory(tmp_path / "run")
    run.write_run_metrics({"run": {"n_frames": 3, "complete": True}})
    run.write_evaluation({"ate": 1.0})
    run.report.write_text("<html>")
    assert set(run.read_metrics()) == {"run", "evaluation"}
    run.write_run_metrics({"run": {"n_frames": 4, "complete": True}})  # new outputs: evaluation stale
    assert run.read_metrics() == {"run": {"n_frames": 4, "complete": True}} and not run.report.exists()
    # The run's sections are kept in the checkpoint: a corrupt metrics.json is rebuilt from them.
    write_checkpoint(run.checkpoint_file, {"complete": True, "run_metrics": {"run": {"n_frames": 4}}})
    run.metrics.write_bytes(b"\xff{not json")
    run.write_evaluation({"ate": 2.0})
    assert json.loads(run.metrics.read_text()) == {"run": {"n_frames": 4}, "evaluation": {"ate": 2.0}}


def test_completeness_comes_from_the_checkpoint_then_metrics(tmp_path):
    run = RunDirectory(tmp_path / "run")
    assert run.completeness() == RUN_UNKNOWN
    run.write_run_metrics({"run": {"complete": False}})
    assert run.completeness() == RUN_PARTIAL
    write_checkpoint(run.checkpoint_file, {"complete": True})
    assert run.completeness() == RUN_COMPLETE


def test_a_new_run_forgets_the_results_of_an_older_one(tmp_path):
    run = RunDirectory(tmp_path / "run")
    run.write_run_metrics({"run": {"n_frames": 3}, "mapping": {"n_gaussians": 10}})
    run.write_evaluation({"ate": 1.0})
    run.report.write_text("<html>")
    run.forget_results()
    run.write_run_metrics({"run": {"n_frames": 4}})  # a tracking-only run: no stale mapping section
    assert run.read_metrics() == {"run": {"n_frames": 4}} and not run.report.exists()
