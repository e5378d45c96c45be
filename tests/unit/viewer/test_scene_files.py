"""What mgslam view reads: run folders, bare map and mesh PLY files, and bad input."""

import numpy as np
import pytest

from mgslam.errors import DatasetError
from mgslam.io.ply_gaussians import read_gaussian_ply
from mgslam.io.ply_mesh import TriangleMeshArrays, write_mesh_ply
from mgslam.io.run_dir import RunDirectory
from mgslam.viewer.scene_files import load_scene, ply_kind, thumbnail


def _mesh():
    return TriangleMeshArrays(
        vertices=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32),
        triangles=np.array([[0, 1, 2]], np.int32),
        normals=np.array([[0, 0, 1]] * 3, np.float32),
        colors=np.array([[200, 10, 10]] * 3, np.uint8),
    )


def test_run_folder_with_dataset(tiny_run):
    run, data = tiny_run
    scene = load_scene(run, data=data, image_width_px=32)
    files = RunDirectory(run, create=False)
    assert len(scene.map_splats) == len(read_gaussian_ply(files.map_ply))
    assert len(scene.completed_splats) == 10
    np.testing.assert_allclose(scene.completed_splats.centers[:, 1] - 2.0,
                               scene.map_splats.centers[:10, 1], atol=1e-6)
    assert len(scene.world_from_cam) == 12 and len(scene.keyframe_world_from_cam) == 4
    assert scene.camera is not None and scene.camera.width == 64
    assert [image.shape for image in scene.keyframe_images] == [(24, 32, 3)] * 4
    assert scene.mesh is None and scene.notes == []


def test_run_folder_without_its_dataset(tiny_run, tmp_path):
    run, _ = tiny_run
    scene = load_scene(run, data=tmp_path / "gone")
    assert scene.keyframe_images == [] and scene.camera is None
    assert len(scene.notes) == 1 and "gone" in scene.notes[0]


def test_bare_plys(tiny_run, tmp_path):
    run, _ = tiny_run
    files = RunDirectory(run, create=False)
    completed = load_scene(files.map_completed_ply)
    assert len(completed.map_splats) == 485 and len(completed.completed_splats) == 10
    write_mesh_ply(tmp_path / "mesh.ply", _mesh())
    assert ply_kind(tmp_path / "mesh.ply") == "mesh" and ply_kind(files.map_ply) == "gaussians"
    mesh_scene = load_scene(tmp_path / "mesh.ply")
    assert mesh_scene.map_splats is None and mesh_scene.mesh.n_triangles == 1


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "not a PLY file"),
        (b"PK\x03\x04zip", "not a PLY file"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n", "neither a 3DGS map"),
    ],
)
def test_bad_ply_is_named(tmp_path, content, message):
    path = tmp_path / "bad.ply"
    path.write_bytes(content)
    with pytest.raises(DatasetError, match=message) as info:
        load_scene(path)
    assert str(path) in str(info.value)


def test_missing_and_empty(tmp_path):
    with pytest.raises(DatasetError, match="no such run folder"):
        load_scene(tmp_path / "nothing")
    with pytest.raises(DatasetError, match="not a run folder"):
        load_scene(tmp_path)


def test_thumbnail_keeps_the_aspect_and_never_enlarges():
    rgb = np.zeros((480, 640, 3), np.uint8)
    assert thumbnail(rgb, 160).shape == (120, 160, 3)
    assert thumbnail(rgb, 1000) is rgb
