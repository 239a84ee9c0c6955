"""The BVH path of :class:`MeshObstacles` (``geometry/_bvh.py``) against its references.

The nearest points of the BVH are checked against the FCL path with its exact
recheck (``MeshObstacles._closest_fcl``, the implementation before issue 16)
and the crossing kernel against :meth:`Crossings.counts_naive` (NumPy), on
real meshes with random, near-edge, on-surface and inside points, and as
properties on small random meshes.
"""

from pathlib import Path

import numpy as np
import pytest
import strategies as st_geo
from hypothesis import given, settings

from descswarm_geo.geometry._bvh import LEAF, TriangleBVH
from descswarm_geo.geometry.mesh import MeshObstacles, load_mesh

MODELS = Path(__file__).resolve().parents[1] / "data" / "realmaps" / "meshes" / "trimesh" / "models"
#: agreement of nearest points and distances with the reference, local units (order-1 coordinates)
EXACT = 1e-12


def _probe_points(mesh, rng, n):
    """Local-frame test points: uniform in the widened box, next to edges (1e-10 .. 1e-3 of
    the size, both sides), on vertices and faces, and deep inside (the centroid's side)."""
    lo, hi = mesh.bounds
    size = float((hi - lo).max())
    v = mesh.vertices
    e = mesh.edges_unique[rng.integers(0, len(mesh.edges_unique), n)]
    t = rng.uniform(0.0, 1.0, (n, 1))
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    near_edges = v[e[:, 0]] + t * (v[e[:, 1]] - v[e[:, 0]])
    near_edges += u * (10.0 ** rng.uniform(-10, -3, n) * size)[:, None]
    f = rng.integers(0, len(mesh.faces), n)
    w = rng.dirichlet(np.ones(3), n)
    on_faces = np.einsum("nj,nji->ni", w, mesh.triangles[f])
    below = on_faces - mesh.face_normals[f] * (10.0 ** rng.uniform(-9, -2, n) * size)[:, None]
    return np.vstack([
        rng.uniform(lo - 0.1 * size, hi + 0.1 * size, (n, 3)),
        near_edges,
        v[rng.integers(0, len(v), n)],
        on_faces,
        below,
    ])


def _reference_obstacles(meshes, names):
    """MeshObstacles answering by the reference paths: FCL nearest points with the exact
    recheck, and crossing counts in NumPy (the implementation before issue 16)."""
    old = MeshObstacles(meshes, names)
    old._closest = old._closest_fcl
    for k in range(len(meshes)):
        cr = old._crossing(k)
        cr.counts = cr.counts_naive
    return old


def _check_nearest(obs, points, k=0, reference=None):
    """Proposition: the BVH's nearest point and distance equal the reference's (FCL with the
    exact recheck) to rounding, for every point."""
    q = obs._to_local(k, points)
    c, d = obs._closest(k, q)
    c_ref, d_ref = (reference or obs)._closest_fcl(k, q)
    assert np.abs(d - d_ref).max() <= EXACT
    assert np.abs(np.linalg.norm(q - c, axis=1) - d).max() <= EXACT
    # a nearest point is unique off the medial axis, which random points miss
    assert np.abs(c - c_ref).max() <= EXACT
    return q


def _check_counts(obs, q, k=0):
    """Proposition: the crossing kernel gives the NumPy reference's counts, bit for bit."""
    cr = obs._crossing(k)
    inb = np.flatnonzero(obs._in_box(k, q * obs._unit[k] + obs._origin[k]))
    for got, ref in zip(cr.counts(q[inb]), cr.counts_naive(q[inb])):
        assert np.array_equal(got, ref)


@pytest.mark.parametrize("name", ["torus.STL", "fixed_top.ply"])
def test_bvh_matches_fcl_reference_on_real_meshes(name):
    mesh = load_mesh(MODELS / name)
    obs = MeshObstacles([mesh], [name])
    points = _probe_points(mesh, np.random.default_rng(16), 100)
    old = _reference_obstacles([mesh], [name])
    q = _check_nearest(obs, points, reference=old)
    _check_counts(obs, q)
    # nearest() as a whole equals the implementation before the BVH: the same pairs, the
    # same signs (zero on the surface) and the same points and distances to rounding
    res, ref = obs.nearest(points, within=np.inf), old.nearest(points, within=np.inf)
    assert np.array_equal(res.agent, ref.agent) and np.array_equal(res.obstacle, ref.obstacle)
    assert np.array_equal(np.sign(res.distance), np.sign(ref.distance))
    assert np.abs(res.distance - ref.distance).max() <= EXACT * obs._unit[0]
    assert np.abs(res.point - ref.point).max() <= EXACT * obs._unit[0]
    assert np.array_equal(obs.contains(points), old.contains(points))
    assert np.array_equal(obs.signed_distance(points), res.distance)


def test_bvh_far_points_and_surface_mode():
    """Points far outside the box (100 sizes away) and an open surface (teapot)."""
    mesh = load_mesh(MODELS / "teapot.stl")
    obs = MeshObstacles([mesh], solid=False)
    rng = np.random.default_rng(3)
    lo, hi = mesh.bounds
    far = (lo + hi) / 2 + rng.normal(size=(40, 3)) * 100 * (hi - lo).max()
    _check_nearest(obs, np.vstack([far, _probe_points(mesh, rng, 30)]))


@pytest.mark.parametrize("F", [1, 2, 3, 5, 8, 17, 100])
def test_tree_holds_every_triangle_once_inside_nested_boxes(F):
    rng = np.random.default_rng(F)
    tri = rng.uniform(-1, 1, (F, 3, 3))
    tree = TriangleBVH(tri)
    assert sorted(tree.order.tolist()) == list(range(F))
    assert np.array_equal(tree.triangles, tri[tree.order])
    L = len(tree.start) - 1
    counts = np.diff(tree.start)
    assert counts.sum() == F and counts.max() <= LEAF
    for leaf in range(L):
        t = tree.triangles[tree.start[leaf] : tree.start[leaf + 1]]
        if len(t):
            assert np.all(t.min(axis=(0, 1)) >= tree.lo[L + leaf])
            assert np.all(t.max(axis=(0, 1)) <= tree.hi[L + leaf])
    for node in range(1, L):
        for child in (2 * node, 2 * node + 1):
            assert np.all(tree.lo[node] <= tree.lo[child])
            assert np.all(tree.hi[child] <= tree.hi[node])
    # and a scan of every triangle gives the same nearest points
    q = rng.uniform(-2, 2, (30, 3))
    _, d, face = tree.nearest(q)
    from descswarm_geo.geometry._triangles import closest_relative

    for j in range(len(q)):
        r = closest_relative(tri[:, 0] - q[j], tri[:, 1] - q[j], tri[:, 2] - q[j])
        dist = np.linalg.norm(r, axis=1)
        assert abs(d[j] - dist.min()) <= 1e-15
        assert abs(dist[face[j]] - d[j]) <= 1e-15


@settings(max_examples=25)
@given(meshes=st_geo.mesh_lists(1, 2), fractions=st_geo.box_fractions(1, 12),
       probes=st_geo.edge_probes(1, 8))
def test_bvh_equals_reference_on_random_meshes(meshes, fractions, probes):
    """Nearest points c_i^k of eq. (8)'s obstacle term and the crossing counts behind the
    sign: the BVH path equals the FCL reference and the NumPy counts on boxes, icospheres and
    non-convex prisms, for points in the box and next to edges."""
    obs = MeshObstacles(meshes)
    edge, t, direction, log_offset = probes
    for k, m in enumerate(obs.meshes):
        lo, hi = m.bounds
        size = float((hi - lo).max())
        e = m.edges_unique[(edge * len(m.edges_unique)).astype(int)]
        v = m.vertices
        near = v[e[:, 0]] + t[:, None] * (v[e[:, 1]] - v[e[:, 0]])
        near += direction * (10.0**log_offset * size)[:, None]
        points = np.vstack([lo + fractions * (hi - lo), near, v[e[:, 0]]])
        q = obs._to_local(k, points)
        c, d = obs._closest(k, q)
        d_ref = obs._closest_fcl(k, q)[1]
        assert np.abs(d - d_ref).max() <= EXACT
        # lattice points may sit on the medial axis (a box's centre): there any nearest point
        # at the same distance is right
        assert np.abs(np.linalg.norm(q - c, axis=1) - d).max() <= EXACT
        assert obs._closest(k, c)[1].max() <= EXACT
        _check_counts(obs, q, k)
