"""Timing helper shared by the benchmark modules."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

__all__ = ["best_cpu_time"]


def best_cpu_time(fn: Callable[[], object], repeat: int) -> float:
    """Best CPU time (process_time: robust to other jobs sharing the cores) of ``repeat`` calls."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best
