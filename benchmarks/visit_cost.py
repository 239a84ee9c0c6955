"""Cost of an agent-cell visit per descriptor kind: the window pass timed alone, per cell.

Builds one benchmark scenario twice, every agent Gaussian (sigma 1 m) and every agent the
mission's non-Gaussian descriptor (as ``ab_step.py --descriptors``), runs both on the fast
path and times the fused window pass (``FastController._window_pass``) of each step. The
cells visited are the cells of the agents' windows (the disc or ball of the support radius,
``Grid.ball``, the exact controller's window). Prints per kind: ms of window pass and of
the whole step, the window cells, and ns per agent-cell visit, and the ratios of the
second kind to the Gaussian one, per visit and per window cell of the whole step::

    NUMBA_NUM_THREADS=1 python benchmarks/visit_cost.py warehouse_fov \\
        --realmap ../shared/data/realmaps --steps 20 --blocks 3

Both kinds alternate, block by block, in one process (the machine is noisy); the figures
are medians over the blocks. CPU time (``time.process_time``), all threads.
"""

import argparse
import time

import numpy as np


def _sim(name, realmap, kind):
    from descswarm_geo.bench import build
    from descswarm_geo.descriptors import Gaussian
    from descswarm_geo.simulation import Simulation

    sc = build(name, realmap=realmap)
    other = [d for d in sc.descriptors if not isinstance(d, Gaussian)]
    if kind == "other" and not other:
        raise SystemExit(f"{name}: every agent is Gaussian; no other kind to compare")
    pick = [Gaussian(1.0, 1.0)] if kind == "gaussian" else other
    sc.descriptors = [pick[k % len(pick)] for k in range(len(sc.descriptors))]
    sim = Simulation(sc, fast=True)
    ctrl = sim.controller
    spent = [0.0]
    inner = ctrl._window_pass

    def timed(*args):
        c = time.process_time()
        try:
            return inner(*args)
        finally:
            spent[0] += time.process_time() - c

    ctrl._window_pass = timed
    return sim, spent


def _cells(sim):
    """Window cells of the current state (every agent's ball)."""
    ctrl = sim.controller
    g = ctrl.grid
    pos = sim.state[:, : g.dim]
    return sum(g.ball(pos[i], float(ctrl._radius[i])).size for i in range(pos.shape[0]))


def main(argv=None):
    from descswarm_geo.bench import SCENARIOS, warm_up

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", choices=SCENARIOS)
    p.add_argument("--realmap", default=None, help="ROS map folder of the map scenarios")
    p.add_argument("--steps", type=int, default=20, help="steps per timed block")
    p.add_argument("--blocks", type=int, default=3, help="timed blocks per kind")
    a = p.parse_args(argv)
    warm_up()
    kinds = ("gaussian", "other")
    runs = {k: _sim(a.scenario, a.realmap, k) for k in kinds}
    for sim, _ in runs.values():
        for _ in range(5):
            sim.step()
    rows = {k: [] for k in kinds}
    for _ in range(a.blocks):
        for k in kinds:
            sim, spent = runs[k]
            cells, spent[0] = 0, 0.0
            c = time.process_time()
            for _ in range(a.steps):
                sim.step()
                cells += _cells(sim)
            step = time.process_time() - c
            # the cell count is not part of a step: time it apart and take it off
            c = time.process_time()
            for _ in range(a.steps):
                _cells(sim)
            step -= time.process_time() - c
            rows[k].append((1e3 * spent[0] / a.steps, 1e3 * step / a.steps, cells / a.steps))
    med = {k: np.median(np.array(rows[k]), axis=0) for k in kinds}
    for k in kinds:
        wp, step, cells = med[k]
        print(f"{k:9s} window pass {wp:7.2f} ms  step {step:7.2f} ms  window cells "
              f"{cells:10.0f}  {1e6 * wp / cells:6.2f} ns per agent-cell visit")
    (gw, gs, gc), (ow, os_, oc) = med["gaussian"], med["other"]
    print(f"other / gaussian: per visit (window pass) {(ow / oc) / (gw / gc):.2f}x, "
          f"per window cell of the whole step {(os_ / oc) / (gs / gc):.2f}x")


if __name__ == "__main__":
    main()
