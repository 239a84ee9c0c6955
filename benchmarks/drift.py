"""Incremental drift of the fast controller against a from-scratch evaluation of the same windows.

Steps a benchmark scenario with ``resync`` disabled, and every ``--every``
steps compares the incremental terms and fields with a fresh
:class:`~descswarm_geo.fast.FastController` evaluated at the same state
(relative to each field's scale, at least 1)::

    python benchmarks/drift.py grid1024 --steps 500 --every 100
"""

import argparse

import numpy as np


def main(argv=None):
    from descswarm_geo.bench import SCENARIOS, build
    from descswarm_geo.simulation import Simulation

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", choices=SCENARIOS)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--every", type=int, default=100)
    p.add_argument("--quick", action="store_true")
    p.add_argument(
        "--realmap", default=None, metavar="PATH", help="ROS map of the realmap scenario"
    )
    a = p.parse_args(argv)
    sc = build(a.scenario, quick=a.quick, realmap=a.realmap)
    sim = Simulation(sc, fast=True)
    sim.controller.resync = 10**9  # no restart: pure incremental updates
    for k in range(1, a.steps + 1):
        t = sim.step()
        if k % a.every:
            continue
        fresh = sc.controller(sim.controller.obstacles, fast=True).evaluate(sim.state, t.dstar)
        worst = {}
        for name in ("u_task", "u_obs", "u_ca", "J_df", "e", "D", "d_obs"):
            x, y = np.asarray(getattr(t, name)), np.asarray(getattr(fresh, name))
            floor = 1.0 if x.ndim and x.size == sc.grid.size else 1e-300
            worst[name] = float(np.abs(x - y).max() / max(np.abs(y).max(), floor))
        print(f"step {k}: " + ", ".join(f"{n} {v:.1e}" for n, v in worst.items()))


if __name__ == "__main__":
    main()
