"""Benchmarks: each module defines run(args) and prints a table of medians and ratios."""
from __future__ import annotations

import time

import numpy as np


def median_seconds(fn, repeats: int) -> float:
    """Median wall time (s) of ``fn()`` over ``repeats`` calls, after one warm-up call (compilation, caches)."""
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))
