"""Hypothesis strategies at physical scale, shared by every property test.

Coordinates are drawn in metres from sensible ranges, vertex angles in whole
degrees.  Each backend's strategies live in their own section below.
"""


# ---- swarms (agent states, descriptors)
import math as _math

from hypothesis import strategies as _st


def headings():
    """Headings in whole degrees, returned in radians."""
    return _st.integers(-180, 180).map(lambda deg: _math.radians(deg))


def agent_states(n_agents, lo, hi, *, margin=0.0):
    """``(N, m + 1)`` states with positions in ``[lo + margin, hi - margin]`` (metres, 0.01 m
    steps)."""
    lo = [float(v) + margin for v in lo]
    hi = [float(v) - margin for v in hi]

    def coord(a, b):
        return _st.integers(round(a * 100), round(b * 100)).map(lambda c: c / 100.0)

    agent = _st.tuples(*[coord(a, b) for a, b in zip(lo, hi)], headings())
    return _st.lists(agent, min_size=n_agents, max_size=n_agents)


# ---- 2-D polygons
import numpy as _np
import shapely as _shapely
from hypothesis import strategies as _hyp

_PLANAR_HALF_WIDTH = 50.0  # coordinates in [-50, 50] m


def _centimetres(lo, hi):
    """Floats in ``[lo, hi]`` metres on a 0.01 m lattice."""
    return _hyp.integers(round(lo * 100), round(hi * 100)).map(lambda c: c / 100.0)


@_hyp.composite
def _star(draw, *, max_radius=20.0, min_vertices=3, max_vertices=12, center=None):
    """``(center, ring)``: a star-shaped ring ``(n, 2)`` around ``center``.

    Vertex angles are distinct whole degrees with every gap (wrap-around
    included) in ``[1, 179]`` degrees, so the ring is simple and star-shaped
    with respect to ``center``; radii are in ``[0.5, max_radius]`` m.
    """
    if center is None:
        m = _PLANAR_HALF_WIDTH - max_radius
        center = (draw(_centimetres(-m, m)), draw(_centimetres(-m, m)))
    n = draw(_hyp.integers(min_vertices, max_vertices))
    base = [(i * 360) // n for i in range(n)]
    # jitter small enough that gaps stay in [1, 179] degrees
    jit = min((179 - -(-360 // n)) // 2, ((360 // n) - 1) // 2)
    offset = draw(_hyp.integers(0, 359))
    jitters = draw(_hyp.lists(_hyp.integers(-jit, jit), min_size=n, max_size=n))
    deg = _np.sort([(a + j + offset) % 360 for a, j in zip(base, jitters)])
    radii = _np.array(draw(_hyp.lists(_centimetres(0.5, max_radius), min_size=n, max_size=n)))
    t = _np.radians(deg)
    ring = _np.column_stack([center[0] + radii * _np.cos(t), center[1] + radii * _np.sin(t)])
    return _np.asarray(center, dtype=float), ring


def star_polygons(*, max_radius=20.0):
    """Simple, generally non-convex star-shaped polygons (3 to 12 vertices)."""
    return _star(max_radius=max_radius).map(lambda cr: _shapely.Polygon(cr[1]))


def convex_polygons(*, max_radius=20.0):
    """Convex polygons: hulls of star-shaped vertex sets."""
    return _star(max_radius=max_radius).map(lambda cr: _shapely.Polygon(cr[1]).convex_hull)


@_hyp.composite
def holed_polygons(draw, *, max_radius=20.0):
    """Star-shaped polygons with one hole: the shell scaled by 20..80 % about its centre."""
    center, ring = draw(_star(max_radius=max_radius))
    s = draw(_hyp.integers(20, 80)) / 100.0
    return _shapely.Polygon(ring, [center + s * (ring - center)])


@_hyp.composite
def multipolygons(draw, *, max_radius=10.0):
    """MultiPolygons of 2 or 3 disjoint pieces (star, convex or holed) spaced along x."""
    n = draw(_hyp.integers(2, 3))
    spacing = 2 * max_radius + 1.0
    x0 = draw(_centimetres(-_PLANAR_HALF_WIDTH + max_radius,
                           _PLANAR_HALF_WIDTH - max_radius - (n - 1) * spacing))
    m = _PLANAR_HALF_WIDTH - max_radius
    pieces = []
    for j in range(n):
        center = (x0 + j * spacing, draw(_centimetres(-m, m)))
        _, ring = draw(_star(max_radius=max_radius, center=center))
        kind = draw(_hyp.sampled_from(["star", "convex", "holed"]))
        if kind == "star":
            pieces.append(_shapely.Polygon(ring))
        elif kind == "convex":
            pieces.append(_shapely.Polygon(ring).convex_hull)
        else:
            c = _np.asarray(center)
            pieces.append(_shapely.Polygon(ring, [c + 0.5 * (ring - c)]))
    return _shapely.MultiPolygon(pieces)


def polygons():
    """Any valid planar obstacle: convex, non-convex, holed or multi-part."""
    return _hyp.one_of(convex_polygons(), star_polygons(), holed_polygons(), multipolygons())


def polygon_lists(min_size=1, max_size=3):
    """Lists of obstacles drawn independently (so they often overlap)."""
    return _hyp.lists(polygons(), min_size=min_size, max_size=max_size)


def planar_points(min_size=1, max_size=30):
    """``(N, 2)`` points in ``[-50, 50]^2`` m on a 0.01 m lattice."""
    xy = _hyp.tuples(_centimetres(-_PLANAR_HALF_WIDTH, _PLANAR_HALF_WIDTH),
                    _centimetres(-_PLANAR_HALF_WIDTH, _PLANAR_HALF_WIDTH))
    return _hyp.lists(xy, min_size=min_size, max_size=max_size).map(
        lambda rows: _np.array(rows, dtype=float).reshape(-1, 2)
    )


# ---- rasters
from hypothesis.extra import numpy as _hnp

#: Cell sides of real occupancy maps (SLAM maps are 0.05 m, MovingAI 1 m).
RASTER_RESOLUTIONS = (0.05, 0.1, 0.25, 0.5, 1.0)


@_hyp.composite
def occupancy_grids(draw, max_rows=10, max_cols=10):
    """``(H, W)`` bool occupancy grids, row 0 = top, 1 <= H, W <= 10.

    Densities vary from sparse to nearly full, so isolated cells, corner
    contacts, holes and pinched holes all turn up.
    """
    shape = draw(_hyp.tuples(_hyp.integers(1, max_rows), _hyp.integers(1, max_cols)))
    density = draw(_hyp.sampled_from([0.15, 0.4, 0.6, 0.85]))
    return draw(_hnp.arrays(bool, shape, elements=_hyp.floats(0, 1).map(lambda u: u < density)))


def raster_placements():
    """``(resolution, (x0, y0), yaw)``: a cell side from :data:`RASTER_RESOLUTIONS`,
    an origin in ``[-20, 20]^2`` m on a 0.01 m lattice, and a yaw in whole degrees
    (radians)."""
    origin = _hyp.tuples(_centimetres(-20.0, 20.0), _centimetres(-20.0, 20.0))
    yaw = _hyp.integers(-180, 180).map(lambda deg: _math.radians(deg))
    return _hyp.tuples(_hyp.sampled_from(RASTER_RESOLUTIONS), origin, yaw)


# ---- 3-D meshes
import trimesh as _trimesh

_MESH_HALF_WIDTH = 8.0  # mesh features in [-8, 8] m


def _eighths(lo, hi):
    """Floats in ``[lo, hi]`` metres on a 1/8 m lattice (exact in binary, so
    faces can coincide with grid cell centres)."""
    return _hyp.integers(round(lo * 8), round(hi * 8)).map(lambda c: c / 8.0)


@_hyp.composite
def mesh_boxes(draw):
    """Axis-aligned box meshes, corners on a 1/8 m lattice, sides 0.25 .. 4 m."""
    lo = [draw(_eighths(-_MESH_HALF_WIDTH, _MESH_HALF_WIDTH - 4)) for _ in range(3)]
    size = [draw(_eighths(0.25, 4.0)) for _ in range(3)]
    return _trimesh.creation.box(bounds=_np.array([lo, _np.add(lo, size)]))


@_hyp.composite
def mesh_spheres(draw, *, max_subdivisions=2):
    """Icospheres: centre on a 0.01 m lattice, radius 0.2 .. 3 m, 80 or 320 faces."""
    c = [draw(_centimetres(-_MESH_HALF_WIDTH + 3, _MESH_HALF_WIDTH - 3)) for _ in range(3)]
    r = draw(_centimetres(0.2, 3.0))
    m = _trimesh.creation.icosphere(subdivisions=draw(_hyp.integers(1, max_subdivisions)), radius=r)
    m.apply_translation(c)
    return m


def rigid_transforms():
    """4x4 rigid transforms: whole-degree Euler angles, translation on a 0.01 m lattice."""
    deg = _hyp.integers(-180, 180)
    shift = _centimetres(-4.0, 4.0)

    def build(args):
        (a, b, c), t = args
        T = _trimesh.transformations.euler_matrix(*_np.radians([a, b, c]))
        T[:3, 3] = t
        return T

    return _hyp.tuples(_hyp.tuples(deg, deg, deg), _hyp.tuples(shift, shift, shift)).map(build)


@_hyp.composite
def _l_prism(draw):
    """A non-convex L-shaped prism (12 vertices) centred near the origin."""
    a = draw(_centimetres(1.0, 3.0))
    b = draw(_centimetres(1.0, 3.0))
    t = draw(_centimetres(0.3, 0.9))
    h = draw(_centimetres(0.5, 2.0))
    ring = _np.array([(0, 0), (a, 0), (a, t), (t, t), (t, b), (0, b)], dtype=float)
    n = len(ring)
    vertices = _np.vstack(
        [_np.column_stack([ring, _np.zeros(n)]), _np.column_stack([ring, _np.full(n, h)])]
    )
    # the L is star-shaped from its corner (0, 0): fan-triangulate the caps from it
    top = [(n, n + i, n + i + 1) for i in range(1, n - 1)]
    bottom = [(0, i + 1, i) for i in range(1, n - 1)]
    sides = []
    for i in range(n):
        j = (i + 1) % n
        sides += [(i, j, n + j), (i, n + j, n + i)]
    m = _trimesh.Trimesh(vertices, _np.array(top + bottom + sides), process=False)
    m.apply_translation([-a / 2, -b / 2, -h / 2])
    return m


@_hyp.composite
def transformed_meshes(draw):
    """Boxes, icospheres or non-convex L-prisms under a rigid transform."""
    kind = draw(_hyp.sampled_from(["box", "sphere", "l_prism"]))
    if kind == "box":
        e = [draw(_centimetres(0.3, 3.0)) for _ in range(3)]
        m = _trimesh.creation.box(extents=e)
    elif kind == "sphere":
        m = _trimesh.creation.icosphere(subdivisions=1, radius=draw(_centimetres(0.3, 2.0)))
    else:
        m = draw(_l_prism())
    m.apply_transform(draw(rigid_transforms()))
    return m


def meshes():
    """Any closed test mesh: box, icosphere, or a transformed box/sphere/L-prism."""
    return _hyp.one_of(mesh_boxes(), mesh_spheres(), transformed_meshes())


def mesh_lists(min_size=1, max_size=3):
    """Lists of closed meshes drawn independently (so they may overlap)."""
    return _hyp.lists(meshes(), min_size=min_size, max_size=max_size)


@_hyp.composite
def mesh_placements(draw):
    """``(scale, shift (3,))`` to place a metre-scale test mesh anywhere (issue 15).

    Scale ``10**k`` for whole k in -3 .. 3 (a micro part to a building) and a
    shift of ``10**j`` m, whole j in 0 .. min(6, k + 6), along a whole-degree
    direction: coordinates up to 1e6 m but at most about 1e6 mesh sizes, where
    the nearest point is still representable to 1e-9 of the mesh's size.
    """
    k = draw(_hyp.integers(-3, 3))
    j = draw(_hyp.integers(0, min(6, k + 6)))
    az, el = (_math.radians(draw(_hyp.integers(-a, a))) for a in (180, 89))
    direction = _np.array(
        [_math.cos(el) * _math.cos(az), _math.cos(el) * _math.sin(az), _math.sin(el)]
    )
    return 10.0**k, 10.0**j * direction


def edge_probes(min_size=1, max_size=12):
    """Points next to mesh edges, as ``(edge, t, direction, log_offset)`` arrays of length n.

    ``edge`` in [0, 1) picks an edge (times the edge count), ``t`` in [0, 1]
    the point along it (0.01 steps), ``direction (n, 3)`` a whole-degree unit
    vector and ``log_offset`` in -8 .. -3 (0.25 steps) the distance from the
    edge as ``10**log_offset`` times the mesh's size.
    """
    row = _hyp.tuples(_hyp.integers(0, 999), _hyp.integers(0, 100), _hyp.integers(-180, 180),
                      _hyp.integers(-89, 89), _hyp.integers(-32, -12))

    def build(rows):
        a = _np.array(rows, dtype=float).reshape(-1, 5)
        az, el = _np.radians(a[:, 2]), _np.radians(a[:, 3])
        direction = _np.column_stack(
            [_np.cos(el) * _np.cos(az), _np.cos(el) * _np.sin(az), _np.sin(el)]
        )
        return a[:, 0] / 1000.0, a[:, 1] / 100.0, direction, a[:, 4] / 4.0

    return _hyp.lists(row, min_size=min_size, max_size=max_size).map(build)


def box_fractions(min_size=1, max_size=20):
    """``(N, 3)`` positions as fractions of a bounding box, in [-0.5, 1.5] on a 0.01 lattice.

    Map to metres with ``lo + f * (hi - lo)``; fractions in [0, 1] fall inside
    the box, the rest up to half a box width outside it.
    """
    f = _hyp.integers(-50, 150).map(lambda c: c / 100.0)
    return _hyp.lists(_hyp.tuples(f, f, f), min_size=min_size, max_size=max_size).map(
        lambda rows: _np.array(rows, dtype=float).reshape(-1, 3)
    )


# ---- sensing
from descswarm_geo.descriptors import Gaussian as _Gaussian
from descswarm_geo.descriptors import Sigmoid as _Sigmoid
from descswarm_geo.descriptors import SigmoidFOV as _SigmoidFOV

#: the sensing level the sensing properties use
SENSING_TAU = 0.5


def sensing_descriptors(*, min_range=1.0, max_range=4.0):
    """Descriptors whose sensed set ``{d >= 0.5}`` is a non-empty disk or sector.

    Gaussian (sigma in ``[min_range, max_range] / 1.18`` m, so the disk
    radius ``sigma sqrt(2 ln 2)`` lies in the range), sigmoid (range in
    ``[min_range, max_range]`` m, steepness 3..8 /m) or sigmoid_fov (the
    same, field of view 40..300 whole degrees, angular steepness 6..20 /rad:
    ``k Rs >= 3`` and ``k_t fov / 2 >= 2`` keep the peak above 0.5).
    """
    lo, hi = float(min_range), float(max_range)
    gauss = _centimetres(lo / 1.1774, hi / 1.1774).map(lambda s: _Gaussian(peak=1.0, sigma=s))
    sig = _hyp.tuples(_centimetres(lo, hi), _centimetres(3.0, 8.0)).map(
        lambda a: _Sigmoid(peak=1.0, range=a[0], steepness=a[1]))
    fov = _hyp.tuples(_centimetres(lo, hi), _centimetres(3.0, 8.0), _hyp.integers(40, 300),
                      _centimetres(6.0, 20.0)).map(
        lambda a: _SigmoidFOV(peak=1.0, range=a[0], steepness=a[1], fov=_math.radians(a[2]),
                              angular_steepness=a[3]))
    return _hyp.one_of(gauss, sig, fov)


@_hyp.composite
def agent_walks(draw, *, steps=(3, 12), half_width=_PLANAR_HALF_WIDTH, max_step=3.0):
    """``(T, 3)`` planar states of one agent on a random walk (m, 0.01 m lattice; whole-degree
    headings).

    Starts anywhere in ``[-half_width, half_width]^2``; each step moves by up
    to ``max_step`` m per axis and turns to a fresh whole-degree heading.
    """
    T = draw(_hyp.integers(*steps))
    x = draw(_centimetres(-half_width, half_width))
    y = draw(_centimetres(-half_width, half_width))
    rows = []
    for _ in range(T):
        rows.append((x, y, draw(headings())))
        x = min(half_width, max(-half_width, x + draw(_centimetres(-max_step, max_step))))
        y = min(half_width, max(-half_width, y + draw(_centimetres(-max_step, max_step))))
    return _np.array(rows, dtype=float)


# ---- moving obstacles (poses)
def obstacle_poses(dim):
    """Poses ``(m + 1,)`` of a moving obstacle: a shift on a 0.01 m lattice in [-4, 4] m per
    axis, then a yaw in whole degrees (radians)."""
    shift = _centimetres(-4.0, 4.0)
    yaw = _hyp.integers(-180, 180).map(lambda deg: _math.radians(deg))
    return _hyp.tuples(*([shift] * dim), yaw).map(lambda v: _np.array(v, dtype=float))


@_hyp.composite
def lattice_polygons(draw, *, step=0.25, half_width=12.0):
    """Boxes and L-shapes (optionally with a square hole) whose vertices lie on a ``step``
    lattice, so that cell centres of grids with a matching origin fall on their edges and
    vertices (the ties of a rasterisation rule)."""
    n = round(half_width / step)
    x0, y0 = draw(_hyp.integers(-n, n // 2)) * step, draw(_hyp.integers(-n, n // 2)) * step
    w, h = draw(_hyp.integers(4, n)) * step, draw(_hyp.integers(4, n)) * step
    if draw(_hyp.booleans()):
        ring = [(x0, y0), (x0 + w, y0), (x0 + w, y0 + h), (x0, y0 + h)]
    else:  # an L: the box without its top right quarter
        ring = [(x0, y0), (x0 + w, y0), (x0 + w, y0 + h / 2), (x0 + w / 2, y0 + h / 2),
                (x0 + w / 2, y0 + h), (x0, y0 + h)]
    holes = []
    if draw(_hyp.booleans()):
        a = step * max(1, round(min(w, h) / (8 * step)))
        holes = [[(x0 + a, y0 + a), (x0 + 2 * a, y0 + a), (x0 + 2 * a, y0 + 2 * a),
                  (x0 + a, y0 + 2 * a)]]
    return _shapely.Polygon(ring, holes)
