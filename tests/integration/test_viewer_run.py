"""The pipeline's events on a real run, and ``mgslam run --viewer`` end to end (no browser)."""

from __future__ import annotations

import numpy as np
import pytest

from mgslam.cli import main
from mgslam.config.mapping import MappingConfig
from mgslam.config.mesh import MeshConfig
from mgslam.config.slam import SlamConfig
from mgslam.config.viewer import ViewerConfig
from mgslam.datasets import open_sequence
from mgslam.io.run_dir import RunDirectory
from mgslam.io.trajectory import read_tum_trajectory
from mgslam.pipeline.events import RunObserver
from mgslam.pipeline.system import SlamSystem

pytest.importorskip("viser")

N_FRAMES = 8


class _Recorder(RunObserver):
    def __init__(self) -> None:
        self.frames, self.maps, self.finished = [], [], 0

    def frame_tracked(self, event) -> None:
        self.frames.append(event)

    def map_updated(self, event) -> None:
        self.maps.append((event.n_keyframes_mapped, event.n_gaussians, event.final, len(event.snapshot())))

    def run_finished(self) -> None:
        self.finished += 1


@pytest.mark.slow
def test_observers_see_every_frame_and_map_update(small_room, tmp_path):
    from mgslam.viewer.live import LiveViewer
    from mgslam.viewer.server import start_server

    sequence = open_sequence(small_room)
    mapping = MappingConfig(resolution_scale=0.5, iters_per_keyframe=4, refine_iters=6, densify_every=0)
    config = SlamConfig(mapping=mapping, max_frames=N_FRAMES, mesh=MeshConfig(enabled=False))
    recorder = _Recorder()
    viewer_config = ViewerConfig(port=0, frame_rate_hz=50.0, map_every_s=0.01)
    viewer = LiveViewer(start_server(viewer_config, "test"), sequence.camera, viewer_config)
    run_dir = RunDirectory(tmp_path / "run")
    try:
        summary = SlamSystem(sequence, config, run_dir, observers=(recorder, viewer)).run(show_progress=False)
    finally:
        viewer.close()
    assert [e.frame_index for e in recorder.frames] == list(range(N_FRAMES))
    _, poses = read_tum_trajectory(run_dir.trajectory)
    # the events carry the tracker's poses at the time (the written trajectory may be refined later)
    np.testing.assert_allclose(recorder.frames[0].result.world_from_cam, poses[0], atol=1e-6)
    for event in recorder.frames:
        points = event.result.tracked_points_px
        if event.result.state != "lost":
            assert points.ndim == 2 and points.shape[1] == 2 and len(points) > 0
            assert (points >= -0.5).all() and (points[:, 0] < sequence.camera.width).all()
    n_mapped = summary.n_keyframes + summary.n_mapping_frames
    # one event per mapped keyframe, then the final map; every snapshot holds the counted Gaussians
    assert [m[0] for m in recorder.maps] == [*range(1, n_mapped + 1), n_mapped]
    assert [m[2] for m in recorder.maps] == [False] * n_mapped + [True]
    assert all(n == size for _, n, _, size in recorder.maps)
    assert recorder.maps[-1][1] == summary.n_gaussians
    assert recorder.finished == 1
    assert viewer.drawn["keyframes"] == summary.n_keyframes and viewer.drawn["maps"] >= 1


def test_mgslam_run_viewer_prints_the_url_and_finishes(small_room, tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", str(small_room), "--no-map", "--max-frames", str(N_FRAMES), "--out", str(out)]
    assert main([*args, "--no-progress", "--no-eval", "--viewer", "--viewer-port", "0"]) == 0
    printed = capsys.readouterr().out
    assert "viewer: http://127.0.0.1:" in printed
    assert len(read_tum_trajectory(out / "trajectory.txt")[0]) == N_FRAMES


def test_bad_viewer_port_is_one_sentence(small_room, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(small_room), "--out", str(out), "--viewer", "--viewer-port", "70000"]) == 2
    assert "viewer port must be in 0..65535" in capsys.readouterr().err
    assert not out.exists()  # refused before the run folder was made
