"""The rerun recording of a run (``mgslam run --rerun``), fed the pipeline's events and read back
with rerun's own .rrd reader."""

import sys

import numpy as np
import pytest
from tests.unit.viewer.live_events import CAMERA, frame_event, map_event, orange_wall
from tests.unit.viewer.rerun_recording import array, frames_of, read_recording

from mgslam.config.rerun_log import RerunConfig
from mgslam.io.ply_gaussians import sh_dc_to_rgb

N_FRAMES = 12


def _record(path, config: RerunConfig, n_frames: int = N_FRAMES):
    from mgslam.viewer.rerun_log import RerunLogger

    logger = RerunLogger(path, CAMERA, config, name="rerun test")
    for i in range(n_frames):
        logger.frame_tracked(frame_event(i, keyframe=i % 3 == 0))
        if i % 3 == 0:
            logger.map_updated(map_event(i // 3 + 1))
    logger.map_updated(map_event(n_frames // 3, final=True))
    assert not path.exists()  # written under the partial name until the run ends
    logger.run_finished()
    return logger


def test_every_frame_pose_features_and_the_maps_are_recorded(tmp_path):
    pytest.importorskip("rerun")
    path = tmp_path / "run.rrd"
    logger = _record(path, RerunConfig(images_every=4, map_every_s=60.0))
    rows = read_recording(path)
    every = list(range(N_FRAMES))
    for entity in ("world/camera", "world/camera/image", "world/camera/image/points",
                   "world/camera/image/lines", "world/trajectory", "tracking/point_inliers"):
        assert frames_of(rows[entity]) == every, entity
    assert [row["sensor_time"] for row in rows["world/camera"]] == [round(i / 30 * 1e9) for i in every]
    # images every 4th frame, colour as JPEG, depth in millimetres
    assert frames_of(rows["world/camera/image/rgb"]) == [0, 4, 8]
    assert rows["world/camera/image/rgb"][0]["EncodedImage:media_type"] == ["image/jpeg"]
    assert frames_of(rows["world/camera/image/depth"]) == [0, 4, 8]
    assert rows["world/camera/image/depth"][0]["DepthImage:meter"] == [1000.0]
    # the camera moves 5 cm along x per frame (frame_event); the pinhole is the camera's K
    for row in rows["world/camera"]:
        translation = array(row, "Transform3D:translation")
        np.testing.assert_allclose(translation, [0.05 * row["frame"], 0, 0], atol=1e-6)
    np.testing.assert_allclose(array(rows["world/camera/image"][0], "Pinhole:image_from_camera"),
                               CAMERA.K.T.ravel(), atol=1e-6)  # rerun stores the matrix column-major
    # 20 tracked points and 2 segments of 2 points per frame; the whole path at the last frame
    assert all(len(row["Points2D:positions"]) == 20 for row in rows["world/camera/image/points"])
    assert all(len(row["LineStrips2D:strips"]) == 2 for row in rows["world/camera/image/lines"])
    path_m = np.asarray(rows["world/trajectory"][-1]["LineStrips3D:strips"][0])
    np.testing.assert_allclose(path_m[:, 0], 0.05 * np.arange(N_FRAMES), atol=1e-6)
    keyframes = sorted(e for e in rows if e.startswith("world/keyframes/") and e.count("/") == 2)
    assert keyframes == [f"world/keyframes/kf_{i:05d}" for i in range(0, N_FRAMES, 3)]
    # map_every_s = 60: the first map, then only the final one, as the wall's Gaussians
    maps = rows["world/map"]
    assert len(maps) == 2 and logger.logged["maps"] == 2
    wall = orange_wall()
    np.testing.assert_allclose(np.asarray(maps[-1]["GaussianSplats3D:centers"]), wall.means, atol=1e-6)
    np.testing.assert_allclose(np.asarray(maps[-1]["GaussianSplats3D:scales"]), np.exp(wall.log_scales),
                               rtol=1e-5)
    rgba = np.asarray(maps[-1]["GaussianSplats3D:colors"], np.uint32)  # packed 0xRRGGBBAA
    expected = np.round(np.clip(sh_dc_to_rgb(wall.sh_dc[:1]), 0, 1)[0] * 255)
    np.testing.assert_allclose([(rgba[0] >> s) & 255 for s in (24, 16, 8)], expected, atol=1)
    assert (rgba[0] & 255) == round(255 / (1 + np.exp(-6.0)))
    assert logger.logged == {"frames": N_FRAMES, "images": 3, "keyframes": 4, "maps": 2}
    assert logger.cpu_s > 0
    assert not (tmp_path / ".run.rrd.partial").exists()


def test_uncompressed_colour_without_depth(tmp_path):
    pytest.importorskip("rerun")
    path = tmp_path / "raw.rrd"
    _record(path, RerunConfig(jpeg_quality=0, depth=False), n_frames=3)
    rows = read_recording(path)
    assert frames_of(rows["world/camera/image/rgb"]) == [0, 1, 2]
    assert "Image:buffer" in rows["world/camera/image/rgb"][0]
    assert "world/camera/image/depth" not in rows


def test_a_failing_snapshot_does_not_stop_the_recording(tmp_path):
    pytest.importorskip("rerun")
    from mgslam.pipeline.events import MapUpdated
    from mgslam.viewer.rerun_log import RerunLogger

    def broken():
        raise RuntimeError("mapper gone")

    logger = RerunLogger(tmp_path / "r.rrd", CAMERA, RerunConfig())
    logger.map_updated(MapUpdated(1, 5, broken))
    logger.frame_tracked(frame_event(0, keyframe=True))
    logger.run_finished()
    assert logger.logged["frames"] == 1 and logger.logged["maps"] == 0
    assert frames_of(read_recording(tmp_path / "r.rrd")["world/camera"]) == [0]


def test_missing_rerun_is_one_sentence_saying_how_to_install(monkeypatch):
    from mgslam.viewer.rerun_log import RerunError, import_rerun

    monkeypatch.setitem(sys.modules, "rerun", None)
    with pytest.raises(RerunError, match=r"pip install 'mgslam\[rerun\]'"):
        import_rerun()
