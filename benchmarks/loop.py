"""Benchmark of the loop-closure foundations: vocabulary, keyframe database, pose graph.

- Vocabulary: the shipped file's size on disk; words per image (native lookup of one image's
  ORB descriptors vs its numpy twin); training time of a k=10, L=4 tree on the benchmark images.
- Keyframe database: query time per keyframe at 100 and 1000 keyframes, ``query`` (top 10) and
  ``loop_candidates`` (ORB-SLAM2's filters, covisibility = 10 neighbours in time), against a
  brute-force scan scoring every keyframe with ``bow_score`` in the same process (the ratio).
  Keyframe vectors are real: ORB bag-of-words vectors of icl_office_kt0 frames (every 4th) with
  the shipped vocabulary; beyond the frames available they repeat with 20% of their words dropped
  at random, so posting lists are as long as on a real sequence that revisits its scenes.
- Pose graph: an SE(3) circle of 100 / 1000 nodes with odometry, two covisibility edges per node
  and one loop edge, optimised from drifted odometry; native LM vs the numpy twin (100 nodes).

The machine may be shared: the load average before and after is recorded.

    .venv/bin/python benchmarks/loop.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from _common import write_results
from mgslam.config.tracking import TrackingConfig
from mgslam.datasets import open_sequence
from mgslam.features.orb import OrbExtractor
from mgslam.features.vocabulary import BowVector, bow_score
from mgslam.features.vocabulary_file import DEFAULT_VOCABULARY_FILE, default_vocabulary
from mgslam.features.vocabulary_training import TrainingSettings, train_vocabulary
from mgslam.geometry import exp_se3, invert
from mgslam.ops.pose_graph import optimize_pose_graph, optimize_pose_graph_reference
from mgslam.ops.vocabulary import vocabulary_lookup_reference
from mgslam.tracking.keyframe_database import KeyframeDatabase

RESULTS = Path(__file__).resolve().parent / "results" / "loop.json"
DATA = Path(os.environ.get("MGSLAM_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
QUERY_TARGET_MS = 5.0


def _ms(fn, repeats: int) -> float:
    """Median wall time of ``fn()`` in milliseconds."""
    return _timed(fn, repeats)[0]


def _timed(fn, repeats: int) -> tuple[float, float]:
    """Median wall and process-CPU time of ``fn()`` in milliseconds (CPU time counts only this
    process's work, so it stays meaningful when other jobs share the cores)."""
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        fn()
        wall.append((time.perf_counter() - start) * 1e3)
        cpu.append((time.process_time() - start_cpu) * 1e3)
    return statistics.median(wall), statistics.median(cpu)


def _descriptors(n_images: int) -> list[np.ndarray]:
    seq = open_sequence(DATA / "icl_office_kt0")
    extractor = OrbExtractor(TrackingConfig().features.orb)
    step = max(len(seq) // n_images, 1)
    return [
        extractor.extract(cv2.cvtColor(seq[i].rgb, cv2.COLOR_RGB2GRAY)).descriptors
        for i in range(0, step * n_images, step)
    ]


def _thinned(bow: BowVector, rng: np.random.Generator) -> BowVector:
    keep = rng.random(len(bow)) >= 0.2
    w = bow.weights[keep]
    return BowVector(bow.word_ids[keep], w / w.sum())


def bench_database(bows: list[BowVector], queries: list[BowVector], n_keyframes: int, repeats: int) -> dict:
    rng = np.random.default_rng(0)
    vocab = default_vocabulary()
    db = KeyframeDatabase(vocab.n_words)
    stored = {}
    for kf in range(n_keyframes):
        b = bows[kf] if kf < len(bows) else _thinned(bows[kf % len(bows)], rng)
        db.add(kf, b)
        stored[kf] = b

    def covisibility(kf: int) -> list[int]:
        return [k for k in range(kf - 5, kf + 6) if k != kf and 0 <= k < n_keyframes]

    def run_query():
        for q in queries:
            db.query(q, 10)

    def run_loop():
        for kf in range(0, n_keyframes, max(n_keyframes // len(queries), 1)):
            db.loop_candidates(kf, covisibility)

    def run_brute():
        for q in queries:
            sorted(((bow_score(q, b), k) for k, b in stored.items()), reverse=True)[:10]

    n_loop = len(range(0, n_keyframes, max(n_keyframes // len(queries), 1)))
    query_ms, query_cpu_ms = (t / len(queries) for t in _timed(run_query, repeats))
    loop_ms = _ms(run_loop, repeats) / n_loop
    brute_ms = _ms(run_brute, max(1, repeats // 3)) / len(queries)
    return {
        "keyframes": n_keyframes,
        "mean_words_per_keyframe": float(np.mean([len(b) for b in stored.values()])),
        "query_ms": query_ms,
        "query_cpu_ms": query_cpu_ms,
        "loop_candidates_ms": loop_ms,
        "brute_force_ms": brute_ms,
        "ratio_brute_over_query": brute_ms / query_ms,
    }


def _circle_graph(n: int, rng: np.random.Generator):
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    radius = n * 0.1 / (2 * np.pi)  # 10 cm between nodes
    truth = np.stack([exp_se3(np.r_[0, 0, 0, 0, 0, a + np.pi / 2]) for a in angles])
    truth[:, :3, 3] = np.stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros(n)], 1)
    noise = [exp_se3(np.r_[rng.normal(0, 0.005, 3), rng.normal(0, 0.003, 3)]) for _ in range(n - 1)]
    initial = [truth[0]]
    for i in range(n - 1):
        initial.append(initial[-1] @ invert(truth[i]) @ truth[i + 1] @ noise[i])
    initial = np.stack(initial)
    edges = [(i, i + d) for i in range(n) for d in (1, 2, 3) if i + d < n] + [(n - 1, 0)]
    z = np.stack([invert(initial[i]) @ initial[j] for i, j in edges[:-1]] + [invert(truth[n - 1]) @ truth[0]])
    info = np.ones(len(edges))
    info[-1] = 100.0
    fixed = np.zeros(n, bool)
    fixed[0] = True
    return initial, fixed, np.array(edges), z, info


def bench_pose_graph(n: int, repeats: int, with_twin: bool) -> dict:
    graph = _circle_graph(n, np.random.default_rng(1))
    _, stats = optimize_pose_graph(*graph)
    native_ms, native_cpu_ms = _timed(lambda: optimize_pose_graph(*graph), repeats)
    out = {
        "nodes": n,
        "edges": len(graph[2]),
        "iterations": stats.iterations,
        "cost_before": stats.initial_cost,
        "cost_after": stats.final_cost,
        "native_ms": native_ms,
        "native_cpu_ms": native_cpu_ms,
    }
    if with_twin:
        twin_ms = _ms(lambda: optimize_pose_graph_reference(*graph), 1)
        out.update(numpy_twin_ms=twin_ms, ratio_twin_over_native=twin_ms / native_ms)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer images and repeats")
    args = parser.parse_args()
    load_before = os.getloadavg()
    repeats = 3 if args.quick else 7
    vocab = default_vocabulary()
    size = len(resources.files("mgslam.features").joinpath("data", DEFAULT_VOCABULARY_FILE).read_bytes())
    descs = _descriptors(25 if args.quick else 100)
    bows = [vocab.bow(d) for d in descs]
    queries = [vocab.bow(d) for d in _descriptors(20)[1::2]]
    lookup_native = _ms(lambda: [vocab.words(d) for d in descs[:20]], repeats) / 20
    lookup_twin = (
        _ms(
            lambda: [
                vocabulary_lookup_reference(
                    vocab.node_desc, vocab.first_child, vocab.n_children, vocab.node_word, d
                )
                for d in descs[:20]
            ],
            repeats,
        )
        / 20
    )
    train_images = descs[:30]
    start = time.perf_counter()
    trained = train_vocabulary(train_images, TrainingSettings(branching=10, depth=4))
    train_s = time.perf_counter() - start
    results = {
        "vocabulary": {
            "file": f"mgslam/features/data/{DEFAULT_VOCABULARY_FILE}",
            "size_bytes": size,
            "words": vocab.n_words,
            "branching": vocab.branching,
            "depth": vocab.depth,
            "training_images": vocab.n_training_images,
            "descriptors_per_image": float(np.mean([len(d) for d in descs])),
            "lookup_native_ms_per_image": lookup_native,
            "lookup_numpy_twin_ms_per_image": lookup_twin,
            "ratio_twin_over_native": lookup_twin / lookup_native,
            "train_k10_l4_images": len(train_images),
            "train_descriptors": int(sum(len(d) for d in train_images)),
            "train_words": trained.n_words,
            "train_s": train_s,
        },
        "database": [bench_database(bows, queries, n, repeats) for n in (100, 1000)],
        "pose_graph": [
            bench_pose_graph(100, repeats, True),
            bench_pose_graph(1000, max(1, repeats // 2), False),
        ],
        "query_target_ms": QUERY_TARGET_MS,
    }
    v = results["vocabulary"]
    print(f"load average before: {load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}")
    print(
        f"vocabulary: {v['words']} words (k={v['branching']}, L={v['depth']}), {size / 1024:.0f} KiB on disk"
    )
    print(
        f"  words of one image ({v['descriptors_per_image']:.0f} descriptors): "
        f"native {lookup_native:.2f} ms, "
        f"numpy twin {lookup_twin:.2f} ms (x{v['ratio_twin_over_native']:.1f})"
    )
    print(
        f"  training k=10 L=4 on {v['train_descriptors']} descriptors of {len(train_images)} images: "
        f"{train_s:.1f} s"
    )
    print(
        f"{'keyframes':>10} {'words/kf':>9} {'query ms':>9} {'(cpu)':>6} {'loop ms':>8} {'brute ms':>9} "
        f"{'ratio':>6}"
    )
    for r in results["database"]:
        print(
            f"{r['keyframes']:>10} {r['mean_words_per_keyframe']:>9.0f} {r['query_ms']:>9.3f} "
            f"{r['query_cpu_ms']:>6.3f} "
            f"{r['loop_candidates_ms']:>8.3f} {r['brute_force_ms']:>9.2f} {r['ratio_brute_over_query']:>6.1f}"
        )
    print(
        f"{'nodes':>10} {'edges':>6} {'iters':>6} {'native ms':>10} {'(cpu)':>6} {'twin ms':>9} "
        f"{'cost before->after':>22}"
    )
    for r in results["pose_graph"]:
        twin = f"{r['numpy_twin_ms']:.0f}" if "numpy_twin_ms" in r else "-"
        print(
            f"{r['nodes']:>10} {r['edges']:>6} {r['iterations']:>6} {r['native_ms']:>10.1f} "
            f"{r['native_cpu_ms']:>6.1f} {twin:>9} "
            f"{r['cost_before']:>10.3g} -> {r['cost_after']:.3g}"
        )
    write_results(RESULTS, " ".join(["benchmarks/loop.py", *sys.argv[1:]]), load_before, results)


if __name__ == "__main__":
    main()
