"""3-D nearest points: MeshObstacles.nearest for 1000 points on one mesh, beside libigl (issue 16).

Times :meth:`MeshObstacles.nearest` (and :meth:`MeshObstacles.signed_distance`)
for ``--points`` query points around one real mesh, median of ``--repeat``
calls after one warm-up call (which builds the per-mesh structures), and, when
``igl`` is importable (``pip install descswarm_geo[bench]``), libigl's prebuilt
AABB tree (``igl.AABB``, built once outside the timing; only
``squared_distance`` is timed: unsigned distances and closest points) on the
same points, with the ratio::

    python benchmarks/mesh_nearest.py                      # fixed_top.ply and torus.STL
    python benchmarks/mesh_nearest.py --mesh path/to.stl --points 1000 --R 0.5

The default meshes bracket the issue's ~5750 faces: trimesh's ``fixed_top.ply``
(4772 faces, genus 7) and ``torus.STL`` (8700 faces), from ``tests/data/realmaps``
(provenance in ``SOURCES.md`` there).  Points are uniform in the mesh's box
widened by ``--pad`` of its largest side on every side (some inside, most
near), and ``--near`` of them within 1e-9 .. 1e-3 (relative to the size) of an
edge, where the exact near-surface handling runs.  The largest difference of
the distances from libigl's is printed as a check.
"""

import argparse
import time
from pathlib import Path

import numpy as np
from _timing import median_ms

MODELS = Path(__file__).resolve().parents[1] / "tests/data/realmaps/meshes/trimesh/models"
DEFAULT = [MODELS / "fixed_top.ply", MODELS / "torus.STL"]


def _points(rng, mesh, n, pad, near):
    lo, hi = mesh.bounds
    size = float((hi - lo).max())
    pts = rng.uniform(lo - pad * size, hi + pad * size, (n, 3))
    n_near = round(near * n)
    if n_near:
        e = mesh.edges_unique[rng.integers(0, len(mesh.edges_unique), n_near)]
        t = rng.uniform(0.0, 1.0, (n_near, 1))
        v = mesh.vertices
        base = v[e[:, 0]] + t * (v[e[:, 1]] - v[e[:, 0]])
        u = rng.normal(size=(n_near, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        pts[:n_near] = base + u * (10.0 ** rng.uniform(-9, -3, n_near) * size)[:, None]
    return pts


def bench_one(path, a, rng):
    from descswarm_geo.geometry.mesh import MeshObstacles, load_mesh

    mesh = load_mesh(path)
    obs = MeshObstacles([mesh])
    pts = _points(rng, mesh, a.points, a.pad, a.near)
    t = time.perf_counter()
    res = obs.nearest(pts, within=a.R)
    first = 1e3 * (time.perf_counter() - t)
    ms_near = median_ms(lambda: obs.nearest(pts, within=a.R), a.repeat)[0]
    ms_sd = median_ms(lambda: obs.signed_distance(pts), a.repeat)[0]
    inside = int(np.count_nonzero(res.distance < 0))
    print(f"{path.name}: {len(mesh.faces)} faces, {a.points} points ({inside} inside), "
          f"R={a.R:g}: {len(res)} pairs")
    print(f"  MeshObstacles.nearest          {ms_near:8.2f} ms  (first call {first:.1f} ms)")
    print(f"  MeshObstacles.signed_distance  {ms_sd:8.2f} ms")
    try:
        import igl
    except ImportError:
        print("  igl not importable (pip install descswarm_geo[bench]): no side-by-side figure")
        return {"mesh": path.name, "nearest_ms": ms_near, "signed_distance_ms": ms_sd}
    V = np.ascontiguousarray(mesh.vertices, dtype=float)
    F = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    tree = igl.AABB()
    tree.init(V, F)
    ms_igl = median_ms(lambda: tree.squared_distance(V, F, pts), a.repeat)[0]
    d2 = tree.squared_distance(V, F, pts)[0]
    ours = np.full(a.points, np.inf)
    ours[res.agent] = np.abs(res.distance)
    ok = np.isfinite(ours)
    gap = float(np.max(np.abs(ours[ok] - np.sqrt(d2[ok])))) if ok.any() else 0.0
    print(f"  igl.AABB.squared_distance      {ms_igl:8.2f} ms  (prebuilt tree)")
    print(f"  ratio nearest / igl {ms_near / ms_igl:.2f}x, signed_distance / igl "
          f"{ms_sd / ms_igl:.2f}x; max |distance - igl| = {gap:.1e} m")
    return {"mesh": path.name, "nearest_ms": ms_near, "signed_distance_ms": ms_sd,
            "igl_ms": ms_igl}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mesh", type=Path, action="append", help="mesh file (repeatable)")
    p.add_argument("--points", type=int, default=1000)
    p.add_argument("--R", type=float, default=np.inf, help="within= of nearest (default inf)")
    p.add_argument("--pad", type=float, default=0.1, help="box widening, fraction of size")
    p.add_argument("--near", type=float, default=0.1, help="fraction of points next to an edge")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args(argv)
    rng = np.random.default_rng(a.seed)
    return [bench_one(path, a, rng) for path in (a.mesh or DEFAULT)]


if __name__ == "__main__":
    main()
