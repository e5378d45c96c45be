"""Per-stage wall-clock timing that ends up in ``metrics.json``."""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np


class StageTimer:
    """Collects durations (milliseconds) per named stage; thread-compatible for distinct names."""

    def __init__(self) -> None:
        self._samples_ms: dict[str, list[float]] = defaultdict(list)

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self._samples_ms[name].append((time.perf_counter() - start) * 1e3)

    def add(self, name: str, duration_ms: float) -> None:
        self._samples_ms[name].append(float(duration_ms))

    def last_ms(self, name: str) -> float:
        samples = self._samples_ms.get(name)
        return samples[-1] if samples else float("nan")

    def summary(self) -> dict[str, dict[str, float]]:
        """``{stage: {count, mean_ms, median_ms, p95_ms, total_ms}}``."""
        out = {}
        for name, samples in self._samples_ms.items():
            arr = np.asarray(samples)
            out[name] = {
                "count": int(arr.size),
                "mean_ms": float(arr.mean()),
                "median_ms": float(np.median(arr)),
                "p95_ms": float(np.percentile(arr, 95)),
                "total_ms": float(arr.sum()),
            }
        return out
