"""``mgslam run --rerun FILE.rrd`` end to end, read back with rerun's own .rrd reader."""

from __future__ import annotations

import numpy as np
import pytest
from tests.unit.viewer.rerun_recording import array, frames_of, read_recording

from mgslam.cli import main
from mgslam.io.ply_gaussians import read_gaussian_ply
from mgslam.io.trajectory import read_tum_trajectory

N_FRAMES = 8


def _run(small_room, out, *extra):
    args = ["run", str(small_room), "--max-frames", str(N_FRAMES), "--out", str(out), "--no-progress"]
    return main([*args, *extra])


def test_a_tracking_run_records_every_frame(small_room, tmp_path, capsys):
    pytest.importorskip("rerun")
    recording = tmp_path / "rec" / "run.rrd"  # the folder is made
    assert _run(small_room, tmp_path / "run", "--no-map", "--no-eval", "--rerun", str(recording)) == 0
    assert f"rerun recording: {recording}" in capsys.readouterr().out
    rows = read_recording(recording)
    every = list(range(N_FRAMES))
    for entity in ("world/camera", "world/camera/image/rgb", "world/camera/image/depth",
                   "world/camera/image/points", "world/camera/image/lines", "world/trajectory"):
        assert frames_of(rows[entity]) == every, entity
    _, poses = read_tum_trajectory(tmp_path / "run" / "trajectory.txt")
    # the first frame is the world origin; later poses may be refined after the events were sent
    np.testing.assert_allclose(array(rows["world/camera"][0], "Transform3D:translation"), poses[0][:3, 3],
                               atol=1e-6)
    assert max(np.abs(array(r, "Transform3D:translation") - p[:3, 3]).max()
               for r, p in zip(rows["world/camera"], poses, strict=True)) < 0.05
    assert any(len(r["Points2D:positions"]) > 50 for r in rows["world/camera/image/points"])
    assert sum(e.startswith("world/keyframes/kf_") and e.count("/") == 2 for e in rows) >= 1
    assert "world/map" not in rows  # --no-map


@pytest.mark.slow
def test_a_mapping_run_records_the_final_map(small_room, tmp_path):
    pytest.importorskip("rerun")
    recording = tmp_path / "run.rrd"
    args = ["--preset", "preview", "--no-eval", "--rerun", str(recording)]
    assert _run(small_room, tmp_path / "run", *args) == 0
    maps = read_recording(recording)["world/map"]
    final = read_gaussian_ply(tmp_path / "run" / "map.ply")
    assert len(maps) >= 1 and len(maps[-1]["GaussianSplats3D:centers"]) == len(final)
    np.testing.assert_allclose(np.sort(np.asarray(maps[-1]["GaussianSplats3D:centers"])[:, 0]),
                               np.sort(final.means[:, 0]), atol=1e-5)


@pytest.mark.parametrize("name", ["run.txt", "dir.rrd"])
def test_a_bad_rerun_file_is_refused_before_the_run(small_room, tmp_path, capsys, name):
    (tmp_path / "dir.rrd").mkdir()
    assert _run(small_room, tmp_path / "run", "--no-map", "--rerun", str(tmp_path / name)) == 2
    assert "--rerun takes the name of an .rrd file to write" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
