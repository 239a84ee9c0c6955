"""Tests of the planar backend :mod:`descswarm_geo.geometry.planar`.

The oracles are written here and share nothing with shapely's algorithms: a
brute-force point-segment scan over every boundary segment (exteriors and
holes) for distances and nearest points, and an even-odd ray-crossing test for
inside/outside.  Shapely is used only to build inputs and to read rings back.
"""

import math
import subprocess
import sys
import warnings

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from scipy import sparse
from shapely import affinity
from strategies import planar_points, polygon_lists, polygons

from descswarm_geo.errors import ConfigError, GeometryError, GeometryWarning
from descswarm_geo.geometry.base import NearestPoints, ObstacleSet
from descswarm_geo.geometry.planar import PolygonObstacles, box, circle, from_coords
from descswarm_geo.grid import Grid

TOL = 1e-9


# ------------------------------------------------------------------ oracles
def rings_of(geom):
    """Closed rings ``(n + 1, 2)`` of a Polygon / MultiPolygon: exteriors and holes."""
    parts = geom.geoms if geom.geom_type == "MultiPolygon" else [geom]
    out = []
    for part in parts:
        out.append(np.asarray(part.exterior.coords))
        out.extend(np.asarray(r.coords) for r in part.interiors)
    return out


def segments_of(geom):
    """All boundary segments ``(S, 2, 2)``."""
    return np.concatenate([np.stack([r[:-1], r[1:]], axis=1) for r in rings_of(geom)])


def brute_nearest(points, segs):
    """Distance ``(N,)`` and nearest point ``(N, 2)`` over all segments, by scanning."""
    a, ab = segs[:, 0], segs[:, 1] - segs[:, 0]
    ap = points[:, None, :] - a[None]
    ll = np.maximum(np.einsum("sj,sj->s", ab, ab), 1e-300)
    t = np.clip(np.einsum("nsj,sj->ns", ap, ab) / ll, 0.0, 1.0)
    q = a[None] + t[..., None] * ab[None]
    d = np.hypot(points[:, None, 0] - q[..., 0], points[:, None, 1] - q[..., 1])
    j = np.argmin(d, axis=1)
    rows = np.arange(points.shape[0])
    return d[rows, j], q[rows, j]


def even_odd(points, segs):
    """``(N,)`` bool: odd number of boundary crossings of the ray towards +x."""
    ax, ay, bx, by = segs[:, 0, 0], segs[:, 0, 1], segs[:, 1, 0], segs[:, 1, 1]
    px, py = points[:, None, 0], points[:, None, 1]
    straddle = (ay > py) != (by > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = ax + (py - ay) * (bx - ax) / (by - ay)
    return (np.sum(straddle & (px < x_cross), axis=1) % 2) == 1


def oracle_signed(points, geom):
    """Signed distance ``(N,)``, nearest point ``(N, 2)`` and on-boundary flag ``(N,)``."""
    segs = segments_of(geom)
    d, q = brute_nearest(points, segs)
    inside = even_odd(points, segs)
    return np.where(inside, -d, d), q, d <= TOL


def probe_points(geoms, random_points):
    """Random points plus, per obstacle, vertices, edge midpoints, an interior point and
    a point in each hole."""
    pts = [random_points]
    for g in geoms:
        for r in rings_of(g):
            pts.append(r[:-1])
            pts.append(0.5 * (r[:-1] + r[1:]))
        pts.append(np.asarray(g.representative_point().coords))
        parts = g.geoms if g.geom_type == "MultiPolygon" else [g]
        for part in parts:
            for hole in part.interiors:
                pts.append(np.asarray(shapely.Polygon(hole).representative_point().coords))
    return np.concatenate(pts).reshape(-1, 2)


def vertex_mask(points, geoms):
    """``(N,)`` bool: the point is exactly a vertex of some obstacle."""
    verts = np.concatenate([np.concatenate(rings_of(g)) for g in geoms])
    return (points[:, None, :] == verts[None]).all(axis=2).any(axis=1)


# --------------------------------------------------------------- properties
@given(geoms=polygon_lists(1, 3), pts=planar_points(0, 20), R=st.integers(50, 3000))
def test_nearest_matches_brute_force(geoms, pts, R):
    """nearest(): pairs, c_i^k and signed distances agree with the brute-force oracle.

    Checks, for every (point, obstacle) pair: signed distance to 1e-9 against the
    point-segment scan; sign against the even-odd test (a hole is outside);
    ``|p - c| = |d|`` with c on the boundary; the pair is returned iff d < R
    (pairs within 1e-9 of R are not judged); boundary points (vertices, edge
    midpoints) have distance 0 to 1e-9 and inside points are always returned;
    pairs sorted by (agent, obstacle).
    """
    R = R / 100.0
    obs = PolygonObstacles(geoms)
    p = probe_points(geoms, pts)
    near = obs.nearest(p, within=R)
    assert isinstance(near, NearestPoints)
    assert near.point.shape == (len(near), 2) and near.distance.shape == (len(near),)
    key = near.agent * len(geoms) + near.obstacle
    assert np.all(np.diff(key) > 0), "pairs must be sorted by (agent, obstacle) without repeats"
    assert np.all(near.distance < R)

    got = {(int(i), int(k)): j for j, (i, k) in enumerate(zip(near.agent, near.obstacle))}
    for k, g in enumerate(geoms):
        sd, _, on_boundary = oracle_signed(p, g)
        for i in range(p.shape[0]):
            if abs(sd[i] - R) <= TOL:
                continue
            assert ((i, k) in got) == (sd[i] < R), (i, k, sd[i], R)
            if sd[i] < 0:
                assert (i, k) in got, "points inside an obstacle are always returned"
        idx = np.array([j for (i, kk), j in got.items() if kk == k], dtype=int)
        if idx.size == 0:
            continue
        agents = near.agent[idx]
        d, c = near.distance[idx], near.point[idx]
        np.testing.assert_allclose(d, sd[agents], rtol=0, atol=TOL)
        np.testing.assert_allclose(np.hypot(*(p[agents] - c).T), np.abs(d), rtol=0, atol=TOL)
        dc, _ = brute_nearest(c, segments_of(g))
        assert np.all(dc <= TOL), "c_i^k must lie on the obstacle boundary"
        clear = ~on_boundary[agents]
        assert np.all(np.sign(d[clear]) == np.sign(sd[agents][clear]))
        assert np.all(np.abs(d[on_boundary[agents]]) <= TOL)


@given(geoms=polygon_lists(1, 3), pts=planar_points(1, 10))
def test_within_is_strict(geoms, pts):
    """nearest(within=R) keeps a pair iff d < R: a pair at exactly R is dropped, one
    just below R is kept (R set to the computed distance and to the next float up)."""
    obs = PolygonObstacles(geoms)
    everything = obs.nearest(pts, within=math.inf)
    assert len(everything) == pts.shape[0] * len(geoms)
    for i, k, d in list(zip(everything.agent, everything.obstacle, everything.distance))[:12]:
        if d <= 0:
            continue
        at = obs.nearest(pts[i : i + 1], within=float(d))
        assert k not in at.obstacle, "a pair at exactly R must not be returned"
        above = obs.nearest(pts[i : i + 1], within=float(np.nextafter(d, np.inf)))
        assert k in above.obstacle, "a pair just below R must be returned"
        np.testing.assert_array_equal(above.distance[above.obstacle == k], [d])


@given(geoms=polygon_lists(0, 3), pts=planar_points(0, 20))
def test_signed_distance_and_contains_match_oracle(geoms, pts):
    """signed_distance() is min_k of the oracle's signed distances (+inf if K = 0) to
    1e-9 and equals the least distance nearest() reports; contains() is the closed
    region: even-odd away from boundaries, True at every vertex."""
    obs = PolygonObstacles(geoms)
    p = probe_points(geoms, pts)
    sd = obs.signed_distance(p)
    inside = obs.contains(p)
    assert sd.shape == inside.shape == (p.shape[0],)
    assert inside.dtype == bool
    if not geoms:
        assert np.all(np.isposinf(sd)) and not inside.any()
        return
    per = [oracle_signed(p, g) for g in geoms]
    expect = np.min([s for s, _, _ in per], axis=0)
    np.testing.assert_allclose(sd, expect, rtol=0, atol=TOL)

    near = obs.nearest(p, within=math.inf)
    least = np.full(p.shape[0], np.inf)
    np.minimum.at(least, near.agent, near.distance)
    np.testing.assert_allclose(sd, least, rtol=0, atol=1e-12)

    segs = [segments_of(g) for g in geoms]
    near_boundary = np.any([b for _, _, b in per], axis=0)
    in_closed = np.any([even_odd(p, s) for s in segs], axis=0)
    clear = ~near_boundary
    np.testing.assert_array_equal(inside[clear], in_closed[clear])
    assert np.all(inside[vertex_mask(p, geoms)]), "boundary points are in the closed region"
    np.testing.assert_array_equal(inside[clear], sd[clear] < 0)


@given(
    geoms=polygon_lists(1, 3),
    shift=st.tuples(st.integers(-300, 300), st.integers(-300, 300)),
    h=st.integers(150, 500),
)
def test_masks_match_even_odd(geoms, shift, h):
    """masks(grid): entry (k, c) is 1 iff cell centre c is in obstacle k by the even-odd
    test (cells within 1e-9 of a boundary not judged); an overlapping translated copy of
    the first obstacle shares cells with it; csr_array (K, G) float64 of 0/1."""
    geoms = geoms + [affinity.translate(geoms[0], shift[0] / 100.0, shift[1] / 100.0)]
    grid = Grid.from_bounds([[-50.0, -50.0], [50.0, 50.0]], h / 100.0)
    obs = PolygonObstacles(geoms)
    m = obs.masks(grid)
    assert isinstance(m, sparse.csr_array)
    assert m.shape == (len(geoms), grid.size) and m.dtype == np.float64
    assert np.all(m.data == 1.0)
    dense = m.toarray()
    centres = grid.centres()
    for k, g in enumerate(geoms):
        segs = segments_of(g)
        expect = even_odd(centres, segs)
        d, _ = brute_nearest(centres, segs)
        clear = d > TOL
        np.testing.assert_array_equal(dense[k][clear] == 1.0, expect[clear])
    np.testing.assert_array_equal(obs.masks(grid).toarray(), dense)


@given(g=polygons())
def test_measures_and_bounds(g):
    """measures() is the shoelace area (holes subtracted); bounds() the vertex extremes."""
    obs = PolygonObstacles([g])
    area = 0.0
    parts = g.geoms if g.geom_type == "MultiPolygon" else [g]
    for part in parts:
        for j, r in enumerate([part.exterior, *part.interiors]):
            xy = np.asarray(r.coords)
            a = 0.5 * abs(np.sum(xy[:-1, 0] * xy[1:, 1] - xy[1:, 0] * xy[:-1, 1]))
            area += a if j == 0 else -a
    np.testing.assert_allclose(obs.measures(), [area], rtol=1e-12)
    v = np.concatenate(rings_of(g))
    np.testing.assert_array_equal(obs.bounds(), [[v.min(axis=0), v.max(axis=0)]])


# ------------------------------------------------------------ exact cases
def test_exactly_at_R_is_excluded_just_below_is_included():
    """A point at distance exactly R is not returned; at R - 1e-9 it is."""
    obs = PolygonObstacles([box([0, 0], [1, 1])], ["crate"])
    assert len(obs.nearest(np.array([[3.0, 0.5]]), within=2.0)) == 0
    near = obs.nearest(np.array([[3.0 - 1e-9, 0.5]]), within=2.0)
    assert len(near) == 1
    np.testing.assert_allclose(near.point, [[1.0, 0.5]])
    np.testing.assert_allclose(near.distance, [2.0 - 1e-9], rtol=0, atol=1e-15)


def test_hole_is_outside():
    """A point in a hole has positive distance (to the hole's ring) and is not contained."""
    donut = from_coords(
        [[0, 0], [10, 0], [10, 10], [0, 10]], holes=[[[4, 4], [6, 4], [6, 6], [4, 6]]]
    )
    obs = PolygonObstacles([donut])
    p = np.array([[4.5, 5.0], [2.0, 5.0], [4.0, 5.0]])
    np.testing.assert_allclose(obs.signed_distance(p), [0.5, -2.0, 0.0])
    assert obs.contains(p).tolist() == [False, True, True]
    near = obs.nearest(p, within=1.5)
    assert near.agent.tolist() == [0, 1, 2]
    np.testing.assert_allclose(near.distance, [0.5, -2.0, 0.0])
    np.testing.assert_allclose(near.point, [[4.0, 5.0], [0.0, 5.0], [4.0, 5.0]])


def test_overlapping_obstacles():
    """Overlapping obstacles each report their own pair; signed_distance takes the least."""
    obs = PolygonObstacles([box([0, 0], [4, 4]), box([1, 1], [2, 2])], ["big", "small"])
    near = obs.nearest(np.array([[1.5, 1.5]]), within=1.0)
    assert near.obstacle.tolist() == [0, 1]
    np.testing.assert_allclose(near.distance, [-1.5, -0.5])
    np.testing.assert_allclose(obs.signed_distance(np.array([[1.5, 1.5]])), [-1.5])


def test_masks_closed_region_and_overlap():
    """Cell centres on an obstacle's edge or corner are in its mask; overlaps share cells."""
    grid = Grid.from_bounds([[-0.5, -0.5], [3.5, 2.5]], 1.0)  # centres at integers
    obs = PolygonObstacles([box([0, 0], [1, 1]), box([1, 0], [3, 2])])
    m = obs.masks(grid).toarray().reshape(2, *grid.shape)
    expect0 = np.zeros(grid.shape)
    expect0[0:2, 0:2] = 1
    expect1 = np.zeros(grid.shape)
    expect1[1:4, 0:3] = 1
    np.testing.assert_array_equal(m[0], expect0)
    np.testing.assert_array_equal(m[1], expect1)
    assert (m.sum(axis=0) == 2).sum() == 2


def test_masks_keep_centres_on_the_bbox_edge():
    """A box whose corners are (floating-point) cell centres gets every centre on its
    edges, although grid.index_range's rounding alone would drop some of them."""
    grid = Grid.from_bounds([[0.0, 0.0], [5.0, 5.0]], 0.1)
    c = grid.axis_centres(0)
    lo, hi = 1, 14  # index_range([c[1]] * 2, [c[1]] * 2) is empty for this grid
    obs = PolygonObstacles([box([c[lo], c[lo]], [c[hi], c[hi]])])
    m = obs.masks(grid).toarray().reshape(grid.shape)
    expect = np.zeros(grid.shape)
    expect[lo : hi + 1, lo : hi + 1] = 1
    np.testing.assert_array_equal(m, expect)


def test_masks_reject_3d_grid():
    """A 3-D grid is refused with a message naming the grid."""
    grid = Grid.from_bounds([[0, 0, 0], [1, 1, 1]], 0.5)
    with pytest.raises(GeometryError, match="grid: expected 2 axes"):
        PolygonObstacles([box([0, 0], [1, 1])]).masks(grid)


def test_empty_set_and_empty_points():
    """An empty set or no points give empty results of the right shapes."""
    grid = Grid.from_bounds([[0, 0], [2, 2]], 1.0)
    none = PolygonObstacles([])
    assert isinstance(none, ObstacleSet) and len(none) == 0 and none.dim == 2
    p = np.array([[0.5, 0.5], [1.5, 1.5]])
    near = none.nearest(p, within=3.0)
    assert near.agent.shape == (0,) and near.point.shape == (0, 2)
    assert np.all(np.isposinf(none.signed_distance(p)))
    assert none.contains(p).tolist() == [False, False]
    assert none.masks(grid).shape == (0, 4)
    assert none.measures().shape == (0,) and none.bounds().shape == (0, 2, 2)

    obs = PolygonObstacles([box([0, 0], [1, 1])])
    for q in (np.zeros((0, 2)), []):
        near = obs.nearest(q, within=3.0)
        assert near.agent.shape == (0,) and near.obstacle.shape == (0,)
        assert near.point.shape == (0, 2) and near.distance.shape == (0,)
        assert obs.signed_distance(q).shape == (0,)
        assert obs.contains(q).shape == (0,)


def test_point_and_within_validation():
    """Points must be finite (N, 2) rows and within > 0."""
    obs = PolygonObstacles([box([0, 0], [1, 1])])
    with pytest.raises(
        ConfigError, match=r"points: expected an array of shape \(N, 2\), got shape \(2,\)"
    ):
        obs.nearest(np.array([1.0, 2.0]), within=1.0)
    with pytest.raises(ConfigError, match="points: must be finite"):
        obs.signed_distance(np.array([[np.nan, 0.0]]))
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(ConfigError, match="within: must be > 0"):
            obs.nearest(np.array([[0.0, 0.0]]), within=bad)


def test_circle_chord_error():
    """circle(): vertices on the circle; the edge midpoints sit r (1 - cos(pi/n)) inside."""
    r, n = 3.0, 16
    c = circle([1.0, -2.0], r, segments=n)
    xy = np.asarray(c.exterior.coords)[:-1]
    assert xy.shape == (n, 2)
    np.testing.assert_allclose(np.hypot(xy[:, 0] - 1.0, xy[:, 1] + 2.0), r)
    sd = PolygonObstacles([c]).signed_distance(np.array([[1.0, -2.0]]))
    np.testing.assert_allclose(-sd, [r * math.cos(math.pi / n)], rtol=1e-12)
    assert r - (-sd[0]) == pytest.approx(r * (1 - math.cos(math.pi / n)))
    with pytest.raises(GeometryError, match="radius"):
        circle([0, 0], 0.0)
    with pytest.raises(GeometryError, match="segments"):
        circle([0, 0], 1.0, segments=2)


def test_box_and_from_coords():
    """box() and from_coords() build the polygons they describe, or say what is wrong."""
    assert box([0, 0], [2, 3]).area == 6.0
    with pytest.raises(GeometryError, match="lo < hi"):
        box([0, 0], [0, 1])
    p = from_coords([[0, 0], [4, 0], [4, 4], [0, 4]], holes=[[[1, 1], [3, 1], [3, 3], [1, 3]]])
    assert p.area == 12.0 and len(p.interiors) == 1
    with pytest.raises(GeometryError, match=r"holes\[0\]: expected an array of shape \(n, 2\)"):
        from_coords([[0, 0], [1, 0], [0, 1]], holes=[[1, 2, 3]])


def test_subset():
    """subset() keeps the chosen obstacles and names, in the given order."""
    geoms = [box([0, 0], [1, 1]), box([2, 0], [3, 1]), box([4, 0], [5, 1])]
    obs = PolygonObstacles(geoms, ["a", "b", "c"])
    sub = obs.subset([2, 0])
    assert sub.names == ("c", "a") and sub.geoms == (geoms[2], geoms[0])
    np.testing.assert_allclose(sub.signed_distance(np.array([[4.5, 2.0]])), [1.0])
    assert obs.subset(np.array([False, True, False])).names == ("b",)
    assert len(obs.subset([])) == 0
    with pytest.raises(ConfigError, match=r"indices: expected integers in \[0, 3\)"):
        obs.subset([3])


def test_geometry_does_not_import_controller():
    """Importing the planar backend loads no controller module (layering)."""
    code = (
        "import sys, descswarm_geo.geometry.planar; "
        "print(any(m.startswith('descswarm_geo.controller') for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ------------------------------------------------------------------ errors
def _nan_polygon(value):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return shapely.Polygon([(0, 0), (value, 0), (1, 1)])


BOWTIE = shapely.Polygon([(0, 0), (2, 2), (2, 0), (0, 2)])
BAD = {
    "bowtie": (BOWTIE, r"invalid polygon: Self-intersection\[1 1\]"),
    "two-points": (
        shapely.Polygon([(0, 0), (1, 0), (1, 0), (0, 0)]),
        r"exterior ring needs at least 3 distinct points, got 2 \(Too few points",
    ),
    "nan": (_nan_polygon(np.nan), r"coordinates must be finite, got \[nan, 0.0\] at vertex 1"),
    "inf": (_nan_polygon(np.inf), r"coordinates must be finite, got \[inf, 0.0\] at vertex 1"),
    "empty": (shapely.Polygon(), "expected a non-empty polygon, got an empty Polygon"),
    "line": (
        shapely.LineString([(0, 0), (1, 1)]),
        "expected a shapely Polygon or MultiPolygon, got LineString",
    ),
    "coords": ([(0, 0), (1, 0), (0, 1)], "expected a shapely Polygon or MultiPolygon, got list"),
    "hole-outside": (
        shapely.Polygon(box([0, 0], [1, 1]).exterior, [box([2, 2], [3, 3]).exterior]),
        "Hole lies outside shell",
    ),
    "z": (shapely.Polygon([(0, 0, 1), (1, 0, 1), (0, 1, 1)]), "expected 2-D coordinates"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_invalid_obstacle_is_named(name):
    """GeometryError (a ValueError) names the obstacle by index and name, and the reason."""
    geom, reason = BAD[name]
    with pytest.raises(GeometryError, match=rf"^obstacle 1 \('{name}'\): .*{reason}") as info:
        PolygonObstacles([box([0, 0], [1, 1]), geom], ["fine", name])
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("name", ["nan", "empty", "line", "z"])
def test_repair_does_not_hide_unrepairable_input(name):
    """repair=True fixes topology only: wrong types, empties, z and NaN still raise."""
    with pytest.raises(GeometryError, match=r"^obstacle 0 "):
        PolygonObstacles([BAD[name][0]], [name], repair=True)


def test_repair_fixes_bowtie_and_reports_it():
    """repair=True turns a bowtie into its two triangles, records and warns about it."""
    with pytest.warns(GeometryWarning, match=r"obstacle 1 \('bowtie'\): Self-intersection"):
        obs = PolygonObstacles([box([5, 5], [6, 6]), BOWTIE], ["fine", "bowtie"], repair=True)
    assert len(obs.repairs) == 1
    assert obs.repairs[0].startswith("obstacle 1 ('bowtie'): Self-intersection[1 1]; repaired")
    g = obs.geoms[1]
    assert g.is_valid and g.geom_type == "MultiPolygon" and g.area == pytest.approx(2.0)
    assert obs.geoms[0] is not None and obs.measures()[0] == 1.0
    np.testing.assert_allclose(obs.signed_distance(np.array([[1.0, 1.0]])), [0.0], atol=1e-12)


def test_repair_keeps_polygonal_parts_or_fails():
    """A collapsed part is dropped on repair; if nothing polygonal remains it is an error."""
    collapsed = shapely.Polygon([(10, 0), (11, 0), (11, 0), (10, 0)])
    with pytest.raises(GeometryError, match=r"^obstacle 0 \('flat'\): .*nothing polygonal remains"):
        PolygonObstacles([collapsed], ["flat"], repair=True)
    mixed = shapely.MultiPolygon([box([0, 0], [1, 1]), collapsed])
    with pytest.warns(GeometryWarning, match="needs at least 3 distinct points"):
        obs = PolygonObstacles([mixed], ["mixed"], repair=True)
    assert obs.geoms[0].geom_type == "Polygon" and obs.measures().tolist() == [1.0]


def test_valid_input_needs_no_repair():
    """Valid obstacles pass through unchanged, with no warning and no repair notes."""
    g = box([0, 0], [1, 1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obs = PolygonObstacles([g], repair=True)
    assert obs.repairs == [] and obs.geoms == (g,) and obs.names == ("obstacle_0",)


def test_constructor_arguments():
    """A bare geometry, a wrong number of names and non-string names are refused."""
    with pytest.raises(GeometryError, match="got a single Polygon; wrap it in a list"):
        PolygonObstacles(box([0, 0], [1, 1]))
    with pytest.raises(ConfigError, match="names: expected 1 names .* got 2"):
        PolygonObstacles([box([0, 0], [1, 1])], ["a", "b"])
    with pytest.raises(ConfigError, match=r"names\[0\]: expected a string, got int"):
        PolygonObstacles([box([0, 0], [1, 1])], [7])
