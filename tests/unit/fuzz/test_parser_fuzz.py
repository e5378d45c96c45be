"""Fuzzing the parsers: every input either parses to a valid result or raises a MgslamError.

Targets: TUM trajectories, rgb.txt/depth.txt lists, associations.txt (through the TUM loader's
frame listing), intrinsics.json, camera.yaml, Replica's traj.txt rows, ScanNet's 4x4 matrix files,
3DGS PLY files and the labelled mesh PLY (headers and bodies), depth PNGs and colour JPEGs (container
check and decoding). ``make test`` runs
:data:`SHORT_CASES` cases per target (deterministic); the ``slow`` marker runs :data:`LONG_CASES`
per target (>= 10,000 in all), with fresh random inputs on every run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tests.unit.fuzz import inputs

from mgslam.datasets.calibration import OPENCV_DISTORTION_COUNTS, read_calibration_file
from mgslam.datasets.imagefiles import read_checked_depth, read_checked_rgb
from mgslam.datasets.lists import read_timestamped_list
from mgslam.datasets.numbered import read_matrix_rows
from mgslam.datasets.scannet import read_matrix_file
from mgslam.datasets.synthetic.ply import read_labelled_mesh_ply
from mgslam.datasets.tum import tum_frame_files
from mgslam.errors import MgslamError
from mgslam.io.ply_gaussians import read_gaussian_ply
from mgslam.io.trajectory import read_tum_trajectory

SHORT_CASES = 40
LONG_CASES = 1000


def _check_trajectory(result) -> None:
    stamps, poses = result
    assert stamps.shape == (len(poses),) and poses.shape == (len(stamps), 4, 4) and len(stamps) > 0
    assert np.all(np.isfinite(stamps)) and np.all(np.isfinite(poses))
    rotations = poses[:, :3, :3]
    np.testing.assert_allclose(
        rotations @ rotations.transpose(0, 2, 1), np.broadcast_to(np.eye(3), rotations.shape), atol=1e-9
    )
    np.testing.assert_array_equal(poses[:, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (len(poses), 4)))


def _check_list(result) -> None:
    assert result and all(math.isfinite(stamp) and len(columns) >= 1 for stamp, columns in result)


def _check_frame_files(result) -> None:
    files, listing = result
    assert listing == "associations.txt" and files
    assert all(math.isfinite(f.timestamp_s) and f.rgb.is_file() and f.depth.is_file() for f in files)


def _check_calibration(result) -> None:
    camera, depth_scale = result
    numbers = (camera.fx, camera.fy, camera.cx, camera.cy, *(camera.distortion or ()))
    assert all(isinstance(v, float) and math.isfinite(v) for v in numbers)
    assert camera.fx > 0 and camera.fy > 0
    assert isinstance(camera.width, int) and isinstance(camera.height, int)
    assert 1 <= camera.width <= 65536 and 1 <= camera.height <= 65536
    assert camera.distortion is None or len(camera.distortion) in OPENCV_DISTORTION_COUNTS
    assert depth_scale is None or (math.isfinite(depth_scale) and depth_scale > 0)


def _check_matrices(result) -> None:
    assert result.ndim == 3 and result.shape[1:] == (4, 4) and len(result) and np.all(np.isfinite(result))


def _check_matrix(result) -> None:
    assert result.shape == (4, 4) and result.dtype == np.float64


def _check_gaussians(result) -> None:
    n = len(result)
    assert result.means.shape == (n, 3) and result.quats_xyzw.shape == (n, 4)
    assert all(
        a.dtype == np.float32 for a in (result.means, result.log_scales, result.quats_xyzw, result.sh_dc)
    )
    assert result.anchor_kf is None or result.anchor_kf.dtype == np.int32


def _check_depth(result) -> None:
    assert result.ndim == 2 and result.dtype == np.float32 and np.all(np.isfinite(result) & (result >= 0))


def _check_rgb(result) -> None:
    assert result.ndim == 3 and result.shape[2] == 3 and result.dtype == np.uint8


def _check_mesh(result) -> None:
    vertices, triangles, labels, colours = result
    assert vertices.shape[1:] == (3,) and triangles.shape[1:] == (3,) and len(labels) == len(triangles)
    assert colours.shape == (len(triangles), 3)
    assert not len(triangles) or (triangles.min() >= 0 and triangles.max() < len(vertices))


@dataclass(frozen=True)
class Target:
    """One parser: the file name it reads, how to call it on that file, and what a valid result is."""

    file_name: str
    parse: Callable[[Path], object]
    check: Callable[[object], None]
    files: st.SearchStrategy[bytes]


def _associations(path: Path):
    (path.parent / "rgb").mkdir(exist_ok=True)
    (path.parent / "depth").mkdir(exist_ok=True)
    for name in ("rgb/0.png", "depth/0.png", "rgb/1.png", "depth/1.png"):
        (path.parent / name).touch()
    return tum_frame_files(path.parent)


TARGETS = {
    "tum_trajectory": Target(
        "groundtruth.txt",
        read_tum_trajectory,
        _check_trajectory,
        inputs.text_files([inputs.trajectory_seed()]),
    ),
    "list": Target("rgb.txt", read_timestamped_list, _check_list, inputs.text_files([inputs.LIST_SEED])),
    "associations": Target(
        "associations.txt", _associations, _check_frame_files, inputs.text_files(inputs.ASSOCIATIONS_SEEDS)
    ),
    "intrinsics_json": Target(
        "intrinsics.json", read_calibration_file, _check_calibration, inputs.json_files()
    ),
    "camera_yaml": Target("camera.yaml", read_calibration_file, _check_calibration, inputs.yaml_files()),
    "replica_traj": Target(
        "traj.txt", read_matrix_rows, _check_matrices, inputs.text_files([inputs.MATRIX_SEED])
    ),
    "scannet_matrix": Target(
        "pose.txt", read_matrix_file, _check_matrix, inputs.text_files([inputs.MATRIX_SEED.split(b"\n")[0]])
    ),
    "gaussian_ply": Target("map.ply", read_gaussian_ply, _check_gaussians, inputs.gaussian_ply_files()),
    "depth_png": Target(
        "depth.png", lambda path: read_checked_depth(path, 5000.0), _check_depth, inputs.image_files(".png")
    ),
    "rgb_jpeg": Target("rgb.jpg", read_checked_rgb, _check_rgb, inputs.image_files(".jpg")),
    "mesh_ply": Target("mesh.ply", read_labelled_mesh_ply, _check_mesh, inputs.mesh_ply_files()),
}


def _fuzz(target: Target, folder: Path, cases: int, derandomize: bool) -> int:
    """Runs ``cases`` inputs through ``target``; returns how many ran."""
    path = folder / target.file_name
    ran = 0

    @settings(
        max_examples=cases,
        derandomize=derandomize,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(target.files)
    def one(data: bytes) -> None:
        nonlocal ran
        ran += 1
        path.write_bytes(data)
        try:
            result = target.parse(path)
        except MgslamError as exc:
            assert str(exc) and "\n" not in str(exc), repr(exc)
            return
        target.check(result)

    one()
    return ran


@pytest.mark.parametrize("name", TARGETS)
def test_parser_fuzz_short(name, tmp_path):
    assert _fuzz(TARGETS[name], tmp_path, SHORT_CASES, derandomize=True) >= SHORT_CASES


@pytest.mark.slow
@pytest.mark.parametrize("name", TARGETS)
def test_parser_fuzz_long(name, tmp_path):
    assert len(TARGETS) * LONG_CASES >= 10_000
    assert _fuzz(TARGETS[name], tmp_path, LONG_CASES, derandomize=False) >= LONG_CASES


@pytest.mark.parametrize(
    ("name", "data"),
    [
        ("camera_yaml", b"fx: !!bool 0.0"),  # KeyError inside PyYAML's bool constructor
        ("gaussian_ply", b"ply\nformat ascii 1.0\nelement vertex 0\nproperty  \nend_header\n"),  # IndexError
    ],
)
def test_inputs_the_long_fuzz_found(name, data, tmp_path):
    target = TARGETS[name]
    (tmp_path / target.file_name).write_bytes(data)
    with pytest.raises(MgslamError):
        target.parse(tmp_path / target.file_name)


def test_a_damaged_png_chunk_name_does_not_break_the_line(tmp_path):
    """Found by the long fuzz: a chunk type holding a newline byte was echoed into the message."""
    data = bytearray(inputs.image_seeds(".png")[0])
    data[data.index(b"IDAT") + 3] = ord("\n")
    (tmp_path / "depth.png").write_bytes(bytes(data))
    with pytest.raises(MgslamError, match=r"corrupt PNG \(checksum mismatch in the b'IDA\\n' chunk\)$"):
        TARGETS["depth_png"].parse(tmp_path / "depth.png")
