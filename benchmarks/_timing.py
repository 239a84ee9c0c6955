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


def tree_worker(tree, code, args):
    """The JSON object that ``python -c code *args`` prints last, run with the package tree
    ``tree`` first on the path.  The object must name the package file the worker imported
    (``"tree"``, ``descswarm_geo.__file__``): a tree without the package would otherwise time
    the installed one, silently."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    tree = Path(tree).resolve()
    out = subprocess.run([sys.executable, "-c", code, *map(str, args)],
                         env=dict(os.environ, PYTHONPATH=str(tree)), capture_output=True,
                         text=True, check=False, cwd=str(tree))
    if out.returncode:
        sys.exit(f"{tree}: the worker failed:\n{out.stderr[-2000:]}")
    res = json.loads(out.stdout.strip().splitlines()[-1])
    if not Path(res["tree"]).resolve().is_relative_to(tree):
        sys.exit(f"expected descswarm_geo from {tree}, the worker imported {res['tree']}")
    return res


def alternate(trees, run, repeat, show):
    """``{name: [run(tree), ...]}``: ``run`` on each of ``trees`` (``{name: tree}``) in turn,
    ``repeat`` rounds (the machine's load drifts: alternating spreads it over both);
    ``show(name, result)`` after each."""
    rows = {k: [] for k in trees}
    for _ in range(repeat):
        for k, tree in trees.items():
            r = run(tree)
            rows[k].append(r)
            show(k, r)
    return rows
