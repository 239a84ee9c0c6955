"""CPU time per mission step of one benchmark scenario, two package trees side by side.

The machine is shared, so wall time is noise: each tree runs in its own
process (``PYTHONPATH`` = the tree), alternately, ``--repeat`` times; each
process times ``--blocks`` blocks of ``--steps`` steps after a warm-up and
reports the CPU time (``time.process_time``, all threads) and wall time
per step of each block.  The scenario is built by *this* checkout's
``descswarm_geo/bench.py`` (loaded by path inside the other tree's package),
so both trees run the same mission even when the other tree's bench has no
such scenario; ``--own-bench`` has each tree build it with its own bench
(an older tree, e.g. a ``git worktree`` of the commit of a benchmark table).
Prints medians and the ratio base / this tree::

    python benchmarks/ab_step.py warehouse_fov --base /work/main \\
        --realmap ../shared/data/realmaps --steps 20 --repeat 3
    NUMBA_NUM_THREADS=1 python benchmarks/ab_step.py warehouse_fov --base /work/main \
        --realmap ../shared/data/realmaps --descriptors other
    python benchmarks/ab_step.py grid1024_moving --base-scenario grid1024   # one tree
    git worktree add /tmp/dec14 138cd10
    python benchmarks/ab_step.py grid1024 --base /tmp/dec14 --own-bench --steps 30 --blocks 4
"""

import argparse
import json
import os
import sys
from pathlib import Path

from _timing import tree_worker

HERE = Path(__file__).resolve().parents[1]

WORKER = r"""
import importlib.util, json, sys, time
import numpy as np
import descswarm_geo
if sys.argv[1] == "own":  # the tree's own scenarios (an older tree: its bench, its build)
    from descswarm_geo import bench
else:
    spec = importlib.util.spec_from_file_location("descswarm_geo._ab_bench", sys.argv[1])
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
from descswarm_geo.simulation import Simulation
name, steps, blocks = sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
realmap = None if sys.argv[5] == "None" else sys.argv[5]
if hasattr(bench, "warm_up"):
    bench.warm_up()
sc = bench.build(name, realmap=realmap) if realmap is not None else bench.build(name)
if sys.argv[6] != "mission":  # every agent Gaussian, or every agent the mission's non-Gaussian one
    from descswarm_geo.descriptors import Gaussian
    other = [d for d in sc.descriptors if not isinstance(d, Gaussian)] or [Gaussian(1.0, 1.0)]
    pick = [Gaussian(1.0, 1.0)] if sys.argv[6] == "gaussian" else other
    sc.descriptors = [pick[k % len(pick)] for k in range(len(sc.descriptors))]
sim = Simulation(sc, fast=True)
for _ in range(5):
    sim.step()
block_ms = __import__("runpy").run_path(sys.argv[-1])["block_ms"]  # _timing.py
cpu, wall = block_ms(sim.step, steps, blocks)
print(json.dumps({"tree": descswarm_geo.__file__, "cpu_ms": cpu, "wall_ms": wall}))
"""


def _run(tree, a, scenario):
    source = "own" if a.own_bench else str(HERE / "descswarm_geo" / "bench.py")
    timing = Path(__file__).resolve().parent / "_timing.py"
    return tree_worker(tree, WORKER, [source, scenario, a.steps, a.blocks, a.realmap,
                                      a.descriptors, timing])


def main(argv=None):
    import numpy as np

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", help="a descswarm bench scenario name")
    p.add_argument("--base", default=str(HERE),
                   help="the other package tree (e.g. /work/main; default: this one)")
    p.add_argument("--base-scenario", default=None, metavar="NAME",
                   help="run this scenario in the base tree instead (same tree, two scenarios: "
                   "e.g. grid1024_moving against grid1024)")
    p.add_argument("--realmap", default=None, help="ROS map folder of the map scenarios")
    p.add_argument("--steps", type=int, default=20, help="steps per timed block")
    p.add_argument("--blocks", type=int, default=3, help="timed blocks per process")
    p.add_argument("--repeat", type=int, default=3, help="processes per tree, alternating")
    p.add_argument("--descriptors", choices=("mission", "gaussian", "other"), default="mission",
                   help="the mission's descriptors, or every agent Gaussian (sigma 1 m), or every "
                   "agent one of the mission's non-Gaussian descriptors (per-kind costs)")
    p.add_argument("--own-bench", action="store_true",
                   help="each tree builds the scenario with its own bench.py (to time an older "
                   "tree whose package this checkout's bench.py cannot load into)")
    a = p.parse_args(argv)
    if a.realmap is not None:
        a.realmap = Path(a.realmap).resolve()
    res = {"base": [], "this": []}
    base_scenario = a.base_scenario or a.scenario
    for _ in range(a.repeat):
        for key, tree, name in (("base", Path(a.base).resolve(), base_scenario),
                                ("this", HERE, a.scenario)):
            r = _run(tree, a, name)
            res[key].append(r)
            print(f"{key}: cpu ms/step {np.round(r['cpu_ms'], 2).tolist()} "
                  f"wall {np.round(r['wall_ms'], 2).tolist()}", file=sys.stderr, flush=True)
    med = {k: float(np.median([x for r in v for x in r["cpu_ms"]])) for k, v in res.items()}
    wmed = {k: float(np.median([x for r in v for x in r["wall_ms"]])) for k, v in res.items()}
    print(json.dumps({"scenario": a.scenario, "base_scenario": base_scenario,
                      "descriptors": a.descriptors,
                      "median_cpu_ms": med, "median_wall_ms": wmed,
                      "cpu_ratio_base_over_this": med["base"] / med["this"],
                      "threads": os.environ.get("NUMBA_NUM_THREADS", "default")}))


if __name__ == "__main__":
    main()
