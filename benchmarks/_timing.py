"""The timing rules of the benchmark scripts (imported by them as ``_timing``; the workers of
``ab_step.py`` and ``coverage_control.py`` load it by path, in the interpreter they run in)."""

import time


def median_ms(fun, repeat):
    """``(median, best)`` wall milliseconds of ``repeat`` calls of ``fun()``, after one warm-up."""
    import numpy as np

    fun()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fun()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times)), 1e3 * min(times)



def block_ms(step, steps, blocks):
    """``(cpu, wall)``: lists of CPU (all threads) and wall milliseconds per call of ``step()``,
    one entry per block of ``steps`` calls, ``blocks`` blocks."""
    cpu, wall = [], []
    for _ in range(blocks):
        c, t = time.process_time(), time.perf_counter()
        for _ in range(steps):
            step()
        cpu.append(1e3 * (time.process_time() - c) / steps)
        wall.append(1e3 * (time.perf_counter() - t) / steps)
    return cpu, wall
