import json

import numpy as np
import pytest

from mgslam.cli import main
from mgslam.geometry import exp_se3
from mgslam.io.trajectory import write_tum_trajectory


@pytest.fixture
def trajectories(tmp_path, rng):
    """A ground truth and an estimate moved rigidly, with 1 cm offsets on every other pose."""
    count = 60
    t = np.linspace(0, 2 * np.pi, count)
    gt = np.tile(np.eye(4), (count, 1, 1))
    gt[:, :3, 3] = np.column_stack([np.cos(t), np.sin(t), 0.2 * np.sin(2 * t)])
    est = gt.copy()
    est[::2, 2, 3] += 0.01
    est = exp_se3([1, 2, 3, 0.1, 0.2, 0.3]) @ est
    ts = 50 + np.arange(count) / 30
    write_tum_trajectory(tmp_path / "gt.txt", ts, gt)
    write_tum_trajectory(tmp_path / "est.txt", ts + 0.003, est)
    return tmp_path / "gt.txt", tmp_path / "est.txt"


def test_eval_traj_prints_table_and_writes_plot_and_json(trajectories, tmp_path, capsys):
    gt, est = trajectories
    assert main(["eval", "traj", str(gt), str(est), "--json", str(tmp_path / "out.json")]) == 0
    out = capsys.readouterr().out
    assert "associated poses  60 of 60" in out and "SE(3)" in out
    assert "protocol: ATE = translation RMSE after SE(3) Umeyama alignment" in out
    ate_row = next(line for line in out.splitlines() if line.startswith("ATE [cm]"))
    # An offset of 1 cm on every other pose of a closed loop: the alignment takes half of it.
    assert float(ate_row.split()[2]) == pytest.approx(0.5, abs=0.01)
    assert (tmp_path / "est_ate.png").stat().st_size > 10_000
    record = json.loads((tmp_path / "out.json").read_text())
    assert record["n_associated"] == 60 and record["alignment"]["type"] == "SE3"
    assert record["ate_m"]["rmse"] == pytest.approx(0.005, abs=1e-4)


def test_eval_traj_sim3_and_plot_path(trajectories, tmp_path, capsys):
    gt, est = trajectories
    plot = tmp_path / "elsewhere" / "p.png"
    assert main(["eval", "traj", str(gt), str(est), "--sim3", "--plot", str(plot), "--rpe-delta", "5"]) == 0
    out = capsys.readouterr().out
    assert "Sim(3), scale" in out and "departs from the pinned protocol" in out and "delta 5 frames" in out
    assert plot.is_file()


def test_eval_traj_keyframe_ate(trajectories, tmp_path, capsys):
    gt, est = trajectories
    # The even poses carry the offset, so the even poses alone align perfectly.
    keyframes = _write(tmp_path / "keyframes.txt", "".join(est.read_text().splitlines(True)[1::2][::3]))
    json_path = tmp_path / "kf.json"
    assert (
        main(["eval", "traj", str(gt), str(est), "--keyframes", str(keyframes), "--json", str(json_path)])
        == 0
    )
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("ATE keyframes"))
    assert float(row.split()[3]) == pytest.approx(0.0, abs=1e-4) and row.split()[-1] == "10"
    assert json.loads(json_path.read_text())["keyframe_ate_m"]["count"] == 10


def test_eval_protocol_prints_the_pinned_protocol(capsys):
    assert main(["eval", "protocol"]) == 0
    out = capsys.readouterr().out
    assert (
        "SE(3) Umeyama" in out and "0.02 s" in out and "every 5th frame" in out and "F-score at 5 cm" in out
    )


def _write(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("case", "expected"),
    [
        ("missing", "trajectory file not found"),
        ("nan", "NaN"),
        ("far", "no estimated pose lies within 0.02 s"),
        ("empty", "no poses"),
    ],
)
def test_eval_traj_bad_input_is_one_line_and_exit_2(trajectories, tmp_path, capsys, case, expected):
    gt, est = trajectories
    if case == "missing":
        est = tmp_path / "nope.txt"
    elif case == "nan":
        est = _write(tmp_path / "nan.txt", "1.0 0 0 0 0 0 0 1\n2.0 nan 0 0 0 0 0 1\n")
    elif case == "far":
        est = _write(tmp_path / "far.txt", "".join(f"{900 + i} 0 0 {i} 0 0 0 1\n" for i in range(5)))
    elif case == "empty":
        est = _write(tmp_path / "empty.txt", "# nothing\n")
    assert main(["eval", "traj", str(gt), str(est)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and lines[0].startswith("mgslam eval: error:")
    assert captured.out == ""


def _read_only(monkeypatch):
    """Makes writing the plot fail as in a read-only folder (the tests may run as root)."""
    import mgslam.eval.plots as plots

    def refuse(path, data):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(plots, "atomic_write_bytes", refuse)


def test_eval_traj_prints_the_ate_first_and_skips_an_unwritable_default_plot(
    trajectories, tmp_path, capsys, caplog, monkeypatch
):
    gt, est = trajectories
    _read_only(monkeypatch)
    assert main(["eval", "traj", str(gt), str(est), "--json", str(tmp_path / "out.json")]) == 0
    out = capsys.readouterr().out
    assert "ATE [cm]" in out and "plot              skipped (not writable)" in out
    assert "cannot write the plot (Permission denied); skipped" in caplog.text
    assert json.loads((tmp_path / "out.json").read_text())["plot"] is None


def test_eval_traj_with_an_unwritable_plot_asked_for_prints_the_ate_then_fails(
    trajectories, tmp_path, capsys, monkeypatch
):
    gt, est = trajectories
    _read_only(monkeypatch)
    assert main(["eval", "traj", str(gt), str(est), "--plot", str(tmp_path / "p.png")]) == 2
    captured = capsys.readouterr()
    assert "ATE [cm]" in captured.out
    assert "p.png: cannot write the plot (Permission denied)" in captured.err
