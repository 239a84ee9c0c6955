"""The window pass alone, and a step split into kernels and the rest, two trees side by side.

Each tree runs in its own processes (``PYTHONPATH`` = the tree), alternating, ``--repeat``
times: one package copy per process, because two copies of the package in one process do not
time alike (measured: the copy imported second ran its kernels 25-35 % slower, also when
both copies were the same code). Each process builds the scenario with the tree's own bench,
runs ``--warm`` steps on the fast path, then

* times ``--steps`` steps, splitting each into the time inside the numba kernels (every call
  through ``FastController._k``) and the rest (NumPy, shapely and Python glue), wall time;
* captures the arguments of the next step's ``window_pass`` call and times that call alone,
  ``--calls`` times in ``--rounds`` rounds (the call is repeated on the same arguments: the
  windows are moved again and again, the work per call is the same).

Prints per process and the medians; the kernel's figure is the steadier one (the minimum
over processes is printed too)::

    git worktree add /tmp/prev HEAD~1
    NUMBA_NUM_THREADS=1 python benchmarks/kernel_ab.py grid1024 --base /tmp/prev
    python benchmarks/kernel_ab.py warehouse_fov --base /tmp/prev --realmap ../shared/data/realmaps
"""

import argparse
import json
import os
import statistics
from pathlib import Path

from _timing import alternate, tree_worker

HERE = Path(__file__).resolve().parents[1]

WORKER = r"""
import copy, json, sys, time
import numpy as np
import descswarm_geo
from descswarm_geo import bench
from descswarm_geo.simulation import Simulation
name, realmap = sys.argv[1], sys.argv[2] or None
warm, steps, rounds, calls = map(int, sys.argv[3:7])
try:
    sc = bench.build(name, realmap=realmap)
except TypeError:  # an older tree's bench
    sc = bench.build(name)
try:
    sim = Simulation(sc, fast=True)
except TypeError:
    sim = Simulation(sc)
for _ in range(warm):
    sim.step()
ctl = sim.controller
kern = ctl._k
inside = [0.0]
got = []
class Timed:
    def __getattr__(self, a):
        f = getattr(kern, a)
        if not callable(f):
            return f
        def call(*x, **kw):
            if a == "window_pass" and capture:
                got.append((copy.deepcopy(x), copy.deepcopy(kw)))
            t = time.perf_counter()
            r = f(*x, **kw)
            inside[0] += time.perf_counter() - t
            return r
        return call
capture = False
ctl._k = Timed()
t = time.perf_counter()
for _ in range(steps):
    sim.step()
wall = (time.perf_counter() - t) / steps * 1e3
kernels = inside[0] / steps * 1e3
capture = True
sim.step()
ctl._k = kern
x, kw = got[-1]
per = []
for _ in range(rounds):
    t = time.process_time()
    for _ in range(calls):
        kern.window_pass(*x, **kw)
    per.append((time.process_time() - t) / calls * 1e3)
print(json.dumps({"tree": descswarm_geo.__file__, "step_ms": wall, "kernels_ms": kernels,
                  "rest_ms": wall - kernels, "window_pass_ms": float(np.median(per)),
                  "window_pass_min_ms": min(per)}))
"""


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario")
    p.add_argument("--base", required=True, help="the other package tree (a git worktree)")
    p.add_argument("--realmap", default=None)
    p.add_argument("--warm", type=int, default=300, help="steps before anything is timed")
    p.add_argument("--steps", type=int, default=100, help="steps split into kernels and rest")
    p.add_argument("--rounds", type=int, default=20)
    p.add_argument("--calls", type=int, default=20, help="window_pass calls per round")
    p.add_argument("--repeat", type=int, default=4)
    a = p.parse_args(argv)
    trees = {"base": Path(a.base).resolve(), "this": HERE}

    def show(k, r):
        print(f"{k}: step {r['step_ms']:.3f} ms (kernels {r['kernels_ms']:.3f}, rest "
              f"{r['rest_ms']:.3f}); window_pass alone median {r['window_pass_ms']:.3f}, "
              f"min {r['window_pass_min_ms']:.3f} ms", flush=True)

    args = [a.scenario, a.realmap or "", a.warm, a.steps, a.rounds, a.calls]
    rows = alternate(trees, lambda tree: tree_worker(tree, WORKER, args), a.repeat, show)
    summary = {k: {key: statistics.median(r[key] for r in v) for key in v[0] if key != "tree"}
               for k, v in rows.items()}
    for k in trees:
        summary[k]["window_pass_min_over_processes_ms"] = min(
            r["window_pass_min_ms"] for r in rows[k])
    summary["threads"] = os.environ.get("NUMBA_NUM_THREADS", "default")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
