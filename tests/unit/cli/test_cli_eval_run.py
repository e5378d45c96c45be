import json

from tests.unit.eval.tiny_run import N_HELDOUT, write_dataset, write_run
from tests.unit.io.lock_holder import held_lock

from mgslam.cli import main


def test_eval_run_prints_tables_writes_metrics_and_report(tmp_path, capsys):
    data, run = write_dataset(tmp_path / "data"), write_run(tmp_path / "run")
    assert main(["eval", "run", str(run), str(data), "--every", "5"]) == 0
    out = capsys.readouterr().out
    assert "ATE [cm]" in out and "ATE keyframes [cm]" in out and "protocol: ATE" in out
    training = next(line.split() for line in out.splitlines() if line.startswith("training views"))
    non_keyframes = next(line.split() for line in out.splitlines() if line.startswith("non-keyframes"))
    assert training[2] == "2" and float(training[3]) > 55 and non_keyframes[1] == "1"
    assert "475 Gaussians" in out and str(run / "report.html") in out
    assert "evaluation" in json.loads((run / "metrics.json").read_text())
    assert (run / "report.html").stat().st_size > 50_000


def test_eval_run_bad_input_is_one_line_and_exit_code_2(tmp_path, capsys):
    data = write_dataset(tmp_path / "data", heldout=False)
    assert main(["eval", "run", str(tmp_path / "nope"), str(data)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "run folder not found" in err
    run = write_run(tmp_path / "run")
    assert main(["eval", "run", str(run), str(data), "--backend", "metal", "--no-report"]) == 2
    assert "--backend must be one of" in capsys.readouterr().err
    assert not (run / "report.html").exists()


def test_eval_run_localize_iters_sets_the_heldout_localisation(tmp_path, capsys):
    data, run = write_dataset(tmp_path / "data"), write_run(tmp_path / "run")
    assert main(["eval", "run", str(run), str(data), "--localize-iters", "0", "--no-report"]) == 0
    out = capsys.readouterr().out
    assert "no localisation" in out
    groups = json.loads((run / "metrics.json").read_text())["evaluation"]["rendering"]["groups"]
    assert groups["heldout_views"]["n"] == 0 and groups["heldout_at_gt_pose"]["n"] == N_HELDOUT
    assert main(["eval", "run", str(run), str(data), "--localize-iters", "-1", "--no-report"]) == 2
    assert "--localize-iters must be >= 0" in capsys.readouterr().err


def test_eval_run_refuses_a_run_folder_in_use(tmp_path, capsys):
    data, run = write_dataset(tmp_path / "data", heldout=False), write_run(tmp_path / "run")
    before = (run / "metrics.json").read_bytes()
    with held_lock(run / "run.lock") as holder:
        assert main(["eval", "run", str(run), str(data), "--no-report"]) == 2
    assert f"in use by another mgslam process (pid {holder.pid}" in capsys.readouterr().err
    assert (run / "metrics.json").read_bytes() == before


def test_eval_run_strict_refuses_frames_out_of_timestamp_order(tmp_path, capsys):
    data, run = write_dataset(tmp_path / "data", heldout=False), write_run(tmp_path / "run")
    lines = (data / "rgb.txt").read_text().splitlines()
    rows = [i for i, line in enumerate(lines) if not line.startswith("#")]
    lines[rows[0]], lines[rows[1]] = lines[rows[1]], lines[rows[0]]
    (data / "rgb.txt").write_text("\n".join(lines) + "\n")
    assert main(["eval", "run", str(run), str(data), "--strict", "--no-report"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "timestamps go backwards at frame 1" in err
    assert "evaluation" not in json.loads((run / "metrics.json").read_text())
