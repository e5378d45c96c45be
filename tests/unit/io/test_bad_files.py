"""io readers on damaged files: one DatasetError sentence naming the file, or the right result."""

import numpy as np
import pytest

from mgslam.errors import DatasetError
from mgslam.io.input_file import read_text_file
from mgslam.io.ply_gaussians import GaussianArrays, read_gaussian_ply, write_gaussian_ply
from mgslam.io.trajectory import read_tum_trajectory

_PROPS = "".join(
    f"property float {name}\n"
    for name in ["x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity"]
    + [f"scale_{i}" for i in range(3)]
    + [f"rot_{i}" for i in range(4)]
)
_ROW = " ".join(["0.5"] * 14)


def _ascii_ply(count: str = "1", props: str = _PROPS, body: str = _ROW + "\n", extra: str = "") -> bytes:
    return f"ply\nformat ascii 1.0\n{extra}element vertex {count}\n{props}end_header\n{body}".encode()


@pytest.mark.parametrize(
    ("data", "problem"),
    [
        (_ascii_ply("-1"), "element count must be a whole number >= 0 in 'element vertex -1'"),
        (_ascii_ply("1.5"), "element count must be a whole number >= 0"),
        (_ascii_ply("²"), "element count must be a whole number >= 0"),
        (_ascii_ply(props=_PROPS + "property float x\n"), "vertex property 'x' is declared twice"),
        (_ascii_ply(props=_PROPS + "property\n"), "unsupported vertex property 'property'"),
        (_ascii_ply(extra="element\n"), "malformed PLY element line 'element'"),
        (_ascii_ply(body=_ROW.replace("0.5", "x", 1) + "\n"), "malformed ASCII vertex data"),
        (
            _ascii_ply(props=_PROPS + "property float anchor_kf\n", body=_ROW + " 0.5\n"),
            "not whole keyframe ids",
        ),
        (b"ply\nformat ascii 1.0\ncomment end_header\n", "missing 'ply' magic or 'end_header'"),
    ],
)
def test_damaged_gaussian_ply(tmp_path, data, problem):
    path = tmp_path / "map.ply"
    path.write_bytes(data)
    with pytest.raises(DatasetError) as info:
        read_gaussian_ply(path)
    assert str(info.value).startswith(f"{path}: ") and problem in str(info.value), str(info.value)


def test_ascii_ply_with_no_vertices_and_a_second_vertex_element(tmp_path):
    path = tmp_path / "map.ply"
    path.write_bytes(
        _ascii_ply("0", extra="", body="").replace(
            b"end_header", b"element vertex 5\nproperty float q\nend_header"
        )
    )
    arrays = read_gaussian_ply(path)  # the second 'vertex' element's properties are not the first's
    assert len(arrays) == 0 and arrays.means.shape == (0, 3)


def test_a_huge_quaternion_is_normalised_without_overflow(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("0 1 2 3 1e300 0 0 1e300\n")
    _, poses = read_tum_trajectory(path)
    np.testing.assert_allclose(poses[0, :3, :3], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)
    for zero in ("0 0 0 0", "0 0 0 1e-300"):
        path.write_text(f"0 1 2 3 {zero}\n")
        with pytest.raises(DatasetError, match=r"t\.txt:1: quaternion is zero"):
            read_tum_trajectory(path)


def test_text_files_that_are_folders_links_or_not_utf8(tmp_path):
    (tmp_path / "folder").mkdir()
    with pytest.raises(DatasetError, match=r"folder: expected a list file, found a folder$"):
        read_text_file(tmp_path / "folder", "list file")
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    with pytest.raises(
        DatasetError, match=r"loop: cannot read the list file \(Too many levels of symbolic links\)"
    ):
        read_text_file(tmp_path / "loop", "list file")
    (tmp_path / "latin1.txt").write_bytes(b"ok\nno\xe9l\n")
    assert read_text_file(tmp_path / "latin1.txt", "list file") == "ok\nno\ufffdl\n"
    with pytest.raises(
        DatasetError, match=r"latin1\.txt: line 2 is not UTF-8 text \(byte 0xe9\); save the list"
    ):
        read_text_file(tmp_path / "latin1.txt", "list file", strict_utf8=True)


def test_an_empty_binary_map_round_trips(tmp_path):
    empty = GaussianArrays(
        *(np.zeros((0, k), np.float32) for k in (3, 3, 4)),
        np.zeros(0, np.float32),
        np.zeros((0, 3), np.float32),
    )
    write_gaussian_ply(tmp_path / "empty.ply", empty)
    back = read_gaussian_ply(tmp_path / "empty.ply")
    assert len(back) == 0 and back.quats_xyzw.shape == (0, 4)
