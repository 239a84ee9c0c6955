"""The one timing rule of the benchmark scripts (imported by them as ``_timing``)."""

import time

import numpy as np


def median_ms(fun, repeat):
    """``(median, best)`` wall milliseconds of ``repeat`` calls of ``fun()``, after one warm-up."""
    fun()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fun()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times)), 1e3 * min(times)
