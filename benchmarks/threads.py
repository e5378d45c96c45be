"""OpenMP wait policy under the pipeline's own concurrency: mapping steps beside feature extraction.

``mgslam`` sets ``OMP_WAIT_POLICY=PASSIVE`` on import (src/mgslam/__init__.py). This benchmark
runs the same workload in a child process per policy (the variable is read when OpenMP starts):
a mapping loop (render 640x480 forward + backward and an Adam step over 150k Gaussians, two
OpenMP/torch threads) while a second thread extracts features (the tracker's Extractor: ORB and
lines in two threads) from synthetic frames, as offline runs do. It reports the median mapping
step and extraction time per policy, alone and together, and the ACTIVE / PASSIVE ratios.

    .venv/bin/python benchmarks/threads.py [--steps 40]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "threads.json"
POLICIES = ("ACTIVE", "PASSIVE")


def _workload(steps: int) -> dict:
    import numpy as np
    import torch

    from _common import cached_synthetic
    from mgslam.datasets import open_sequence
    from mgslam.features import Extractor
    from mgslam.render import GaussianParams, render

    seq = open_sequence(cached_synthetic("room", 40, 640, 480))
    frames = [seq[i] for i in range(0, 40, 4)]
    rng = np.random.default_rng(0)
    n = 150_000
    means = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-1.5, 1.5, n), rng.uniform(1.5, 5, n)])
    tensors = [
        torch.tensor(means, dtype=torch.float32),
        torch.full((n, 3), float(np.log(0.02))),
        torch.tensor(rng.normal(size=(n, 4)), dtype=torch.float32),
        torch.zeros(n),
        torch.tensor(rng.uniform(0, 1, (n, 3)), dtype=torch.float32),
    ]
    params = [torch.nn.Parameter(t) for t in tensors]
    optimizer = torch.optim.Adam(params, lr=1e-3, eps=1e-15)
    camera = seq.camera

    def mapping_steps(count: int) -> list[float]:
        times = []
        for _ in range(count):
            t0 = time.perf_counter()
            out = render(GaussianParams(*params), camera, np.eye(4))
            (out.color.mean() + 0.1 * out.depth.mean()).backward()
            optimizer.step()
            optimizer.zero_grad()
            times.append((time.perf_counter() - t0) * 1e3)
        return times

    def extraction(stop: threading.Event, times: list[float]) -> None:
        with Extractor() as extractor:
            i = 0
            while not stop.is_set():
                f = frames[i % len(frames)]
                t0 = time.perf_counter()
                extractor.extract(f.rgb, f.depth, camera)
                times.append((time.perf_counter() - t0) * 1e3)
                i += 1

    mapping_steps(3)  # warm-up
    alone_map = mapping_steps(steps)
    alone_extract: list[float] = []
    stop = threading.Event()
    worker = threading.Thread(target=extraction, args=(stop, alone_extract))
    worker.start()
    time.sleep(3.0)
    stop.set()
    worker.join()
    together_extract: list[float] = []
    stop = threading.Event()
    worker = threading.Thread(target=extraction, args=(stop, together_extract))
    worker.start()
    together_map = mapping_steps(steps)
    stop.set()
    worker.join()
    return {
        "map_step_alone_ms": float(np.median(alone_map)),
        "extract_alone_ms": float(np.median(alone_extract)),
        "map_step_together_ms": float(np.median(together_map)),
        "extract_together_ms": float(np.median(together_extract)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(_workload(args.steps)))
        return
    from _common import write_results

    load_before = os.getloadavg()
    results = {}
    for policy in POLICIES:
        env = dict(os.environ, OMP_WAIT_POLICY=policy)
        child = subprocess.run(
            [sys.executable, __file__, "--child", "--steps", str(args.steps)],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        results[policy] = json.loads(child.stdout.strip().splitlines()[-1])
    keys = list(results["PASSIVE"])
    print(f"{'median ms':24} " + " ".join(f"{p:>9}" for p in POLICIES) + "  ACTIVE/PASSIVE")
    for key in keys:
        ratio = results["ACTIVE"][key] / results["PASSIVE"][key]
        print(f"{key:24} " + " ".join(f"{results[p][key]:9.1f}" for p in POLICIES) + f"  {ratio:6.2f}x")
    ratios = {key: results["ACTIVE"][key] / results["PASSIVE"][key] for key in keys}
    write_results(
        args.output,
        f"benchmarks/threads.py --steps {args.steps}",
        load_before,
        {"policies": results, "active_over_passive": ratios},
    )


if __name__ == "__main__":
    main()
