"""Nearest obstacle points within R: 1000 agents and 1000 polygons (issue 5: under 10 ms), or
meshes.

Times :meth:`PolygonObstacles.nearest` (STRtree range query with the agents,
vectorised ``shortest_line`` on the culled pairs) and, for comparison,
:meth:`PolygonObstacles.signed_distance` (every agent's nearest obstacle)::

    python benchmarks/nearest_points.py --agents 1000 --polygons 1000 --R 2

``--mesh`` times :meth:`MeshObstacles.nearest` instead, on the torus STL from
``tests/data`` and icospheres, with ``--offset`` metres added to every
coordinate (scale independence, issue 15) and ``--near`` of the agents placed
within 1e-8 .. 1e-3 (relative to the mesh size) of an edge, where the exact
near-surface recheck runs::

    python benchmarks/nearest_points.py --mesh --agents 200 --meshes 8 --R 0.5 --offset 1000
"""

import argparse
from pathlib import Path

import numpy as np
from _timing import median_ms

TORUS = Path(__file__).resolve().parents[1] / "tests/data/realmaps/meshes/trimesh/models/torus.STL"


def _mesh_case(rng, a):
    """Torus and icospheres on a line, agents around them, some next to edges."""
    from descswarm_geo.geometry.mesh import MeshObstacles, load_mesh, sphere

    meshes = []
    for k in range(a.meshes):
        centre = np.array([4.0 * k, 0.0, 0.0]) + a.offset
        meshes.append(
            load_mesh(TORUS, translate=centre)
            if k % 2 == 0
            else sphere(centre, 1.2, subdivisions=3)
        )
    obs = MeshObstacles(meshes)
    lo, hi = obs.bounds()[:, 0].min(axis=0), obs.bounds()[:, 1].max(axis=0)
    pts = rng.uniform(lo - a.R, hi + a.R, (a.agents, 3))
    n_near = round(a.near * a.agents)
    if n_near:
        m = meshes[0]
        e = m.edges_unique[rng.integers(0, len(m.edges_unique), n_near)]
        t = rng.uniform(0.0, 1.0, (n_near, 1))
        base = m.vertices[e[:, 0]] + t * (m.vertices[e[:, 1]] - m.vertices[e[:, 0]])
        u = rng.normal(size=(n_near, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        off = 10.0 ** rng.uniform(-8, -3, n_near) * m.extents.max()
        pts[:n_near] = base + u * off[:, None]
    return (
        obs,
        pts,
        f"{a.agents} agents x {a.meshes} meshes (offset {a.offset:g} m, {n_near} near edges)",
    )


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agents", type=int, default=1000)
    p.add_argument("--polygons", type=int, default=1000)
    p.add_argument("--width", type=float, default=204.8, help="square map side in metres")
    p.add_argument("--R", type=float, default=2.0, help="influence distance in metres")
    p.add_argument("--repeat", type=int, default=20)
    p.add_argument("--mesh", action="store_true", help="time MeshObstacles instead of polygons")
    p.add_argument(
        "--meshes", type=int, default=8, help="--mesh: number of meshes (torus, icosphere, ...)"
    )
    p.add_argument(
        "--offset", type=float, default=0.0, help="--mesh: metres added to every coordinate"
    )
    p.add_argument(
        "--near", type=float, default=0.1, help="--mesh: fraction of agents next to an edge"
    )
    a = p.parse_args(argv)
    rng = np.random.default_rng(1)
    if a.mesh:
        obs, pts, what = _mesh_case(rng, a)
    else:
        from descswarm_geo.bench import _polygons
        from descswarm_geo.geometry.planar import PolygonObstacles

        obs = PolygonObstacles(_polygons(rng, a.polygons, 0.0, a.width, (1.0, 3.0)))
        pts = rng.uniform(0.0, a.width, (a.agents, 2))
        what = f"{a.agents} agents x {a.polygons} polygons"
    pairs = len(obs.nearest(pts, within=a.R))
    med, best = median_ms(lambda: obs.nearest(pts, within=a.R), a.repeat)
    print(f"nearest: {what} within R={a.R:g}: {pairs} pairs, {med:.2f} ms median ({best:.2f} min)")
    med, best = median_ms(lambda: obs.signed_distance(pts), max(3, a.repeat // 4))
    print(f"signed_distance: {med:.2f} ms median ({best:.2f} min)")


if __name__ == "__main__":
    main()
