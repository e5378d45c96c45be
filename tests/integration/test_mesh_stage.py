"""The mesh stage of a small synthetic run: mesh.ply and mesh_tsdf.ply, metrics, `mgslam mesh`, failures."""

from __future__ import annotations

import dataclasses

import open3d as o3d

from mgslam.cli import main
from mgslam.config.mapping import MappingConfig
from mgslam.config.mesh import MeshConfig
from mgslam.config.slam import SlamConfig
from mgslam.datasets import open_sequence
from mgslam.eval.report import write_report
from mgslam.eval.run_evaluation import evaluate_run
from mgslam.io.run_dir import RunDirectory
from mgslam.pipeline.system import SlamSystem

TINY = SlamConfig(
    mapping=MappingConfig(resolution_scale=0.5, iters_per_keyframe=4, refine_iters=6, densify_every=0),
    mesh=MeshConfig(refine_iters=4, surface_points=20_000, poisson_depth=7, max_views=8),
    max_frames=20,
)


def test_run_writes_meshes_that_open_in_open3d_and_are_scored(small_room, tmp_path, capsys):
    sequence = open_sequence(small_room)
    run_dir = RunDirectory(tmp_path / "run")
    SlamSystem(sequence, TINY, run_dir).run(show_progress=False)
    for name in ("mesh.ply", "mesh_tsdf.ply"):
        mesh = o3d.io.read_triangle_mesh(str(run_dir.root / name))
        assert len(mesh.triangles) > 100 and mesh.has_vertex_colors() and mesh.has_vertex_normals()
    recorded = run_dir.read_metrics()["mesh"]
    assert set(recorded) == {"sugar", "tsdf"} and recorded["sugar"]["refine"]["iters"] == 4
    evaluation = evaluate_run(run_dir.root, sequence, every=20, localize_iters=0)
    scores = evaluation.to_dict()["mesh"]["meshes"]
    assert set(scores) == {"mesh.ply", "mesh_tsdf.ply"}
    assert 0 < scores["mesh.ply"]["surface"]["fscore_5cm"] <= 1
    page = write_report(run_dir.root, evaluation, sequence).read_text()
    section = page[page.index("<h2>Mesh</h2>") :]
    assert "mesh_tsdf.ply" in section and "F@5 cm" in section and "data:image/png;base64" in section
    # `mgslam mesh` rebuilds the TSDF mesh alone into mesh.ply
    assert main(["mesh", str(run_dir.root), "--method", "tsdf", "--data", str(small_room)]) == 0
    assert "tsdf" in capsys.readouterr().out


def test_a_failing_mesh_stage_is_a_warning_and_the_run_outputs_stay(
    small_room, tmp_path, caplog, monkeypatch
):
    import mgslam.pipeline.mesh_stage as stage

    def broken(*args, **kwargs):
        raise RuntimeError("Poisson ran out of memory")

    monkeypatch.setattr(stage, "build_meshes", broken)
    run_dir = RunDirectory(tmp_path / "run")
    config = dataclasses.replace(TINY, max_frames=8)
    SlamSystem(open_sequence(small_room), config, run_dir).run(show_progress=False)
    assert run_dir.map_ply.is_file() and run_dir.trajectory.is_file()
    assert not run_dir.mesh_ply.exists()
    assert "mesh stage failed" in caplog.text
    assert "Poisson ran out of memory" in run_dir.read_metrics()["mesh"]["error"]
