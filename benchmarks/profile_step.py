"""Where a step's time goes: cProfile of the mission runner on one benchmark scenario.

Runs ``--steps`` steps of :class:`~descswarm_geo.simulation.Simulation` (fast
path) after a warm-up and prints wall and CPU time per step and the functions
that take the most time (numba kernels appear as single entries; run with
``NUMBA_NUM_THREADS=1`` to see single-core costs)::

    python benchmarks/profile_step.py grid1024 --steps 200
    NUMBA_NUM_THREADS=1 python benchmarks/profile_step.py agents1000 --steps 10 --sort cumtime
"""

import argparse
import cProfile
import pstats
import time

import numpy as np


def main(argv=None):
    from descswarm_geo.bench import SCENARIOS, build, warm_up
    from descswarm_geo.simulation import Simulation

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", choices=SCENARIOS)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--quick", action="store_true")
    p.add_argument(
        "--realmap", default=None, metavar="PATH", help="ROS map of the realmap scenario"
    )
    p.add_argument("--sort", default="tottime", help="pstats sort key (tottime, cumtime)")
    p.add_argument("--top", type=int, default=25)
    a = p.parse_args(argv)
    warm_up()
    sim = Simulation(build(a.scenario, quick=a.quick, realmap=a.realmap), fast=True)
    for _ in range(5):
        sim.step()
    wall, cpu = [], []
    for _ in range(a.steps):
        t, c = time.perf_counter(), time.process_time()
        sim.step()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    wall, cpu = 1e3 * np.array(wall), 1e3 * np.array(cpu)
    print(f"{a.scenario}: wall ms/step mean {wall.mean():.2f} median {np.median(wall):.2f} "
          f"min {wall.min():.2f}; cpu ms/step mean {cpu.mean():.2f}")
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(a.steps):
        sim.step()
    prof.disable()
    pstats.Stats(prof).sort_stats(a.sort).print_stats(a.top)


if __name__ == "__main__":
    main()
