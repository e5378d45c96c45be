import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mgslam.errors import DatasetError
from mgslam.io.structure_file import StructureCalibration, StructurePlane, read_structure, write_structure


def _calibration() -> StructureCalibration:
    R = Rotation.from_euler("xyz", [10, -20, 35], degrees=True).as_matrix()
    return StructureCalibration(
        R_world_from_manhattan=R,
        up_axis=2,
        planes=(StructurePlane("floor", 2, -1.2, support=500), StructurePlane("wall", 0, 3.0)),
        boundary_min_m=np.array([-3.0, -2.5, -1.2]),
        boundary_max_m=np.array([3.0, 2.5, 1.6]),
        counts={"lines_used": 42},
    )


def test_round_trip_keeps_frames_and_planes(tmp_path):
    original = _calibration()
    write_structure(tmp_path / "structure.json", original)
    read = read_structure(tmp_path / "structure.json")
    np.testing.assert_allclose(read.R_world_from_manhattan, original.R_world_from_manhattan)
    np.testing.assert_allclose(read.up_in_world, original.R_world_from_manhattan[:, 2])
    assert read.plane("floor").offset_m == -1.2 and read.plane("ceiling") is None
    np.testing.assert_allclose(read.boundary_max_m, [3.0, 2.5, 1.6])
    assert read.counts == {"lines_used": 42}


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ({"version": 99}, "version"),
        ({"R_world_from_manhattan": [[2, 0, 0], [0, 1, 0], [0, 0, 1]]}, "rotation"),
        ({"up_axis": 3}, "up_axis"),
        ({"planes": [{"kind": "roof", "axis": 0, "offset_m": 1.0}]}, "malformed"),
    ],
)
def test_bad_files_name_file_and_problem(tmp_path, edit, message):
    path = tmp_path / "structure.json"
    write_structure(path, _calibration())
    data = json.loads(path.read_text())
    data.update(edit)
    path.write_text(json.dumps(data))
    with pytest.raises(DatasetError, match=message) as info:
        read_structure(path)
    assert str(path) in str(info.value)


def test_missing_file_says_how_to_make_it(tmp_path):
    with pytest.raises(DatasetError, match="mgslam complete"):
        read_structure(tmp_path / "structure.json")
