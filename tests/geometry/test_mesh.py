"""Tests of the 3-D mesh backend, :mod:`descswarm_geo.geometry.mesh`.

Oracles written here, independent of the module: an exact closest point on a
triangle (Ericson, *Real-Time Collision Detection*, sec. 5.1.5) scanned over
every triangle, and the generalized winding number for inside/outside.  For
axis-aligned boxes the closed region is also checked analytically.
"""

import os
import subprocess
import sys
from pathlib import Path

import fcl
import numpy as np
import pytest
import scipy.sparse
import strategies as st_geo
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from descswarm_geo.errors import ConfigError, GeometryError
from descswarm_geo.geometry.base import NearestPoints
from descswarm_geo.geometry.mesh import MeshObstacles, _mesh_point, box, load_mesh, sphere
from descswarm_geo.grid import Grid

MODELS = Path(__file__).resolve().parents[1] / "data" / "realmaps" / "meshes" / "trimesh" / "models"
TOL = 1e-9  # agreement with the brute-force oracle, metres


# ------------------------------------------------------------------ oracles
def _dot(u, v):
    return np.einsum("...i,...i->...", u, v)


def closest_point_on_triangle(p, a, b, c):
    """Ericson's closest point on triangle abc to p; all arrays ``(n, 3)``."""
    ab, ac = b - a, c - a
    ap, bp, cp = p - a, p - b, p - c
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    out = np.empty_like(p)
    done = np.zeros(len(p), dtype=bool)

    def put(mask, value):
        nonlocal done
        m = mask & ~done
        out[m] = value[m] if np.ndim(value) == 2 else value
        done |= m

    with np.errstate(divide="ignore", invalid="ignore"):
        put((d1 <= 0) & (d2 <= 0), a)  # vertex region A
        put((d3 >= 0) & (d4 <= d3), b)  # vertex region B
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + (d1 / (d1 - d3))[:, None] * ab)  # edge AB
        put((d6 >= 0) & (d5 <= d6), c)  # vertex region C
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + (d2 / (d2 - d6))[:, None] * ac)  # edge AC
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + w[:, None] * (c - b))  # edge BC
        denom = 1.0 / (va + vb + vc)
        put(
            np.ones(len(p), dtype=bool), a + (vb * denom)[:, None] * ab + (vc * denom)[:, None] * ac
        )
    return out


def brute_closest(mesh, points):
    """Closest surface points ``(n, 3)`` and unsigned distances ``(n,)`` by a full scan."""
    tri = np.asarray(mesh.triangles)
    F = len(tri)
    best_c = np.empty((len(points), 3))
    best_d = np.empty(len(points))
    step = max(1, 200_000 // F)
    for s in range(0, len(points), step):
        p = points[s : s + step]
        n = len(p)
        P = np.repeat(p, F, axis=0)
        T = np.tile(tri, (n, 1, 1))
        c = closest_point_on_triangle(P, T[:, 0], T[:, 1], T[:, 2]).reshape(n, F, 3)
        d = np.linalg.norm(c - p[:, None], axis=2)
        j = d.argmin(axis=1)
        best_c[s : s + n] = c[np.arange(n), j]
        best_d[s : s + n] = d[np.arange(n), j]
    return best_c, best_d


def winding_number(mesh, points):
    """Generalized winding number: solid angles (Van Oosterom-Strackee) / 4 pi."""
    tri = np.asarray(mesh.triangles)
    out = np.empty(len(points))
    step = max(1, 200_000 // len(tri))
    for s in range(0, len(points), step):
        p = points[s : s + step, None, :]
        a, b, c = tri[None, :, 0] - p, tri[None, :, 1] - p, tri[None, :, 2] - p
        la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
        num = _dot(a, np.cross(b, c))
        den = la * lb * lc + _dot(a, b) * lc + _dot(b, c) * la + _dot(c, a) * lb
        out[s : s + step] = 2.0 * np.arctan2(num, den).sum(axis=1) / (4.0 * np.pi)
    return out


def reference_signed(mesh, points):
    """Oracle signed distance (> 0 outside, 0 on, < 0 inside) and closest points."""
    c, d = brute_closest(mesh, points)
    inside = np.abs(winding_number(mesh, points)) > 0.5
    sd = np.where(inside, -d, d)
    sd[d <= 1e-12 * max(1.0, np.abs(mesh.bounds).max())] = 0.0
    return c, sd


def reference_inside(mesh, points):
    """Oracle closed-region membership: on the surface (within 1e-9 m) or winding number."""
    inside = np.zeros(len(points), dtype=bool)
    lo, hi = mesh.bounds
    cand = np.flatnonzero(np.all((points >= lo - 1e-9) & (points <= hi + 1e-9), axis=1))
    if len(cand):
        _, d = brute_closest(mesh, points[cand])
        w = winding_number(mesh, points[cand])
        inside[cand] = (d <= 1e-9) | (np.abs(w) > 0.5)
    return inside


def in_bbox_points(mesh, fractions):
    lo, hi = mesh.bounds
    return lo + fractions * (hi - lo)


def check_against_oracle(obs, meshes, points, R):
    """Proposition: nearest() equals the brute-force oracle pair by pair."""
    res = obs.nearest(points, within=R)
    order = np.lexsort((res.obstacle, res.agent))
    assert np.array_equal(order, np.arange(len(res))), "pairs not sorted by (agent, obstacle)"
    got = {(int(i), int(k)): j for j, (i, k) in enumerate(zip(res.agent, res.obstacle))}
    for k, mesh in enumerate(meshes):
        _, sd_ref = reference_signed(mesh, points)
        for i in range(len(points)):
            if abs(sd_ref[i] - R) <= TOL:
                continue  # at the edge of the range: either answer is right
            if sd_ref[i] >= R:
                assert (i, k) not in got, f"pair {(i, k)} at {sd_ref[i]} >= R={R} returned"
                continue
            assert (i, k) in got, f"pair {(i, k)} at {sd_ref[i]} < R={R} missing"
            j = got[(i, k)]
            assert abs(res.distance[j] - sd_ref[i]) <= TOL, (i, k, res.distance[j], sd_ref[i])
            if sd_ref[i] == 0.0:
                assert res.distance[j] == 0.0
            c = res.point[j]
            # c is *a* nearest point: on the surface, at the nearest distance
            assert abs(np.linalg.norm(points[i] - c) - abs(sd_ref[i])) <= TOL
            assert brute_closest(mesh, c[None])[1][0] <= TOL
            if abs(sd_ref[i]) > TOL:
                assert np.sign(res.distance[j]) == np.sign(sd_ref[i])
    return res


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def torus():
    return load_mesh(MODELS / "torus.STL")


@pytest.fixture(scope="module")
def box_obj():
    return load_mesh(MODELS / "box.obj")


@pytest.fixture(scope="module")
def torus_obs(torus):
    return MeshObstacles([torus], ["torus"])


def unit_box():
    return box([0, 0, 0], [1, 1, 1])


# ------------------------------------------------- nearest: property tests
@given(
    meshes=st_geo.mesh_lists(1, 3),
    fractions=st_geo.box_fractions(1, 12),
    R=st.sampled_from([0.25, 1.0, 3.0]),
)
def test_nearest_matches_bruteforce_on_random_meshes(meshes, fractions, R):
    """c_i^k and the signed distance (> 0 out, 0 on, < 0 in) equal a brute-force scan."""
    obs = MeshObstacles(meshes)
    points = np.vstack([in_bbox_points(m, fractions) for m in meshes])
    check_against_oracle(obs, meshes, points, R)


@settings(max_examples=8)
@given(fractions=st_geo.box_fractions(5, 20))
def test_nearest_matches_bruteforce_on_torus_stl(torus, torus_obs, fractions):
    """Real binary STL (genus 1): nearest points and signs against the oracle."""
    points = in_bbox_points(torus, fractions)
    check_against_oracle(torus_obs, [torus], points, 0.4)


def test_nearest_on_box_obj_after_merging(box_obj):
    """box.obj becomes watertight once merged by position; exact distances on it."""
    obs = MeshObstacles([box_obj], ["box.obj"])
    rng = np.random.default_rng(7)
    points = np.vstack(
        [rng.uniform(-2.0, 2.0, (40, 3)), [[0, 0, 0], [0.5, 0.25, -0.1], [1.5, 1.5, 1.5]]]
    )
    res = check_against_oracle(obs, [box_obj], points, 1.0)
    # exact values: the centre is 1 m inside, (1.5, 1.5, 1.5) is sqrt(3)/2 m from the corner
    j = {int(i): n for n, i in enumerate(res.agent)}
    assert res.distance[j[40]] == -1.0
    assert res.distance[j[41]] == -0.5
    assert abs(res.distance[j[42]] - np.sqrt(0.75)) < 1e-15


def test_points_on_the_surface_have_distance_zero(torus, torus_obs):
    """Vertices and face centroids: distance exactly 0, nearest point = the point, contained."""
    for obs, mesh in [(torus_obs, torus), (MeshObstacles([unit_box()]), unit_box())]:
        pts = np.vstack([mesh.vertices[::7], mesh.triangles_center[::5]])
        res = obs.nearest(pts, within=0.1)
        assert np.array_equal(res.agent, np.arange(len(pts)))
        assert np.all(res.distance == 0.0)
        assert not np.any(np.signbit(res.distance)), "-0.0 returned"
        assert np.abs(res.point - pts).max() <= TOL
        assert np.all(obs.signed_distance(pts) == 0.0)
        assert obs.contains(pts).all()


def test_inside_points_are_always_returned():
    """Points deep inside (|d| > R) are still pairs, with negative distance."""
    obs = MeshObstacles([box([-5, -5, -5], [5, 5, 5])])
    res = obs.nearest(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 4.5]]), within=0.1)
    assert res.agent.tolist() == [0, 1]
    assert res.distance.tolist() == [-5.0, -0.5]
    assert res.point[1].tolist() == [0.0, 0.0, 5.0]


def test_pairs_exactly_at_R_are_excluded():
    """Only signed distance < R is in range; d == R is out, the next float below is in."""
    obs = MeshObstacles([unit_box()])
    p = np.array([[0.5, 0.5, 1.5]])
    assert obs.signed_distance(p).tolist() == [0.5]
    assert len(obs.nearest(p, within=0.5)) == 0
    assert len(obs.nearest(p, within=np.nextafter(0.5, 1.0))) == 1
    # through a corner as well
    q = np.array([[2.0, 2.0, 2.0]])
    d = float(obs.signed_distance(q)[0])
    assert len(obs.nearest(q, within=d)) == 0
    assert len(obs.nearest(q, within=np.nextafter(d, 9.0))) == 1


def test_empty_inputs_give_shaped_empty_results():
    obs = MeshObstacles([unit_box()])
    for res in [obs.nearest(np.zeros((0, 3)), within=1.0), obs.nearest([], within=1.0),
                obs.nearest(np.array([[9.0, 9.0, 9.0]]), within=1.0)]:
        assert isinstance(res, NearestPoints) and len(res) == 0
        assert res.agent.shape == (0,) and res.agent.dtype == np.intp
        assert res.obstacle.shape == (0,) and res.obstacle.dtype == np.intp
        assert res.point.shape == (0, 3) and res.distance.shape == (0,)
    assert obs.signed_distance(np.zeros((0, 3))).shape == (0,)
    assert obs.contains(np.zeros((0, 3))).shape == (0,)

    none = MeshObstacles([])
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])
    assert len(none) == 0 and none.names == ()
    assert len(none.nearest(pts, within=1.0)) == 0
    assert none.signed_distance(pts).tolist() == [np.inf, np.inf]
    assert none.contains(pts).tolist() == [False, False]
    assert none.bounds().shape == (0, 2, 3)
    assert none.measures().shape == (0,)
    M = none.masks(Grid([0, 0, 0], [1, 1, 1], 0.5))
    assert M.shape == (0, 8)


def test_within_infinity_returns_every_pair():
    obs = MeshObstacles([unit_box(), box([5, 5, 5], [6, 6, 6])])
    res = obs.nearest(np.array([[0.0, 0.0, 3.0], [9.0, 9.0, 9.0]]), within=np.inf)
    assert res.agent.tolist() == [0, 0, 1, 1] and res.obstacle.tolist() == [0, 1, 0, 1]


# --------------------------------------------- signed distance / contains
@given(meshes=st_geo.mesh_lists(1, 3), fractions=st_geo.box_fractions(1, 10))
def test_signed_distance_is_min_over_obstacles(meshes, fractions):
    obs = MeshObstacles(meshes)
    points = np.vstack([in_bbox_points(m, fractions) for m in meshes])
    ref = np.min([reference_signed(m, points)[1] for m in meshes], axis=0)
    assert np.abs(obs.signed_distance(points) - ref).max() <= TOL


@given(meshes=st_geo.mesh_lists(1, 3), fractions=st_geo.box_fractions(1, 15))
def test_contains_is_the_closed_region(meshes, fractions):
    obs = MeshObstacles(meshes)
    points = np.vstack([in_bbox_points(m, fractions) for m in meshes])
    ref = np.any([reference_inside(m, points) for m in meshes], axis=0)
    assert np.array_equal(obs.contains(points), ref)


def test_contains_agrees_with_trimesh_ray_test_on_generic_points(torus, torus_obs):
    """An independent, ray-parity based check (trimesh) at points off the surface."""
    rng = np.random.default_rng(3)
    pts = rng.uniform(torus.bounds[0] - 0.1, torus.bounds[1] + 0.1, (2000, 3))
    assert np.array_equal(torus_obs.contains(pts), torus.contains(pts))


def test_contains_on_rays_through_edges_and_vertices():
    """Upward rays through face diagonals, edges and vertices (ambiguous crossings)."""
    b = unit_box()
    obs = MeshObstacles([b])
    xy = np.vstack([b.vertices[:, :2], b.triangles_center[:, :2],
                    [[0.5, 0.5], [0.0, 0.5], [1.0, 1.0], [0.25, 0.25], [0.75, 0.25]]])
    pts = np.vstack(
        [np.column_stack([xy, np.full(len(xy), z)]) for z in (-1.0, 0.0, 0.3, 1.0, 2.0)]
    )
    assert np.array_equal(obs.contains(pts), reference_inside(b, pts))


def test_self_overlapping_mesh_is_the_union():
    """Overlapping closed parts in one mesh: inside is winding number != 0 (not parity)."""
    a, b = box([0, 0, 0], [2, 2, 2]), box([1, 1, 1], [3, 3, 3])
    both = trimesh.util.concatenate([a, b])
    obs = MeshObstacles([both])
    # generic offsets: no column runs along a face diagonal (x = y or x + y = const)
    grid = Grid([-0.27, -0.11, -0.3], [3.33, 3.49, 3.3], 0.4)
    C = grid.centres()
    ref = np.all((C >= 0) & (C <= 2), axis=1) | np.all((C >= 1) & (C <= 3), axis=1)
    assert np.array_equal(obs.masks(grid).toarray()[0].astype(bool), ref)
    assert np.array_equal(obs.contains(C), ref)


def test_inverted_mesh_is_turned_outward():
    m = unit_box()
    m.invert()
    assert m.volume < 0
    obs = MeshObstacles([m])
    assert obs.measures().tolist() == [1.0]
    assert obs.signed_distance(np.array([[0.5, 0.5, 0.5], [0.5, 0.5, 2.0]])).tolist() == [-0.5, 1.0]
    assert m.volume < 0, "the input mesh was modified"


# ------------------------------------------------------------------ masks
def check_masks(obs, meshes, grid):
    M = obs.masks(grid)
    assert isinstance(M, scipy.sparse.csr_array)
    assert M.shape == (len(meshes), grid.size) and M.dtype == np.float64
    assert np.all(M.data == 1.0)
    C = grid.centres()
    dense = M.toarray().astype(bool)
    for k, mesh in enumerate(meshes):
        ref = reference_inside(mesh, C)
        bad = np.flatnonzero(dense[k] != ref)
        assert len(bad) == 0, f"obstacle {k}: {len(bad)} cells differ, e.g. {C[bad[:3]].tolist()}"
    assert np.array_equal(dense.any(axis=0), obs.contains(C))
    return dense


def test_masks_torus_stl(torus, torus_obs):
    """Every cell centre of two small grids against the winding-number oracle.

    The second grid puts cell centres on the planes x = 0, y = 0 and z = 0,
    through torus vertices and edges (grazing rays).
    """
    check_masks(torus_obs, [torus], Grid([-1.7, -1.65, -0.6], [1.7, 1.75, 0.6], 0.2))
    dense = check_masks(torus_obs, [torus], Grid([-1.75, -1.75, -0.625], [1.75, 1.75, 0.625], 0.25))
    assert dense.sum() > 0


def test_masks_box_obj_closed_faces(box_obj):
    """Cell centres exactly on faces, edges and corners of box.obj are inside."""
    obs = MeshObstacles([box_obj])
    g = Grid([-1.25, -1.25, -1.25], [1.25, 1.25, 1.25], 0.5)  # centres -1, -0.5, .., 1
    dense = check_masks(obs, [box_obj], g)
    assert dense.sum() == 125


def test_masks_overlapping_spheres_share_cells():
    a, b = sphere([0, 0, 0], 1.0, subdivisions=2), sphere([1.2, 0.3, 0.1], 0.8, subdivisions=2)
    obs = MeshObstacles([a, b], ["a", "b"])
    dense = check_masks(obs, [a, b], Grid([-1.2, -1.2, -1.2], [2.2, 1.2, 1.2], 0.2))
    assert (dense[0] & dense[1]).any()


@given(meshes=st.lists(st_geo.mesh_boxes(), min_size=1, max_size=3),
       res=st.sampled_from([0.25, 0.5, 1.0]), lo=st.tuples(*[st.integers(-80, -40)] * 3))
def test_masks_of_boxes_match_the_closed_box_exactly(meshes, res, lo):
    """Boxes on a 1/8 m lattice and grids whose centres hit faces, edges and corners."""
    lo = np.array(lo) / 8.0
    grid = Grid(lo, lo + 16.0, res)
    M = MeshObstacles(meshes).masks(grid).toarray().astype(bool)
    C = grid.centres()
    for k, m in enumerate(meshes):
        b_lo, b_hi = m.bounds
        ref = np.all((C >= b_lo) & (C <= b_hi), axis=1)
        assert np.array_equal(M[k], ref)


@settings(max_examples=15)
@given(meshes=st_geo.mesh_lists(1, 2), res=st.sampled_from([0.25, 0.375]))
def test_masks_match_oracle_on_random_meshes(meshes, res):
    grid = Grid([-8, -8, -8], [8, 8, 8], res)
    lo = np.min([m.bounds[0] for m in meshes], axis=0)
    hi = np.max([m.bounds[1] for m in meshes], axis=0)
    start, stop = grid.index_range(lo - 0.5, hi + 0.5)
    sub = Grid(grid.lo + np.array(start) * grid.step, grid.lo + np.array(stop) * grid.step, res)
    check_masks(MeshObstacles(meshes), meshes, sub)


def test_masks_need_a_3d_grid():
    with pytest.raises(GeometryError, match="3-D grid"):
        MeshObstacles([unit_box()]).masks(Grid([0, 0], [1, 1], 0.5))


# ----------------------------------------------------------- measures etc
def test_measures_and_bounds(torus):
    b = box([0, 0, 0], [2, 3, 0.5])
    s = sphere([1, 1, 1], 0.5, subdivisions=2)
    obs = MeshObstacles([b, s, torus], ["b", "s", "torus"])
    vol = obs.measures()
    assert vol.shape == (3,)
    assert vol[0] == 3.0
    assert abs(vol[1] - s.volume) < 1e-12 and vol[1] < 4 / 3 * np.pi * 0.125
    assert abs(vol[2] - torus.volume) < 1e-9
    B = obs.bounds()
    assert B.shape == (3, 2, 3)
    assert B[0].tolist() == [[0, 0, 0], [2, 3, 0.5]]
    assert np.allclose(B[2], torus.bounds)


# ------------------------------------------------------------ watertight
@pytest.mark.parametrize("name", ["teapot.stl", "soup.stl"])
def test_open_meshes_are_rejected_with_repair_advice(name):
    mesh = load_mesh(MODELS / name)
    assert not mesh.is_watertight
    with pytest.raises(GeometryError) as err:
        MeshObstacles([unit_box(), mesh], ["crate", name])
    msg = str(err.value)
    assert repr(name) in msg and "index 1" in msg and "not watertight" in msg
    assert "trimesh.repair.fill_holes" in msg and "fix_winding" in msg and "convex_hull" in msg
    # what is wrong, and how to accept it as a surface, in the API and in a map file
    assert "open boundary" in msg and "boundary edges" in msg
    assert "solid=False" in msg and "`solid: false`" in msg and "require_watertight" not in msg


@pytest.mark.parametrize("name", ["teapot.stl", "soup.stl"])
def test_open_meshes_as_surfaces_give_unsigned_distances(name):
    mesh = load_mesh(MODELS / name)
    obs = MeshObstacles([mesh], [name], solid=False)
    assert not obs.solid
    rng = np.random.default_rng(11)
    lo, hi = mesh.bounds
    pts = lo + rng.uniform(-0.2, 1.2, (25, 3)) * (hi - lo)
    _, d_ref = brute_closest(mesh, pts)
    res = obs.nearest(pts, within=np.inf)
    assert res.agent.tolist() == list(range(len(pts)))
    assert np.abs(res.distance - d_ref).max() <= TOL * max(1, np.abs(hi).max())
    assert np.all(res.distance >= 0)
    assert np.abs(obs.signed_distance(pts) - d_ref).max() <= 1e-8
    # a surface has no inside: nothing contained, no mask cells, no volume
    assert not obs.contains(pts).any()
    M = obs.masks(Grid(lo, hi, (hi - lo).max() / 4))
    assert M.shape == (1, Grid(lo, hi, (hi - lo).max() / 4).size) and M.nnz == 0
    assert obs.measures().tolist() == [0.0]


def test_surface_mode_is_unsigned_even_for_closed_meshes():
    obs = MeshObstacles([unit_box()], solid=False)
    assert obs.signed_distance(np.array([[0.5, 0.5, 0.5]])).tolist() == [0.5]


def test_inconsistent_winding_is_rejected():
    m = unit_box()
    faces = m.faces.copy()
    faces[0] = faces[0][::-1]
    bad = trimesh.Trimesh(m.vertices, faces, process=False)
    with pytest.raises(GeometryError, match="consistently wound.*fix_winding"):
        MeshObstacles([bad], ["flipped"])


# ------------------------------------------------------------ FCL traps
def _fcl_mesh(mesh, transform=None):
    geom = fcl.BVHModel()
    geom.beginModel(len(mesh.vertices), len(mesh.faces))
    geom.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces))
    geom.endModel()
    return geom, fcl.CollisionObject(geom, transform or fcl.Transform())


def _point_query(p, radius=0.0):
    return fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform(np.asarray(p, float)))


REQUEST = fcl.DistanceRequest(enable_nearest_points=True)


def _via_fcl(obs, points, k=0):
    """Unsigned nearest points and distances (metres) of mesh k by the FCL reference path
    (``MeshObstacles._closest_fcl``; ``nearest`` uses the BVH of ``geometry/_bvh.py``)."""
    c, d = obs._closest_fcl(k, obs._to_local(k, points))
    return c * obs._unit[k] + obs._origin[k], d * obs._unit[k]


def test_fcl_trap_reused_distance_result_is_stale(monkeypatch):
    """A reused DistanceResult keeps the first (smaller) minimum; mesh.py's FCL reference path
    uses fresh ones."""
    _, obj = _fcl_mesh(unit_box())
    result = fcl.DistanceResult()
    fcl.distance(_point_query([0.5, 0.5, 1.1]), obj, REQUEST, result)
    fcl.distance(_point_query([0.5, 0.5, 4.0]), obj, REQUEST, result)
    if not np.isclose(result.min_distance, 0.1):
        pytest.skip("this python-fcl no longer keeps a stale minimum")
    # the same near-then-far sequence through the reference path, answered by FCL alone
    # (a stale result would only be rescued by the exact fallback)
    calls = []
    exact = MeshObstacles._exact_closest
    monkeypatch.setattr(MeshObstacles, "_exact_closest", lambda *a: calls.append(a) or exact(*a))
    obs = MeshObstacles([unit_box()])
    z = np.array([1.1, 1.5, 2.0, 4.0, 1.05])
    xy = np.array([[0.5, 0.5], [0.25, 0.75], [0.125, 0.5], [0.875, 0.375], [0.625, 0.25]])
    c, d = _via_fcl(obs, np.column_stack([xy, z]))
    assert np.abs(d - (z - 1.0)).max() < 1e-15
    assert np.abs(c - np.column_stack([xy, np.ones(5)])).max() < 1e-15
    assert calls == [], "FCL answers were discarded for points far from the surface"
    _via_fcl(obs, np.array([[0.5, 0.5, 1.0]]))
    assert len(calls) == 1, "a touching query must use the exact fallback"
    # and the BVH path agrees
    res = obs.nearest(np.column_stack([xy, z]), within=np.inf)
    assert np.abs(res.distance - (z - 1.0)).max() < 1e-15
    assert np.abs(res.point - np.column_stack([xy, np.ones(5)])).max() < 1e-15


def test_fcl_trap_nearest_points_in_local_frame():
    """With a non-identity pose FCL reports mesh points in the mesh frame; mesh.py keeps
    the BVH at the identity pose (in the mesh's local frame) and moves the queries."""
    geom, obj = _fcl_mesh(unit_box(), fcl.Transform(np.array([100.0, -50.0, 20.0])))
    result = fcl.DistanceResult()
    fcl.distance(_point_query([100.5, -49.5, 22.0]), obj, REQUEST, result)
    if not np.allclose(_mesh_point(result, geom), [0.5, 0.5, 1.0]):
        pytest.skip("this python-fcl reports world-frame points")
    far = box([100, -50, 20], [101, -49, 21])
    obs = MeshObstacles([far])
    pts = np.array([[100.5, -49.5, 22.0], [103.0, -49.2, 20.4], [100.5, -49.5, 20.5]])
    res = check_against_oracle(obs, [far], pts, 5.0)
    assert np.allclose(res.point[0], [100.5, -49.5, 21.0], atol=1e-12)
    c, d = _via_fcl(obs, pts)  # the third point, the box's centre, has six nearest points
    assert np.abs(c[:2] - res.point[:2]).max() <= 1e-12
    assert np.abs(d - np.abs(res.distance)).max() <= 1e-12
    assert np.all(obs._fcl_mesh(0)[1].getTranslation() == 0)


def test_fcl_trap_nearest_points_not_in_argument_order():
    """fcl.distance(query, mesh) puts the *mesh* point first; pick it by result.o1/o2."""
    geom, obj = _fcl_mesh(unit_box())
    p = np.array([0.5, 0.25, 3.0])
    expected = [0.5, 0.25, 1.0]
    seen_swapped = False
    for order in [(0, 1), (1, 0)]:
        objs = [_point_query(p), obj]
        result = fcl.DistanceResult()
        fcl.distance(objs[order[0]], objs[order[1]], REQUEST, result)
        assert np.allclose(_mesh_point(result, geom), expected)
        if order == (0, 1) and np.allclose(result.nearest_points[0], expected):
            seen_swapped = True
    assert seen_swapped, "python-fcl now follows argument order: review _mesh_point"


def test_fcl_trap_touching_and_penetrating_queries():
    """On the surface FCL returns distance 0 with garbage points (and a penetrating sphere
    a zero or denormal distance); mesh.py's FCL reference path recomputes those exactly, and
    the BVH path gives the same answers."""
    geom, obj = _fcl_mesh(unit_box())
    on = np.array([1.0, 0.5, 0.5])
    result = fcl.DistanceResult()
    d = fcl.distance(_point_query(on), obj, REQUEST, result)
    c = _mesh_point(result, geom)
    garbage = d <= 0 and not (np.all(np.isfinite(c)) and np.allclose(c, on))
    result = fcl.DistanceResult()
    d_pen = fcl.distance(_point_query([0.98, 0.3, 0.2], radius=0.1), obj, REQUEST, result)
    garbage = garbage or d_pen < 1e-300  # 0.0 or a denormal instead of -0.08
    assert garbage, "FCL now answers touching queries: the exact fallback may be unnecessary"

    obs = MeshObstacles([unit_box()])
    pts = np.array([
        on,                            # on a face
        [1.0, 1.0, 0.3],               # on an edge
        [1.0, 1.0, 1.0],               # on a corner
        [1.0 + 1e-13, 0.5, 0.5],       # within the surface tolerance
        [1.0 - 3e-8, 0.2, 0.7],        # just inside, below FCL's recheck threshold
        [1.0 + 4e-7, 0.6, 0.1],        # just outside
        [0.98, 0.3, 0.2],              # inside, 0.02 from the face
    ])
    res = obs.nearest(pts, within=1.0)
    c, d = _via_fcl(obs, pts)
    assert np.abs(c - res.point).max() <= 1e-15
    tol = obs._tol[0]
    assert np.all(d[:4] <= tol) and np.abs(d[4:] - np.abs(res.distance[4:])).max() <= 1e-15
    assert res.agent.tolist() == list(range(len(pts)))
    assert res.distance[:4].tolist() == [0.0, 0.0, 0.0, 0.0]
    assert abs(res.distance[4] + 3e-8) < 1e-15 and abs(res.distance[5] - 4e-7) < 1e-15
    assert abs(res.distance[6] + 0.02) < 1e-15
    assert np.abs(res.point[:3] - pts[:3]).max() <= 1e-15
    assert np.allclose(
        res.point[4:], [[1.0, 0.2, 0.7], [1.0, 0.6, 0.1], [1.0, 0.3, 0.2]], atol=1e-15
    )


def test_fcl_trap_gjk_solver_type_is_ignored():
    """Bit-identical GJK answers for both solver types: the binding passes the field
    positionally into FCL's ``DistanceRequest(nearest, signed, rel_err, ...)``, so it
    sets rel_err instead of the solver; mesh.py never sets it."""
    req = {
        s: fcl.DistanceRequest(
            enable_nearest_points=True, enable_signed_distance=True, gjk_solver_type=s
        )
        for s in (fcl.GJKSolverType.GST_LIBCCD, fcl.GJKSolverType.GST_INDEP)
    }
    rng = np.random.default_rng(5)
    out = {s: [] for s in req}
    for t in rng.uniform(-2, 2, (50, 3)):
        for s, r in req.items():
            a = fcl.CollisionObject(fcl.Box(1.0, 2.0, 3.0), fcl.Transform())
            b = fcl.CollisionObject(fcl.Cylinder(0.5, 2.0), fcl.Transform(t))
            out[s].append(fcl.distance(a, b, r, fcl.DistanceResult()))
    a, b = (np.array(v) for v in out.values())
    assert np.array_equal(a, b), "gjk_solver_type is now honoured by python-fcl"
    # left at the default GST_LIBCCD == 0, which is what then lands in rel_err: exact
    assert MeshObstacles([unit_box()])._request.gjk_solver_type == fcl.GJKSolverType.GST_LIBCCD == 0


# ------------------------------------------------------------------ loaders
def test_load_binary_stl_with_solid_header(torus):
    raw = (MODELS / "torus.STL").read_bytes()
    assert raw[:5] == b"solid"  # a binary file that looks like ASCII
    assert len(torus.faces) == 8700 and torus.is_watertight
    assert len(torus.vertices) == 4350


def test_load_box_obj_is_watertight_only_after_merging(box_obj):
    raw = trimesh.load_mesh(MODELS / "box.obj", process=False)
    assert not raw.is_watertight
    assert len(box_obj.vertices) == 8 and box_obj.is_watertight and box_obj.volume == 8.0


def test_load_ply_and_ascii_stl(tmp_path):
    ply = load_mesh(MODELS / "fixed_top.ply")
    assert ply.is_watertight and len(ply.faces) == 4772
    path = tmp_path / "crate.stl"
    path.write_text(trimesh.exchange.stl.export_stl_ascii(unit_box()))
    assert path.read_text().startswith("solid")
    m = load_mesh(path, scale=2.0, translate=(1, 0, -1))
    assert m.is_watertight and len(m.faces) == 12
    assert m.bounds.tolist() == [[1, 0, -1], [3, 2, 1]]


def test_load_concatenates_multi_object_files(tmp_path):
    a = trimesh.exchange.obj.export_obj(unit_box())
    b = trimesh.exchange.obj.export_obj(box([3, 0, 0], [4, 1, 1]))
    text = (
        "o a\n"
        + a
        + "\no b\n"
        + "\n".join(
            line
            if not line.startswith("f ")
            else "f " + " ".join(str(int(v) + 8) for v in line.split()[1:])
            for line in b.splitlines()
        )
    )
    path = tmp_path / "two.obj"
    path.write_text(text)
    m = load_mesh(path)
    assert isinstance(m, trimesh.Trimesh) and len(m.faces) == 24
    obs = MeshObstacles([m])
    assert obs.measures().tolist() == [2.0]


@pytest.mark.parametrize("content, match", [
    (None, "no such file"),
    (b"", "no triangles"),
    (b"garbage\x00\x01 not a mesh", "no triangles|could not be read"),
])
def test_load_errors_name_the_file(tmp_path, content, match):
    path = tmp_path / "broken.stl"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(GeometryError, match=match) as err:
        load_mesh(path)
    assert str(err.value).startswith(str(path))


def test_load_rejects_bad_scale(box_obj):
    with pytest.raises(ConfigError, match="scale: must be a finite number > 0, got -1"):
        load_mesh(MODELS / "box.obj", scale=-1)


def test_helpers_validate():
    with pytest.raises(ConfigError, match="radius"):
        sphere([0, 0, 0], 0.0)
    with pytest.raises(ConfigError, match="lo < hi"):
        box([0, 0, 0], [1, 0, 1])
    with pytest.raises(ConfigError, match="center"):
        sphere([0, 0], 1.0)


# ------------------------------------------------------------ validation
def test_argument_errors_state_the_rule():
    obs = MeshObstacles([unit_box()])
    with pytest.raises(
        ConfigError, match=r"points: expected an array of shape \(N, 3\), got shape \(2, 2\)"
    ):
        obs.nearest(np.zeros((2, 2)), within=1.0)
    with pytest.raises(ConfigError, match=r"shape \(3,\)"):
        obs.signed_distance(np.zeros(3))
    with pytest.raises(ConfigError, match="finite"):
        obs.contains(np.array([[np.nan, 0, 0]]))
    for bad in (0.0, -1.0, np.nan, "far"):
        with pytest.raises(ConfigError, match="within"):
            obs.nearest(np.zeros((1, 3)), within=bad)
    with pytest.raises(ConfigError, match="expected 2 names"):
        MeshObstacles([unit_box(), unit_box()], ["only one"])
    with pytest.raises(GeometryError, match="wrap it in a list"):
        MeshObstacles(unit_box())
    with pytest.raises(
        GeometryError, match=r"obstacle 'x' \(index 0\): expected a trimesh.Trimesh"
    ):
        MeshObstacles([np.zeros((3, 3))], ["x"])


def test_inputs_are_not_modified(box_obj):
    before = box_obj.vertices.copy()
    obs = MeshObstacles([box_obj])
    obs.nearest(np.zeros((1, 3)), within=1.0)
    assert np.array_equal(box_obj.vertices, before)
    assert obs.meshes[0] is not box_obj


def test_geometry_does_not_import_the_controller():
    code = (
        "import sys, descswarm_geo.geometry.mesh as m; "
        "print(sorted(n for n in sys.modules if n.startswith('descswarm_geo.controller')))"
    )
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    assert out.stdout.strip() == "[]"
