"""Scale independence of the mesh backend (issue 15): exact far from the origin and at any size.

Meshes are translated by 1e3 .. 1e6 m and scaled by 1e-3 .. 1e3; query points
lie 1e-8 .. 1e-3 (relative to the mesh's size) off edges, vertices and faces,
where FCL is rechecked, and farther out, where FCL answers.  The oracle is
written here, independent of the module: Ericson's closest point on a
triangle (*Real-Time Collision Detection*, sec. 5.1.5) with the corners taken
relative to the query point, scanned over every triangle, and the generalized
winding number for inside/outside.  Criterion: distances within 1e-9 of the
mesh's size of the brute-force minimum, and the returned nearest point at
that distance.
"""

import zlib
from pathlib import Path

import numpy as np
import pytest
import strategies as st_geo
import trimesh
from hypothesis import given, settings

from descswarm_geo.geometry._triangles import local_frame
from descswarm_geo.geometry.mesh import MeshObstacles, box, load_mesh, sphere
from descswarm_geo.grid import Grid

MODELS = Path(__file__).resolve().parents[1] / "data" / "realmaps" / "meshes" / "trimesh" / "models"
REL = 1e-9  # agreement with the oracle, relative to the mesh's largest side
EPS = np.finfo(float).eps
DIRECTION = np.array([1.0, -0.7, 0.4])  # every coordinate large after a shift

#: (scale, shift in metres): far from the origin, tiny, huge, and both
PLACEMENTS = [(1.0, 1e3), (1.0, 1e4), (1.0, 1e6), (1e-3, 0.0), (1e3, 0.0), (1e-3, 10.0), (1e3, 1e6)]


# ------------------------------------------------------------------ oracle
def _dot(u, v):
    return np.einsum("...i,...i->...", u, v)


def ericson_relative(a, b, c):
    """Closest points of triangles to the origin, corners ``a, b, c (m, 3)`` relative to the
    query."""
    ab, ac = b - a, c - a
    d1, d2 = -_dot(ab, a), -_dot(ac, a)
    d3, d4 = -_dot(ab, b), -_dot(ac, b)
    d5, d6 = -_dot(ab, c), -_dot(ac, c)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    out = np.empty_like(a)
    done = np.zeros(len(a), dtype=bool)

    def put(mask, value):
        nonlocal done
        m = mask & ~done
        out[m] = value[m]
        done |= m

    with np.errstate(divide="ignore", invalid="ignore"):
        put((d1 <= 0) & (d2 <= 0), a)
        put((d3 >= 0) & (d4 <= d3), b)
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + (d1 / (d1 - d3))[:, None] * ab)
        put((d6 >= 0) & (d5 <= d6), c)
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + (d2 / (d2 - d6))[:, None] * ac)
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + w[:, None] * (c - b))
        denom = 1.0 / (va + vb + vc)
        put(
            np.ones(len(a), dtype=bool), a + (vb * denom)[:, None] * ab + (vc * denom)[:, None] * ac
        )
    return out


def brute_force(mesh, points, *, winding=True):
    """Distances ``(n,)`` from points to the mesh by a scan of every triangle, and winding numbers.

    Every triangle whose bounding box is nearer than the nearest vertex (an
    upper bound of the distance) gets the exact closest-point test; the others
    cannot hold the minimum.
    """
    tri = np.asarray(mesh.triangles, dtype=float)
    V = np.asarray(mesh.vertices, dtype=float)
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    F = len(tri)
    dist = np.full(len(points), np.inf)
    wind = np.empty(len(points)) if winding else None
    step = max(1, 400_000 // max(F, len(V)))
    for s in range(0, len(points), step):
        p = points[s : s + step, None, :]
        n = len(p)
        upper = np.sqrt(_dot(V[None] - p, V[None] - p).min(axis=1))
        gap = np.maximum(np.maximum(lo[None] - p, p - hi[None]), 0.0)
        i, f = np.nonzero(np.sqrt(_dot(gap, gap)) <= upper[:, None] * (1 + 1e-9))
        q = p[i, 0]
        r = ericson_relative(tri[f, 0] - q, tri[f, 1] - q, tri[f, 2] - q)  # relative first
        np.minimum.at(dist, s + i, np.sqrt(_dot(r, r)))
        if winding:
            a, b, c = tri[None, :, 0] - p, tri[None, :, 1] - p, tri[None, :, 2] - p
            la, lb, lc = (np.sqrt(_dot(v, v)) for v in (a, b, c))
            num = _dot(a, np.cross(b, c))
            den = la * lb * lc + _dot(a, b) * lc + _dot(b, c) * la + _dot(c, a) * lb
            wind[s : s + n] = np.arctan2(num, den).sum(axis=1) / (2.0 * np.pi)
    return dist, wind


def size_of(mesh):
    return float(np.max(mesh.bounds[1] - mesh.bounds[0]))


def surface_tol(mesh):
    """Points this close to the surface lie on it (the documented rule, restated)."""
    return 1e-12 * size_of(mesh) + 4 * EPS * float(np.abs(mesh.bounds).max())


# ------------------------------------------------------------------ probes
def _unit_vectors(rng, n):
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1)[:, None]


def probe_points(mesh, rng, n=40):
    """Points 1e-8 .. 1e-3 (relative) off edges, vertices and faces, a few farther, a few on
    vertices."""
    L = size_of(mesh)
    V, E = np.asarray(mesh.vertices), mesh.edges_unique
    e = E[rng.integers(0, len(E), n)]
    on_edge = V[e[:, 0]] + rng.uniform(0, 1, (n, 1)) * (V[e[:, 1]] - V[e[:, 0]])
    on_vertex = V[rng.integers(0, len(V), n // 2)]
    bary = rng.dirichlet([1, 1, 1], n // 2)
    on_face = np.einsum(
        "fk,fki->fi", bary, mesh.triangles[rng.integers(0, len(mesh.faces), n // 2)]
    )
    base = np.vstack([on_edge, on_vertex, on_face])
    near = 10.0 ** rng.uniform(-8, -3, len(base)) * L
    far = 10.0 ** rng.uniform(-2, -0.3, n // 2) * L
    out = np.vstack([base + _unit_vectors(rng, len(base)) * near[:, None],
                     base[: n // 2] + _unit_vectors(rng, n // 2) * far[:, None]])
    return np.vstack([out, V[:: max(1, len(V) // 5)][:5]])


def place(mesh, scale, shift):
    m = mesh.copy()
    m.apply_scale(scale)
    m.apply_translation(shift * DIRECTION)
    return m


def check_exact(obs, mesh, points, *, solid=True):
    """Proposition: nearest points and signed distances equal the brute-force oracle, at any
    scale."""
    L, tol = size_of(mesh), surface_tol(mesh)
    res = obs.nearest(points, within=np.inf)
    assert res.agent.tolist() == list(range(len(points)))
    d_ref, w = brute_force(mesh, points, winding=solid)
    err = np.abs(np.abs(res.distance) - d_ref)
    worst = int(np.argmax(err))
    assert err.max() <= REL * L, (f"|d| off by {err.max() / L:.3g} L at {points[worst].tolist()}: "
                                  f"{res.distance[worst]!r} vs {d_ref[worst]!r}")
    # the returned point is a nearest point: at the minimum distance, on the surface
    reach = np.linalg.norm(res.point - points, axis=1)
    assert np.abs(reach - d_ref).max() <= REL * L
    assert brute_force(mesh, res.point, winding=False)[0].max() <= REL * L
    # zero exactly on the boundary, > 0 outside, < 0 inside
    zero = res.distance == 0.0
    assert not np.any(np.signbit(res.distance[zero]))
    assert np.all(d_ref[zero] <= tol + REL * L)
    clear = d_ref > tol + REL * L
    assert not np.any(zero & clear)
    if solid:
        inside = np.abs(w) > 0.5
        assert np.array_equal(res.distance[clear] < 0, inside[clear])
        contained = obs.contains(points)
        assert np.array_equal(contained[clear], inside[clear])
        assert contained[zero].all()
    else:
        assert np.all(res.distance >= 0)
    assert np.array_equal(obs.signed_distance(points), res.distance)
    return res


# ------------------------------------------------------------------ meshes
def bumpy_sphere(subdivisions=3):
    """A non-convex closed surface: an icosphere with radial bumps of +-15 %."""
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    v = m.vertices
    bump = 1.0 + 0.15 * np.sin(5 * v[:, 0]) * np.cos(4 * v[:, 1]) * np.sin(3 * v[:, 2] + 1)
    return trimesh.Trimesh(v * bump[:, None], m.faces, process=False)


GENERATED = {
    "icosphere": lambda: trimesh.creation.icosphere(subdivisions=3, radius=0.8),
    "box": lambda: box([-0.3, -0.2, -0.5], [0.7, 0.4, 0.5]),
    "bumpy": bumpy_sphere,
    # long thin faces
    "cylinder": lambda: trimesh.creation.cylinder(radius=0.1, height=2.0, sections=24),
}
SHIPPED = {"torus.STL": True, "fixed_top.ply": True, "box.obj": True, "teapot.stl": False}


def _mesh(name):
    if name in GENERATED:
        return GENERATED[name](), True
    return load_mesh(MODELS / name), SHIPPED[name]


#: every placement for the torus and the generated meshes, the extremes for the other files
CASES = [(name, *pl) for name in ["torus.STL", *GENERATED] for pl in PLACEMENTS] + [
    (name, *pl)
    for name in ["fixed_top.ply", "box.obj", "teapot.stl"]
    for pl in (PLACEMENTS[2], PLACEMENTS[3], PLACEMENTS[6])
]


@pytest.mark.parametrize("name, scale, shift", CASES)
def test_nearest_is_exact_at_any_scale_and_offset(name, scale, shift):
    """Shipped and generated meshes, moved up to 1e6 m and scaled 1e-3 .. 1e3, against brute
    force."""
    base, solid = _mesh(name)
    mesh = place(base, scale, shift)
    obs = MeshObstacles([mesh], [name], solid=solid)
    rng = np.random.default_rng(zlib.crc32(repr((name, scale, shift)).encode()))
    check_exact(obs, obs.meshes[0], probe_points(obs.meshes[0], rng), solid=solid)


def test_issue_example_far_torus_points_next_to_edges():
    """The failure of issue 15: 0.1 .. 0.9 mm off edges of a mesh 1000 m out (up to 15 % too
    large)."""
    mesh = load_mesh(MODELS / "torus.STL", translate=1e3 * DIRECTION)
    obs = MeshObstacles([mesh])
    rng = np.random.default_rng(0)
    V, E = mesh.vertices, mesh.edges_unique[rng.integers(0, len(mesh.edges_unique), 300)]
    pts = V[E[:, 0]] + rng.uniform(0, 1, (300, 1)) * (V[E[:, 1]] - V[E[:, 0]])
    pts += _unit_vectors(rng, 300) * (10.0 ** rng.uniform(-4, -3.05, 300))[:, None]
    check_exact(obs, mesh, pts)


def test_surface_points_far_away_have_distance_zero():
    """Vertices and face centroids (rounded in world coordinates) of a mesh 1e6 m out lie on it."""
    mesh = load_mesh(MODELS / "torus.STL", translate=1e6 * DIRECTION)
    obs = MeshObstacles([mesh])
    pts = np.vstack([mesh.vertices[::11], mesh.triangles_center[::13]])
    res = obs.nearest(pts, within=1e-3)
    assert res.agent.tolist() == list(range(len(pts)))
    assert np.all(res.distance == 0.0) and not np.any(np.signbit(res.distance))
    assert np.all(obs.signed_distance(pts) == 0.0)
    assert obs.contains(pts).all()


def test_tiny_offsets_are_not_swallowed_by_the_coordinates():
    """A 1 m box 1e6 m out: points 1e-8 m off a face keep their distance (not 0) and sign."""
    lo = 1e6 * DIRECTION
    obs = MeshObstacles([box(lo, lo + 1.0)])
    face = lo + np.array([1.0, 0.3, 0.6])
    # one float step of 1e6 is 1.2e-10 m, so these offsets are resolvable
    pts = face + np.array([[1e-8, 0, 0], [-1e-8, 0, 0], [1e-7, 0, 0], [-3e-6, 0, 0]])
    off = pts[:, 0] - face[0]
    d = obs.signed_distance(pts)
    assert np.abs(d - off).max() <= 1e-9
    assert np.array_equal(np.sign(d), np.sign(off))
    assert obs.contains(pts).tolist() == [False, True, False, True]


@pytest.mark.parametrize(
    "lo, hi",
    [
        ([0, 0, 0], [1, 1, 1]),
        ([-5, -5, -5], [5, 5, 5]),
        ([1e6, -7e5, 4e5], [1e6 + 3.4, -7e5 + 1, 4e5 + 0.5]),
        ([1e-3, 0, 0], [2e-3, 1e-4, 1e-4]),
        ([-1e3, 2e3, 0], [1e3, 3e3, 10]),
    ],
)
def test_local_frame_is_a_power_of_two_around_the_mesh(lo, hi):
    lo, hi = np.array(lo, float), np.array(hi, float)
    origin, unit = local_frame(lo, hi)
    size = (hi - lo).max()
    assert size < unit <= 2 * size and np.log2(unit) == np.round(np.log2(unit))
    assert np.all(origin / unit == np.round(origin / unit))
    corners = np.array(np.meshgrid(*zip(lo, hi))).reshape(3, -1).T
    assert np.abs((corners - origin) / unit).max() <= 1.0
    if np.all(np.abs(lo + hi) <= size):  # around the world origin: the frame is the world's, scaled
        assert np.all(origin == 0)


def test_degenerate_faces_of_a_surface_are_their_edges():
    """Zero-area triangles (a segment, a point) in a surface-only mesh: exact distances to them."""
    V = np.array([[0, 0, 0], [1, 0, 0], [3, 0, 0], [0, 2, 0], [0, 3, 1], [5, 5, 5]], float) + 1e3
    F = np.array([[0, 1, 2], [0, 3, 4], [5, 5, 5]])  # collinear, a real triangle, a point
    mesh = trimesh.Trimesh(V, F, process=False)
    obs = MeshObstacles([mesh], solid=False)
    pts = 1e3 + np.array(
        [[2.5, 1e-7, 0], [2.0, 0, -3e-5], [3.0 + 1e-6, 0, 0], [5, 5, 5 + 1e-6], [-1e-8, 2.5, 0.5]]
    )
    res = obs.nearest(pts, within=np.inf)
    expected = [1e-7, 3e-5, 1e-6, 1e-6, 1e-8]
    assert np.abs(res.distance - expected).max() <= 1e-9 * 5
    assert np.abs(np.linalg.norm(res.point - pts, axis=1) - expected).max() <= 1e-9 * 5


# ------------------------------------------------------- other mesh methods
@pytest.mark.parametrize("scale, shift", [(1.0, 1e6), (1e-3, 1.0), (1e3, 1e6)])
def test_measures_and_orientation_far_away(scale, shift):
    """Volumes (and the outward turn of an inverted mesh) are computed in the local frame."""
    torus = load_mesh(MODELS / "torus.STL")
    inverted = place(box([0, 0, 0], [1, 2, 3]), scale, shift)
    inverted.invert()
    obs = MeshObstacles([place(torus, scale, shift), inverted])
    vol = obs.measures()
    assert abs(vol[0] - torus.volume * scale**3) <= 1e-12 * torus.volume * scale**3
    assert abs(vol[1] - 6.0 * scale**3) <= 1e-12 * 6.0 * scale**3
    inner = inverted.bounds.mean(axis=0)
    assert obs.signed_distance(inner[None])[0] == pytest.approx(-0.5 * scale, rel=1e-12)


@pytest.mark.parametrize("shift", [1e3, 1e6])
def test_masks_of_a_far_box_are_the_closed_box(shift):
    """Cell centres on the faces, edges and corners of a box 1e6 m out are inside, the rest
    exact."""
    lo = np.round(shift * DIRECTION)
    obs = MeshObstacles([box(lo + 0.25, lo + [1.25, 1.75, 0.75])])
    grid = Grid(lo - 0.125, lo + 2.125, 0.25)  # centres on the 1/4 m lattice through the faces
    M = obs.masks(grid).toarray()[0].astype(bool)
    C = grid.centres()
    b_lo, b_hi = obs.bounds()[0]
    assert np.array_equal(M, np.all((C >= b_lo) & (C <= b_hi), axis=1))
    assert np.array_equal(M, obs.contains(C))


@pytest.mark.parametrize("scale, shift", [(1.0, 1e6), (1e-3, 0.0), (1e3, 1e5)])
def test_masks_of_a_far_bumpy_sphere_match_the_winding_number(scale, shift):
    mesh = place(bumpy_sphere(), scale, shift)
    obs = MeshObstacles([mesh])
    lo, hi = mesh.bounds
    step = 0.2 * scale
    grid = Grid(lo - step, hi + step, step)
    C = grid.centres()
    M = obs.masks(grid).toarray()[0].astype(bool)
    d, w = brute_force(mesh, C)
    clear = d > surface_tol(mesh)
    assert np.array_equal(M[clear], (np.abs(w) > 0.5)[clear])
    assert np.array_equal(M, obs.contains(C))
    assert M.sum() > 0


def test_a_sub_micrometre_mesh_stays_closed_and_exact():
    """Merging by position is relative below 1 m: a 0.2 um sphere keeps its vertices apart."""
    s = sphere([0, 0, 0], 1e-7, subdivisions=3)
    obs = MeshObstacles([s])
    assert len(obs.meshes[0].vertices) == len(s.vertices)
    assert abs(obs.measures()[0] - s.volume) <= 1e-12 * s.volume
    check_exact(obs, s, probe_points(s, np.random.default_rng(2), n=20))


# ------------------------------------------------------------------ property
@settings(max_examples=25)
@given(mesh=st_geo.transformed_meshes(), placement=st_geo.mesh_placements(),
       probes=st_geo.edge_probes(1, 12))
def test_nearest_is_exact_wherever_the_mesh_is(mesh, placement, probes):
    """Boxes, spheres and L-prisms scaled 1e-3 .. 1e3 and moved up to 1e6 m: exact next to edges."""
    scale, shift = placement
    mesh.apply_scale(scale)
    mesh.apply_translation(shift)
    obs = MeshObstacles([mesh])
    m = obs.meshes[0]
    V, E = m.vertices, m.edges_unique
    edge, t, direction, log_offset = probes
    e = E[(edge * len(E)).astype(int)]
    pts = (
        V[e[:, 0]]
        + t[:, None] * (V[e[:, 1]] - V[e[:, 0]])
        + direction * (10.0**log_offset * size_of(m))[:, None]
    )
    check_exact(obs, m, pts)
