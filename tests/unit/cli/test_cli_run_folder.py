"""``mgslam run`` and its run folder: refusal without --resume/--overwrite, the lock, Ctrl-C,
old checkpoints, --no-eval reruns, a resume of a complete run."""

from __future__ import annotations

import json
import pickle

import pytest
from tests.unit.io.lock_holder import held_lock

from mgslam.cli import main
from mgslam.config.slam import load_config
from mgslam.datasets.synthetic import SynthConfig, synthesize


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """12 frames of a synthetic room at 160×120."""
    out = tmp_path_factory.mktemp("synth") / "room"
    synthesize(SynthConfig(preset="room", seed=2, frames=12, width=160, height=120, heldout_views=0), out)
    return out


def _run(tiny, out, *extra) -> int:
    return main(["run", str(tiny), "--no-map", "--out", str(out), "--no-progress", *extra])


def test_a_non_empty_run_folder_needs_resume_or_overwrite(tiny, tmp_path, capsys):
    out = tmp_path / "run"
    assert _run(tiny, out) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert "evaluation" in metrics and (out / "report.html").is_file()
    capsys.readouterr()
    before = (out / "trajectory.txt").read_bytes()
    assert _run(tiny, out, "--no-eval") == 2
    err = capsys.readouterr().err
    assert "not empty" in err and "--resume" in err and "--overwrite" in err and err.count("\n") == 1
    assert (out / "trajectory.txt").read_bytes() == before
    # --overwrite --no-eval: the old evaluation and report are gone, not kept beside new outputs.
    assert _run(tiny, out, "--overwrite", "--no-eval") == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert "evaluation" not in metrics and metrics["run"]["complete"] is True
    assert not (out / "report.html").exists()
    assert _run(tiny, out, "--resume", "--overwrite") == 2


def test_a_resume_of_a_complete_run_says_so_and_changes_nothing(tiny, tmp_path, capsys):
    out = tmp_path / "run"
    assert _run(tiny, out, "--no-eval") == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name != "log.txt"}
    capsys.readouterr()
    assert _run(tiny, out, "--no-eval", "--resume") == 0
    assert "already complete; nothing to resume" in capsys.readouterr().out
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name != "log.txt"}
    assert after == before
    # Without --no-eval the resume runs only the evaluation stage.
    assert _run(tiny, out, "--resume") == 0
    assert "evaluation" in json.loads((out / "metrics.json").read_text())
    assert (out / "trajectory.txt").read_bytes() == before["trajectory.txt"]


def test_a_run_folder_in_use_is_refused_with_the_owners_pid(tiny, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    with held_lock(out / "run.lock") as holder:
        assert _run(tiny, out) == 2
        err = capsys.readouterr().err
        assert f"in use by another mgslam process (pid {holder.pid}" in err
    assert not (out / "trajectory.txt").exists()


def test_ctrl_c_says_how_to_resume(tiny, tmp_path, capsys, monkeypatch):
    from mgslam.pipeline.system import SlamSystem

    def interrupted(self, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(SlamSystem, "run", interrupted)
    out = tmp_path / "run"
    assert _run(tiny, out, "--seed", "3") == 130
    err = capsys.readouterr().err
    assert f"continue the run with: mgslam run {tiny} --out {out} --seed 3 --no-map --resume" in err
    assert not (out / "run.lock").exists()


def test_an_old_pickle_checkpoint_is_refused_not_loaded(tiny, tmp_path, capsys):
    out = tmp_path / "run"
    assert _run(tiny, out, "--no-eval") == 0
    (out / "checkpoint" / "mapper.pt").write_bytes(pickle.dumps({"state": 1}))
    capsys.readouterr()
    assert _run(tiny, out, "--no-eval", "--resume") == 2
    err = capsys.readouterr().err
    assert "mapper.pt: a checkpoint of an older mgslam (a pickle, not loaded for safety)" in err


def test_a_file_as_out_is_one_sentence(tiny, tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert _run(tiny, tmp_path / "file") == 2
    assert "--out must be a folder, but it is a file" in capsys.readouterr().err


def test_no_loop_turns_loop_closure_off_and_is_kept_for_resume(tiny, tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    assert _run(tiny, out, "--no-loop", "--no-eval") == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["loop_closure"] == {"enabled": False, "loops": []}
    assert not load_config(out / "config.yaml").loop.enabled
    from mgslam.pipeline.system import SlamSystem

    def interrupted(self, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(SlamSystem, "run", interrupted)
    capsys.readouterr()
    assert _run(tiny, tmp_path / "again", "--no-loop") == 130
    assert "--no-map --no-loop --resume" in capsys.readouterr().err
