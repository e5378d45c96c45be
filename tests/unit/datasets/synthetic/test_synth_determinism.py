"""The output is a function of the seed: same seed → identical bytes, another seed → other data."""

from __future__ import annotations

import hashlib
from pathlib import Path


def _digests(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_same_seed_gives_identical_bytes_whatever_the_writer_thread_count(synth):
    fields = {"preset": "room", "frames": 4, "heldout_views": 2, "noise": True}
    a, _ = synth("det_a", seed=3, write_threads=2, **fields)
    b, _ = synth("det_b", seed=3, write_threads=0, **fields)
    digests_a, digests_b = _digests(a), _digests(b)
    assert len(digests_a) > 30 and "scene/mesh.ply" in digests_a and "heldout/rgb/000001.png" in digests_a
    # The saved config records the worker count; everything else is identical.
    assert (a / "scene" / "config.yaml").read_text().replace("write_threads: 2", "write_threads: 0") == (
        b / "scene" / "config.yaml"
    ).read_text()
    del digests_a["scene/config.yaml"], digests_b["scene/config.yaml"]
    assert digests_a == digests_b


def test_another_seed_gives_another_scene_path_and_noise(synth):
    fields = {"preset": "room", "frames": 4, "heldout_views": 2, "noise": True, "write_threads": 2}
    a, _ = synth("det_a", seed=3, **fields)
    c, _ = synth("det_c", seed=4, **fields)
    digests_a, digests_c = _digests(a), _digests(c)
    for name in (
        "scene/mesh.ply",
        "groundtruth.txt",
        "rgb/000000.png",
        "depth/000003.png",
        "heldout/rgb/000000.png",
    ):
        assert digests_a[name] != digests_c[name], name
