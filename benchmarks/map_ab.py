"""CPU and wall time per mission step of a map file, two package trees side by side.

Each tree loads the map with its own ``load_map`` and runs it on the fast path in its own
process (``PYTHONPATH`` = the tree), alternating, ``--repeat`` times: ``--warm`` steps (the
kernels compile or load there), then ``--steps`` timed steps. Prints each process's figures,
the medians and the ratios base / this (above 1: this tree is faster). Only map keys both
trees know can be used::

    git worktree add /tmp/issue16 42775a5        # the code of the day issue 16 was filed
    python benchmarks/map_ab.py benchmarks/house_fov.yaml --base /tmp/issue16
"""

import argparse
import json
import os
import statistics
from pathlib import Path

from _timing import alternate, tree_worker

HERE = Path(__file__).resolve().parents[1]

WORKER = r"""
import json, sys, time
import descswarm_geo
from descswarm_geo.mapfile import load_map
from descswarm_geo.simulation import Simulation
sc = load_map(sys.argv[1])
try:
    sim = Simulation(sc, fast=True)
except TypeError:  # a tree whose Simulation has no fast switch
    sim = Simulation(sc)
for _ in range(int(sys.argv[2])):
    sim.step()
n = int(sys.argv[3])
c, w = time.process_time(), time.perf_counter()
for _ in range(n):
    sim.step()
print(json.dumps({"tree": descswarm_geo.__file__, "cpu_ms": (time.process_time() - c) / n * 1e3,
                  "wall_ms": (time.perf_counter() - w) / n * 1e3,
                  "controller": type(sim.controller).__name__}))
"""


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("map", help="a map file both trees can load")
    p.add_argument("--base", required=True, help="the other package tree (a git worktree)")
    p.add_argument("--warm", type=int, default=5)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args(argv)
    trees = {"base": Path(a.base).resolve(), "this": HERE}

    def show(k, r):
        print(f"{k}: cpu {r['cpu_ms']:.2f} ms/step, wall {r['wall_ms']:.2f} "
              f"({r['controller']})", flush=True)

    args = [Path(a.map).resolve(), a.warm, a.steps]
    rows = alternate(trees, lambda tree: tree_worker(tree, WORKER, args), a.repeat, show)
    med = {k: {key: statistics.median(r[key] for r in v) for key in ("cpu_ms", "wall_ms")}
           for k, v in rows.items()}
    print(json.dumps({"median": med,
                      "cpu_ratio_base_over_this": med["base"]["cpu_ms"] / med["this"]["cpu_ms"],
                      "wall_ratio_base_over_this": med["base"]["wall_ms"] / med["this"]["wall_ms"],
                      "threads": os.environ.get("NUMBA_NUM_THREADS", "default")}))


if __name__ == "__main__":
    main()
