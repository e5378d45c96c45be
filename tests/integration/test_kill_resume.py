"""SIGKILL a real ``mgslam run`` at every stage, resume it, and get the uninterrupted run's files.

Each case runs the command line in a subprocess (:mod:`tests.integration.kill_driver`) that
SIGKILLs itself at one point: while tracking, right after each checkpoint write (every mapper
checkpoint and every stage marker), while mapping finishes its queue, during the final
refinement, between output files, and during the evaluation. ``--resume`` must then finish the
run to the same files as a run never interrupted: trajectory, tracking states, keyframes and
map.ply byte for byte (offline mode is deterministic from its seed), the same evaluation figures,
and a report; the killed run's lock file is taken over. The default suite kills inside the
refinement; ``slow`` kills in every stage and right after every checkpoint write.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mgslam.config import dump_yaml
from mgslam.config.mapping import MappingConfig
from mgslam.config.mesh import MeshConfig
from mgslam.config.slam import SlamConfig
from mgslam.datasets.synthetic import SynthConfig, synthesize

REPO = Path(__file__).resolve().parents[2]
COMPARED_FILES = ("trajectory.txt", "tracking_states.txt", "keyframes.txt", "map.ply")
TINY_MAPPING = MappingConfig(resolution_scale=0.5, iters_per_keyframe=4, refine_iters=12, densify_every=0)
TINY_MESH = MeshConfig(refine_iters=4, surface_points=20_000, poisson_depth=7, max_views=8)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """A small synthetic room and a config file of a fast mapping schedule."""
    root = tmp_path_factory.mktemp("kill")
    data = root / "room"
    synthesize(SynthConfig(preset="room", seed=5, frames=24, width=160, height=120, heldout_views=0), data)
    config = root / "config.yaml"
    tiny = SlamConfig(
        mapping=TINY_MAPPING, mesh=TINY_MESH, checkpoint_every_keyframes=2, evaluate_every=4
    )
    config.write_text(dump_yaml(tiny))
    return data, config


def _mgslam(point: str, n: int, scene, out: Path, *extra: str) -> subprocess.CompletedProcess:
    data, config = scene
    argv = ["run", str(data), "--out", str(out), "--config", str(config), "--no-progress", *extra]
    env = dict(os.environ, OMP_NUM_THREADS="2")
    return subprocess.run(
        [sys.executable, "-m", "tests.integration.kill_driver", point, str(n), "--", *argv],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=600,
    )


def _evaluation_figures(out: Path) -> dict:
    evaluation = json.loads((out / "metrics.json").read_text())["evaluation"]
    return {"trajectory": evaluation["trajectory"], "groups": evaluation["rendering"]["groups"]}


@pytest.fixture(scope="module")
def reference(scene, tmp_path_factory):
    """The uninterrupted run, with how many checkpoint writes and frames it made."""
    out = tmp_path_factory.mktemp("ref") / "run"
    done = _mgslam("none", 0, scene, out)
    assert done.returncode == 0, done.stderr
    counts = dict(
        line.split(": ", 1)
        for line in done.stderr.splitlines()
        if line.startswith(("checkpoint writes: ", "frames tracked: "))
    )
    return out, int(counts["checkpoint writes"]), int(counts["frames tracked"])


def _kill_and_resume(scene, reference, tmp_path, point: str, n: int) -> float:
    """Kills a run at (point, n), resumes it, compares with the reference; returns the seconds taken."""
    ref, _, _ = reference
    out = tmp_path / f"{point}-{n}"
    start = time.perf_counter()
    killed = _mgslam(point, n, scene, out)
    assert killed.returncode == -9, f"{point} {n} was not reached:\n{killed.stderr}"
    assert (out / "run.lock").is_file()  # the killed owner could not remove it
    resumed = _mgslam("none", 0, scene, out, "--resume")
    assert resumed.returncode == 0, f"resume after {point} {n}:\n{resumed.stderr}"
    assert "taking over the stale lock" in resumed.stderr
    for name in COMPARED_FILES:
        assert (out / name).read_bytes() == (ref / name).read_bytes(), f"{name} after a kill at {point} {n}"
    assert _evaluation_figures(out) == _evaluation_figures(ref), f"evaluation after a kill at {point} {n}"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["run"]["complete"] is True and (out / "report.html").is_file()
    assert not (out / "run.lock").exists()
    return time.perf_counter() - start


def _stage_points(n_writes: int, n_frames: int) -> list[tuple[str, int]]:
    return [
        ("track", n_frames // 2),  # tracking, after some checkpoints
        ("checkpoint", 1),  # right after the first mapper checkpoint
        ("finish", 1),  # mapping finishing its queue
        ("refine", 3),  # inside the final refinement
        ("checkpoint", n_writes - 2),  # right after the refinement's checkpoint
        ("outputs", 1),  # between output files
        ("evaluation", 1),  # during the evaluation
    ]


def test_resume_after_a_kill_in_the_refinement_gives_the_uninterrupted_run(scene, reference, tmp_path):
    """Killed inside the final refinement, a resume must not refine the part-refined map again."""
    seconds = _kill_and_resume(scene, reference, tmp_path, "refine", 3)
    print(f"1 kill point survived, {seconds:.1f} s")


@pytest.mark.slow
def test_resume_after_a_kill_in_each_stage_gives_the_uninterrupted_run(scene, reference, tmp_path):
    _, n_writes, n_frames = reference
    points = _stage_points(n_writes, n_frames)
    seconds = [_kill_and_resume(scene, reference, tmp_path, point, n) for point, n in points]
    print(f"{len(points)} kill points survived ({n_writes} checkpoint writes in a run), {sum(seconds):.1f} s")


def test_resume_of_a_complete_run_is_a_no_op_that_says_so(scene, reference, tmp_path):
    ref, _, _ = reference
    before = {p.name: p.stat().st_mtime_ns for p in ref.iterdir() if p.is_file()}
    again = _mgslam("none", 0, scene, ref, "--resume")
    assert again.returncode == 0, again.stderr
    assert "already complete" in again.stdout
    after = {p.name: p.stat().st_mtime_ns for p in ref.iterdir() if p.is_file() and p.name != "log.txt"}
    assert after == {k: v for k, v in before.items() if k != "log.txt"}


@pytest.mark.slow
def test_resume_after_a_kill_right_after_every_checkpoint_write(scene, reference, tmp_path):
    _, n_writes, n_frames = reference
    points = [("checkpoint", n) for n in range(2, n_writes + 1)] + [("track", 1), ("track", n_frames)]
    seconds = [_kill_and_resume(scene, reference, tmp_path, point, n) for point, n in points]
    print(f"{len(points)} kill points survived, {sum(seconds):.1f} s")
