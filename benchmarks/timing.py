"""Wall-clock helpers shared by the benchmark scripts (never used by the tests)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_us(fn: Callable[[], object], repeat: int) -> float:
    """Median time of one call of ``fn`` [us]: ``min(50, repeat)`` warm-up calls, then
    ``repeat // 20`` batches of 20 calls, the median of the per-call batch means."""
    for _ in range(min(50, repeat)):
        fn()
    samples = []
    batch = 20
    for _ in range(max(1, repeat // batch)):
        t0 = time.perf_counter()
        for _ in range(batch):
            fn()
        samples.append((time.perf_counter() - t0) / batch)
    return statistics.median(samples) * 1e6
