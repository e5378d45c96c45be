"""Does joining line (LBD) words to the ORB words help place recognition? Measured, same process.

Training: a point vocabulary (ORB) and a line vocabulary (LBD, the same 256-bit k-majority
training), k=10 L=3 each, on frames rendered in memory (320x240) of the room, textureless, loop
and multiroom presets, seeds 100-101 (30 frames each). Test: 48-frame paths of the room and
textureless presets, seed 0 (not trained on). Three bags per frame: points only, lines only, and
points + lines joined into one bag (line word ids offset past the point words; tf-idf over all
of the frame's descriptors, one L1 normalisation) — the baseline is points only.

Metrics per test sequence (ground-truth poses): "same place" pairs have centres < 0.5 m and
viewing directions < 20° apart, "different" pairs directions > 60° apart; ``auc`` is the
probability that a same-place pair outscores a different-place pair; ``top1`` is the share of
odd frames whose best keyframe (even frames, database query) is the same place.

    .venv/bin/python benchmarks/loop_lines.py
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

from _common import write_results
from mgslam.config.tracking import TrackingConfig
from mgslam.datasets.synthetic import SynthConfig
from mgslam.datasets.synthetic.views import render_path_views
from mgslam.features import Extractor
from mgslam.features.vocabulary import bow_score, bow_vector
from mgslam.features.vocabulary_training import TrainingSettings, train_vocabulary
from mgslam.tracking.keyframe_database import KeyframeDatabase

RESULTS = Path(__file__).resolve().parent / "results" / "loop_lines.json"
TRAIN = [(p, s) for p in ("room", "textureless", "loop", "multiroom") for s in (100, 101)]
TEST = [("room", 0), ("textureless", 0)]


def _features(preset: str, seed: int, frames: int):
    """Per frame (ORB descriptors, LBD descriptors) and the poses, as the tracker extracts them."""
    config = SynthConfig(preset=preset, seed=seed, frames=frames, width=320, height=240, texture_size_px=512)
    views = render_path_views(config)
    out = []
    with Extractor(TrackingConfig().features) as extractor:
        for rgb, depth in zip(views.rgb, views.depth_m, strict=True):
            f = extractor.extract(rgb, depth, views.camera)
            out.append((f.points.descriptors, f.lines.descriptors))
    return out, views.manhattan_from_cam


def _auc(same: np.ndarray, different: np.ndarray) -> float:
    scores = np.r_[same, different]
    ranks = np.argsort(np.argsort(scores, kind="stable"), kind="stable") + 1.0
    return float((ranks[: same.size].sum() - same.size * (same.size + 1) / 2) / (same.size * different.size))


def _evaluate(bows, poses, n_words: int) -> dict:
    n = len(bows)
    centres, forward = poses[:, :3, 3], poses[:, :3, 2]
    dist = np.linalg.norm(centres[:, None] - centres[None], axis=2)
    angle = np.degrees(np.arccos(np.clip(forward @ forward.T, -1, 1)))
    same = (dist < 0.5) & (angle < 20) & ~np.eye(n, dtype=bool)
    different = angle > 60
    scores = np.array([[bow_score(a, b) for b in bows] for a in bows])
    db = KeyframeDatabase(n_words)
    for kf in range(0, n, 2):
        db.add(kf, bows[kf])
    top1 = [bool(same[q, hits[0].keyframe_id]) for q in range(1, n, 2) if (hits := db.query(bows[q], 1))]
    return {
        "auc": _auc(scores[same], scores[different]),
        "mean_same": float(scores[same].mean()),
        "mean_different": float(scores[different].mean()),
        "top1": float(np.mean(top1)) if top1 else 0.0,
    }


def main() -> None:
    load_before = os.getloadavg()
    start = time.perf_counter()
    train = [f for p, s in TRAIN for f in _features(p, s, 30)[0]]
    render_s = time.perf_counter() - start
    settings = TrainingSettings(branching=10, depth=3)
    points = train_vocabulary([p for p, _ in train], settings)
    lines = train_vocabulary([ln for _, ln in train if len(ln)], settings)
    joint_idf = np.r_[points.word_idf, lines.word_idf]
    results = {
        "train_frames": len(train),
        "point_words": points.n_words,
        "line_words": lines.n_words,
        "tests": [],
    }
    print(f"load average before: {load_before[0]:.2f}; {len(train)} training frames in {render_s:.0f} s")
    print(f"{'sequence':>14} {'bag':>14} {'auc':>6} {'same':>6} {'diff':>6} {'top1':>6}")
    for preset, seed in TEST:
        feats, poses = _features(preset, seed, 48)
        pw = [points.words(p) for p, _ in feats]
        lw = [lines.words(ln) if len(ln) else np.zeros(0, np.int32) for _, ln in feats]
        bags = {
            "points": [points.bow_from_words(w) for w in pw],
            "lines": [lines.bow_from_words(w) for w in lw],
            "points+lines": [
                bow_vector(np.r_[p, l + points.n_words], joint_idf) for p, l in zip(pw, lw, strict=True)
            ],
        }
        row = {"sequence": f"{preset}_seed{seed}", "lines_per_frame": float(np.mean([len(l) for l in lw]))}
        for name, bows in bags.items():
            m = _evaluate(bows, poses, points.n_words + lines.n_words)
            row[name] = m
            print(f"{row['sequence']:>14} {name:>14} {m['auc']:6.3f} {m['mean_same']:6.3f} "
                  f"{m['mean_different']:6.3f} {m['top1']:6.2f}")  # fmt: skip
        results["tests"].append(row)
    write_results(RESULTS, " ".join(["benchmarks/loop_lines.py", *sys.argv[1:]]), load_before, results)


if __name__ == "__main__":
    main()
