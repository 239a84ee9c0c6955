"""Nearest obstacle points for 1000 agents and 1000 polygons within R (issue 5: under 10 ms).

Times :meth:`PolygonObstacles.nearest` (STRtree range query with the agents,
vectorised ``shortest_line`` on the culled pairs) and, for comparison,
:meth:`PolygonObstacles.signed_distance` (every agent's nearest obstacle)::

    python benchmarks/nearest_points.py --agents 1000 --polygons 1000 --R 2
"""

import argparse
import time

import numpy as np


def _median_ms(fun, repeat):
    fun()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fun()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times)), 1e3 * min(times)


def main(argv=None):
    from descswarm_geo.bench import _polygons
    from descswarm_geo.geometry.planar import PolygonObstacles

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agents", type=int, default=1000)
    p.add_argument("--polygons", type=int, default=1000)
    p.add_argument("--width", type=float, default=204.8, help="square map side in metres")
    p.add_argument("--R", type=float, default=2.0, help="influence distance in metres")
    p.add_argument("--repeat", type=int, default=20)
    a = p.parse_args(argv)
    rng = np.random.default_rng(1)
    obs = PolygonObstacles(_polygons(rng, a.polygons, 0.0, a.width, (1.0, 3.0)))
    pts = rng.uniform(0.0, a.width, (a.agents, 2))
    pairs = len(obs.nearest(pts, within=a.R))
    med, best = _median_ms(lambda: obs.nearest(pts, within=a.R), a.repeat)
    print(f"nearest: {a.agents} agents x {a.polygons} polygons within R={a.R:g}: {pairs} pairs, "
          f"{med:.2f} ms median ({best:.2f} min)")
    med, best = _median_ms(lambda: obs.signed_distance(pts), max(3, a.repeat // 4))
    print(f"signed_distance: {med:.2f} ms median ({best:.2f} min)")


if __name__ == "__main__":
    main()
