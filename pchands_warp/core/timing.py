"""Timing for benchmarks and reports: the fastest of repeated calls."""

from __future__ import annotations

import time


def best_of(fn, repeats: int, budget_s: float = 2.0) -> float:
    """Fastest of up to ``repeats`` timed calls after one warm-up (stops early past ``budget_s``)."""
    fn()
    times = []
    deadline = time.perf_counter() + budget_s
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
        if time.perf_counter() > deadline:
            break
    return min(times)
