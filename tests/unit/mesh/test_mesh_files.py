"""mesh.ply (opens in Open3D with colours and normals), the run-folder inputs and `mgslam mesh` bad input."""

import numpy as np
import open3d as o3d
import pytest
from tests.unit.mesh.scenes import CAMERA, box_room, box_room_views

from mgslam.cli import main
from mgslam.config.mesh import MeshConfig
from mgslam.errors import DatasetError
from mgslam.io.ply_gaussians import GaussianArrays, write_gaussian_ply
from mgslam.io.ply_mesh import TriangleMeshArrays, read_mesh_ply, write_mesh_ply
from mgslam.io.trajectory import write_tum_trajectory
from mgslam.mesh.inputs import evenly_spread, read_mesh_inputs


def _tetrahedron() -> TriangleMeshArrays:
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
    normals = vertices - vertices.mean(axis=0)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return TriangleMeshArrays(
        vertices=vertices,
        triangles=np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.int32),
        normals=normals.astype(np.float32),
        colors=np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [10, 20, 30]], np.uint8),
    )


def test_mesh_ply_is_binary_little_endian_and_opens_in_open3d_with_colours_and_normals(tmp_path):
    mesh = _tetrahedron()
    path = tmp_path / "mesh.ply"
    write_mesh_ply(path, mesh, comment="test")
    header = path.read_bytes().split(b"end_header")[0].decode()
    assert "format binary_little_endian 1.0" in header
    for name in ("x", "y", "z", "nx", "ny", "nz", "red", "green", "blue"):
        assert f" {name}\n" in header
    assert "property list uchar int vertex_indices" in header
    loaded = o3d.io.read_triangle_mesh(str(path))
    assert loaded.has_vertex_colors() and loaded.has_vertex_normals()
    assert np.allclose(np.asarray(loaded.vertices), mesh.vertices)
    assert np.allclose(np.asarray(loaded.vertex_normals), mesh.normals, atol=1e-6)
    assert np.allclose(np.asarray(loaded.vertex_colors) * 255, mesh.colors, atol=0.5)
    assert np.array_equal(np.asarray(loaded.triangles), mesh.triangles)
    again = read_mesh_ply(path)
    assert np.array_equal(again.triangles, mesh.triangles) and np.array_equal(again.colors, mesh.colors)


def test_a_truncated_mesh_ply_is_refused(tmp_path):
    path = tmp_path / "mesh.ply"
    write_mesh_ply(path, _tetrahedron())
    path.write_bytes(path.read_bytes()[:-5])
    with pytest.raises(DatasetError, match="truncated"):
        read_mesh_ply(path)


def _run_folder(tmp_path, arrays: GaussianArrays | None):
    run = tmp_path / "run"
    run.mkdir()
    poses = box_room_views()
    write_tum_trajectory(run / "keyframes.txt", np.arange(len(poses)) * 0.1, poses)
    if arrays is not None:
        write_gaussian_ply(run / "map.ply", arrays)
    return run


def test_inputs_prefer_the_completed_map_and_spread_the_views(tmp_path):
    arrays = box_room(spacing_m=0.3)
    run = _run_folder(tmp_path, arrays)
    inputs = read_mesh_inputs(run, CAMERA, MeshConfig(max_views=5, resolution_scale=0.5))
    assert inputs.map_path.name == "map.ply" and len(inputs.world_from_cam) == 5
    assert (inputs.camera.width, inputs.camera.height) == (40, 30)
    half = GaussianArrays(**{k: v[: len(arrays) // 2] for k, v in vars(arrays).items() if v is not None})
    write_gaussian_ply(run / "map_completed.ply", half)
    inputs = read_mesh_inputs(run, CAMERA, MeshConfig())
    assert inputs.map_path.name == "map_completed.ply" and len(inputs.gaussians) == len(half)
    assert list(evenly_spread(10, 3)) == [0, 4, 9] and len(evenly_spread(4, 0)) == 4


@pytest.mark.parametrize("case", ["no_map", "empty_map"])
def test_mgslam_mesh_bad_input_is_one_sentence_and_exit_2(tmp_path, capsys, case):
    empty = box_room(spacing_m=0.3)
    empty = GaussianArrays(**{k: v[:0] for k, v in vars(empty).items() if v is not None})
    run = _run_folder(tmp_path, None if case == "no_map" else empty)
    assert main(["mesh", str(run), "--data", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    assert ("map.ply: not found" in err) if case == "no_map" else ("the Gaussian map is empty" in err)
