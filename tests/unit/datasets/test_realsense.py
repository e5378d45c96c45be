"""Live RealSense input driven by a fake pyrealsense2 module (no camera here): device selection,
the intrinsics mapping, depth in metres, capture on demand and the error sentences."""

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from mgslam.datasets import open_sequence
from mgslam.datasets.realsense import (
    MISSING_PYREALSENSE,
    STREAM_FPS,
    camera_from_intrinsics,
    import_pyrealsense2,
    is_realsense_uri,
    open_realsense,
    serial_of,
)
from mgslam.errors import DatasetError

W, H = 64, 48
DEPTH_SCALE_M = 0.001  # D400 default: 1 mm per unit
BROWN, INVERSE_BROWN = "brown_conrady", "inverse_brown_conrady"


def _intrinsics(model, coeffs):
    """``rs.intrinsics`` of the fake colour stream."""
    return SimpleNamespace(width=W, height=H, fx=50.0, fy=51.0, ppx=31.5, ppy=23.5, model=model,
                           coeffs=coeffs)


class _VideoFrame:
    def __init__(self, data: np.ndarray) -> None:
        self.data = data

    def get_data(self):
        return memoryview(self.data)  # pyrealsense2 frames expose the buffer protocol

    def __bool__(self) -> bool:
        return self.data is not None


class _Frameset:
    def __init__(self, index: int, with_depth: bool = True) -> None:
        self.index = index
        rgb = np.zeros((H, W, 3), np.uint8)
        rgb[..., 0] = index  # red channel = frame number
        rgb[:, :, 1] = np.arange(W, dtype=np.uint8)  # green ramp along x
        self.color = _VideoFrame(rgb)
        depth = np.full((H, W), 1000 + 10 * index, np.uint16) if with_depth else None
        self.depth = _VideoFrame(depth)

    def get_color_frame(self):
        return self.color

    def get_depth_frame(self):
        return self.depth

    def get_timestamp(self) -> float:  # milliseconds
        return 1.7e12 + 1000.0 * self.index / STREAM_FPS


class _Pipeline:
    def __init__(self, rs) -> None:
        self.rs, self.delivered, self.stopped, self.config = rs, 0, 0, None

    def start(self, config):
        if self.rs.fail_start:
            raise RuntimeError("Couldn't resolve requests")
        self.config = config
        self.rs.pipelines.append(self)
        intrinsics = _intrinsics(self.rs.model, self.rs.coeffs)
        video_profile = SimpleNamespace(get_intrinsics=lambda: intrinsics)
        stream = SimpleNamespace(as_video_stream_profile=lambda: video_profile)
        sensor = SimpleNamespace(get_depth_scale=lambda: DEPTH_SCALE_M)
        device = SimpleNamespace(first_depth_sensor=lambda: sensor)
        return SimpleNamespace(get_device=lambda: device, get_stream=lambda kind: stream)

    def wait_for_frames(self, timeout_ms):
        if self.delivered >= self.rs.frames_available:
            raise RuntimeError(f"Frame didn't arrive within {timeout_ms}")
        frameset = _Frameset(self.delivered, with_depth=self.delivered != self.rs.frame_without_depth)
        self.delivered += 1
        return frameset

    def stop(self) -> None:
        self.stopped += 1


class _Config:
    def __init__(self) -> None:
        self.device, self.streams = None, []

    def enable_device(self, serial) -> None:
        self.device = serial

    def enable_stream(self, *args) -> None:
        self.streams.append(args)


def fake_rs(serials=("123456",), model=INVERSE_BROWN, coeffs=(0.0,) * 5, frames_available=100,
            fail_start=False, frame_without_depth=-1):
    """A pyrealsense2 stand-in with the attributes mgslam uses."""
    rs = SimpleNamespace(
        camera_info=SimpleNamespace(serial_number="serial"),
        stream=SimpleNamespace(color="color", depth="depth"),
        format=SimpleNamespace(rgb8="rgb8", z16="z16"),
        distortion=SimpleNamespace(brown_conrady=BROWN, inverse_brown_conrady=INVERSE_BROWN),
        config=_Config, model=model, coeffs=coeffs, frames_available=frames_available,
        fail_start=fail_start, frame_without_depth=frame_without_depth, pipelines=[],
    )
    devices = [SimpleNamespace(get_info=lambda key, s=s: s) for s in serials]
    rs.context = lambda: SimpleNamespace(query_devices=lambda: devices)
    rs.pipeline = lambda: _Pipeline(rs)
    rs.align = lambda to: SimpleNamespace(process=lambda frames: frames, to=to)
    return rs


def test_uri_and_serial():
    assert is_realsense_uri("realsense://") and is_realsense_uri("realsense://0123")
    # argparse gives a Path, which folds the double slash
    from pathlib import Path

    assert serial_of(Path("realsense://0123")) == "0123" and serial_of(Path("realsense://")) is None
    assert not is_realsense_uri("data/realsense")


def test_frames_are_captured_on_demand_in_metres_with_device_timestamps():
    rs = fake_rs()
    sequence = open_realsense("realsense://", n_frames=5, rs=rs)
    pipeline = rs.pipelines[0]
    assert pipeline.config.device == "123456"
    assert pipeline.config.streams == [("color", 640, 480, "rgb8", 30), ("depth", 640, 480, "z16", 30)]
    assert len(sequence) == 5 and pipeline.delivered == 0 and sequence.name == "realsense-123456"
    camera = sequence.camera
    intrinsics = (camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height)
    assert intrinsics == (50, 51, 31.5, 23.5, W, H)
    # before any capture: predicted timestamps one frame period apart
    np.testing.assert_allclose(np.diff(sequence.timestamps), 1 / STREAM_FPS)
    frame = sequence[2]  # frames 0 and 1 are captured (and kept) on the way
    assert pipeline.delivered == 3 and frame.index == 2
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (H, W, 3) and (frame.rgb[..., 0] == 2).all()
    assert frame.depth.dtype == np.float32 and np.allclose(frame.depth, 1.020)  # 1020 units of 1 mm
    assert frame.timestamp == pytest.approx(1.7e9 + 2 / STREAM_FPS)
    assert sequence[0].rgb[0, 0, 0] == 0 and pipeline.delivered == 3  # read again from memory
    np.testing.assert_allclose(sequence.timestamps[:3], 1.7e9 + np.arange(3) / STREAM_FPS)
    np.testing.assert_allclose(sequence.timestamps[3:], 1.7e9 + np.arange(3, 5) / STREAM_FPS)
    assert [f.index for f in sequence] == list(range(5)) and pipeline.stopped == 1  # stopped after the last


def test_brown_conrady_distortion_is_undone():
    coeffs = (0.1, -0.05, 0.001, 0.002, 0.01)
    rs = fake_rs(model=BROWN, coeffs=coeffs)
    camera = camera_from_intrinsics(rs, _intrinsics(BROWN, coeffs))
    assert camera.distortion == coeffs
    sequence = open_realsense("realsense://123456", n_frames=2, rs=rs)
    assert sequence.camera.distortion is None  # frames come undistorted
    K = camera.K
    map_x, map_y = cv2.initUndistortRectifyMap(K, np.asarray(coeffs), None, K, (W, H), cv2.CV_32FC1)
    green = sequence[0].rgb[..., 1].astype(np.float64)
    inside = (map_x >= 0) & (map_x <= W - 1) & (map_y >= 0) & (map_y <= H - 1)
    # the green channel is the column index: undistorted, each pixel holds the column it samples
    np.testing.assert_allclose(green[inside], map_x[inside], atol=1.0)


def test_inverse_brown_conrady_with_coefficients_is_used_as_a_pinhole(caplog):
    coeffs = (0.1, 0.0, 0.0, 0.0, 0.0)
    rs = fake_rs(model=INVERSE_BROWN, coeffs=coeffs)
    assert camera_from_intrinsics(rs, _intrinsics(INVERSE_BROWN, coeffs)).distortion is None
    assert "not undistorted" in caplog.text


@pytest.mark.parametrize(
    ("uri", "changes", "n_frames", "message"),
    [
        ("realsense://", {}, None, "needs --max-frames N"),
        ("realsense://", {"serials": ()}, 5, "no RealSense camera is connected"),
        ("realsense://", {"serials": ("1", "2")}, 5, r"2 RealSense cameras are connected \(1, 2\); name one"),
        ("realsense://999", {}, 5, r"no RealSense camera with serial 999 \(connected: 123456\)"),
        ("realsense://", {"fail_start": True}, 5, "cannot stream 640×480 colour and depth at 30 Hz"),
    ],
)
def test_errors_are_one_sentence(uri, changes, n_frames, message):
    with pytest.raises(DatasetError, match=message):
        open_realsense(uri, n_frames=n_frames, rs=fake_rs(**changes))


def test_a_camera_that_stops_sending_or_drops_depth_fails_that_frame_only():
    rs = fake_rs(frames_available=3, frame_without_depth=1)
    sequence = open_realsense("realsense://", n_frames=4, rs=rs)
    assert sequence[0].index == 0
    with pytest.raises(DatasetError, match="without its depth image"):
        sequence[1]
    with pytest.raises(DatasetError, match="no frame from the camera within 5 s"):
        sequence[3]


def test_missing_pyrealsense2_is_one_sentence(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pyrealsense2", None)
    with pytest.raises(DatasetError, match=r"pip install 'mgslam\[realsense\]'") as error:
        import_pyrealsense2()
    assert str(error.value) == MISSING_PYREALSENSE
    with pytest.raises(DatasetError, match="pyrealsense2"):
        open_sequence("realsense://", max_frames=10)


def test_mgslam_run_realsense_says_what_is_missing(monkeypatch, tmp_path, capsys):
    import sys

    from mgslam.cli import main

    out = ["--out", str(tmp_path / "run"), "--no-progress"]
    assert main(["run", "realsense://", *out]) == 2
    assert "realsense://: a live camera needs --max-frames N" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)
    assert main(["run", "realsense://0123", "--max-frames", "30", *out]) == 2
    assert MISSING_PYREALSENSE in capsys.readouterr().err
    assert main(["run", "realsense://", "--max-frames", "30", "--resume", *out]) == 2
    assert "a live camera run cannot be resumed" in capsys.readouterr().err
    assert main(["info", "realsense://"]) == 2
    assert "not a live camera" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
