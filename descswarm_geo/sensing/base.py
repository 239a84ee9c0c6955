r"""Sensor field of view and incremental obstacle detection (Section II-E, Fig. 6).

In the paper an obstacle is unknown until it enters an agent's field of view,
"a threshold present in the agent descriptor function"; only the detected
part then acts on the controller.  This module is that sensor, on the true
geometry of a :class:`~descswarm_geo.geometry.planar.PolygonObstacles` (2-D)
or :class:`~descswarm_geo.geometry.mesh.MeshObstacles` (3-D) set.

Sensed region
-------------
Agent i senses the super-level set ``S_i = {q : d_i(p_i, q) >= tau}`` of its
descriptor, as :meth:`~descswarm_geo.descriptors.Descriptor.level_set` gives
it: a disk (ball) of radius rho for ``gaussian`` and ``sigmoid``, a circular
sector (cone) of radius rho and half-angle a about the heading for
``sigmoid_fov``.

* 2-D: a shapely polygon (:func:`sensed_region`) whose vertices all lie on
  the circle at the absolute angles ``2 pi j / segments`` (a sector adds its
  two edge directions).  Fixed angles make the disks of all agents, at all
  steps, translates (homothets) of one convex polygon, whose boundaries cross
  at most twice, which keeps the unions below small: ten agents with
  different headings hovering together leave 77 vertices instead of 125
  with vertices turned with each heading.
  The polygon is *inscribed*: it lies inside the disk or
  sector and misses at most the circular segments between vertices, a
  Hausdorff error of ``rho (1 - cos(pi / segments))`` (``1.2e-3 rho`` for the
  default 64) and an area error below ``2 pi^2 / (3 segments^2)`` of the disk
  (0.16 %).  For ``sigmoid_fov`` the sector itself is the smallest sector that
  *contains* the exact level set (whose range shrinks towards the edges of
  the field of view, see :meth:`SigmoidFOV.level_set`): the sensor may learn
  a little more than the exact set near the sector's corners.  For the
  descriptor ``range 2, steepness 4, fov 90 deg, angular_steepness 8`` and
  tau = 0.5 the polygon's area exceeds the exact set's by 9 % (3.5 % with
  ``angular_steepness 20``; measured on a 0.5 mm raster), the excess lying
  along the two straight edges of the sector.
* 3-D: an exact test of each point, ``|q - x| <= rho`` and, for a cone, the
  angle between ``q - x`` and ``(cos psi, sin psi, 0)`` at most a
  (:func:`in_sensed_region`); no polygonisation.

Known part
----------
Per obstacle k the sensor keeps the union over time of what has been sensed:

* 2-D: a shapely geometry.  The sensor keeps ``U_k``, the union of the
  sensed regions that met obstacle k, clipped to k's bounding box grown by
  5 % and a grid step, and sets ``K_k = U_k n O_k`` afresh from it after
  every change.  Intersecting the *union of regions* with O_k once, rather
  than merging pieces already cut by O_k, never overlays two copies of O_k's
  boundary that differ by rounding (which made earlier versions sprout
  micro-edges along the boundary at every step).  Every overlay is
  snap-rounded to a grid of ``1e-7`` of the map's scale (:attr:`precision`),
  so K_k is a subset of O_k, never shrinks and lies in the union of what
  was sensed, each to within that precision (tested), and areas to about
  ``precision * perimeter``.  A step is merged in only when some agent sees
  at least ``min_gain`` (default a quarter grid cell) of obstacle area that
  is not yet known; between merges nothing changes, and the controller is
  not rebuilt.
* 3-D: *known faces* and *known voxels*.  For sensing, each mesh is
  subdivided (:func:`trimesh.remesh.subdivide_to_size`) until no edge is
  longer than ``max_edge`` (default: half the smallest sensing range, at
  least one grid step).  A sub-face becomes known when one of its sample
  points lies in a sensed region (and is visible, with occlusion): its three
  vertices, its centroid and its point closest to the agent.  The closest
  point makes the test exact for balls (a triangle meets a ball iff its
  closest point does); for cones a sub-face met only between its samples is
  missed until the agent comes closer.  A *voxel* (cell of the obstacle's
  true mask Q_obs^k, i.e. a cell whose centre lies in the closed obstacle)
  becomes known when its centre lies in a sensed region (and is visible).
  Known faces are reported as indices of the original faces of the obstacle's
  mesh (a face is known when any of its sub-faces is).

The spatial indexes (an STRtree of the obstacles queried with the sensed
polygons in 2-D, k-d trees of sub-face centroids and mask-cell centres in
3-D) make the cost of a step follow what lies near the agents, not the size
of the map.  Obstacles flagged known at the start (``scenario.known``,
per-obstacle ``known: true`` in a map file) are fully known from step 0.

What the controller sees
------------------------
Only known geometry (:meth:`Sensor.known_obstacles`, :meth:`Sensor.known_masks`):

* 2-D: a :class:`PolygonObstacles` of the non-empty known parts, in obstacle
  order; :attr:`Sensor.known_index` maps its rows to true obstacle ids.  The
  nearest points c_i^k lie on the *boundary of the known part*, and that
  boundary includes the **cut edge** where sensing stopped (the arc of a
  sensed disk inside the obstacle).  The cut edge counts as obstacle
  boundary: beyond it the obstacle is unknown, so treating the known part as
  a solid region is the conservative reading.  The cut edge lies inside the
  true obstacle, so an agent outside it is never nearer to the cut edge than
  to the true boundary, and the known part is a subset of the obstacle: the
  distance to the known part is never below the true distance.
* 3-D: a :class:`KnownSurfaces` set whose nearest points lie on the known
  sub-faces (an open surface patch, so its distances are unsigned, >= 0).
  An obstacle enters the set once one of its sub-faces is known.
* masks Q_obs^k = the known cells only (2-D: cells whose centre lies in the
  known part, rasterised exactly as :meth:`PolygonObstacles.masks`; 3-D: the
  known voxels), so the controller zeroes d* only on known obstacle cells
  and the obstacle descriptor of eq. 8 lives only there.  A known part too
  small to hold a cell centre has an empty mask, and then (eq. 10) no
  u_obs, until more of it is seen; the safety guard still keeps agents r
  away from it.

Occlusion
---------
With ``occlusion: true`` the line of sight matters: along every ray from the
agent the sensor sees up to the first point where the ray *leaves* an
obstacle (known or unknown -- the sensor cannot see through walls).  So the
near side of the first obstacle along a ray is seen, together with the part
of it the ray crosses (as without occlusion, where the whole of
``S_i n O_k`` becomes known), but nothing behind it: another obstacle, or a
part of the same non-convex obstacle, hidden behind it stays unknown.

* 2-D: a ray-casting visibility polygon (:func:`visibility_polygon`) of
  ``rays`` rays per full turn (default 720, 0.5 deg) cast against the
  oriented edges of the obstacles that meet the sensed region (an STRtree of
  edges; a ray inside the star-shaped region only meets those) and against
  the region's own boundary, so the star polygon through the stops *is* the
  visible part of the region.  A ray leaves an obstacle where it crosses an
  edge with the obstacle's interior on its left (exteriors
  counter-clockwise, holes clockwise), so no parity bookkeeping is needed
  and an agent inside an obstacle (never expected) sees nothing beyond its
  boundary.  Between two rays the polygon follows a chord: at distance rho
  from the agent the angular error is ``rho * 2 pi / rays`` (4.4 cm at
  5 m), which is how far a silhouette edge may be misplaced; runs of rays
  stopping on one edge keep only their end points.
* 3-D: the segment from the agent to each sample point (sub-face samples,
  voxel centres) is cast with trimesh's ray intersector (Embree when
  installed) against all obstacle triangles; the point is hidden when the
  ray leaves a triangle (outward normal along the ray) before reaching it,
  with a tolerance of ``1e-4`` of the ray length plus ``1e-6`` of the scene
  size for Embree's single precision.

Safety
------
The simulation's guard keeps agents r away from *known* obstacles and caps
every step at r.  If every agent's sensed region contains the disk (ball)
of radius 2r about it -- omnidirectional descriptors with
``rho cos(pi / segments) > 2 r``, no occlusion -- then every point within r
of the next state is already known at the current one (up to the
``min_gain`` lag, a sliver far thinner than r), so no recorded state comes
within r of any obstacle, known or not (tested, and checked by the Fig. 6
example).  With a field of view or occlusion an agent can
step towards geometry it has not seen; the true-collision metrics
(``collisions``, ``min_obstacle_distance``) always use the true obstacles.

Fractions
---------
:meth:`Sensor.fractions` is the known fraction of each obstacle: known area
over true area in 2-D; in 3-D known voxels over mask voxels (a volume
fraction on the grid), or, for an obstacle too small to hold a cell centre,
known sub-face area over surface area.  Fractions never decrease.

Examples
--------
>>> import numpy as np
>>> from descswarm_geo import Grid
>>> from descswarm_geo.descriptors import Sigmoid
>>> from descswarm_geo.geometry.planar import PolygonObstacles, box
>>> obs = PolygonObstacles([box([2, -1], [4, 1]), box([10, -1], [12, 1])], ["near", "far"])
>>> sensor = PlanarSensor(obs, Grid.from_bounds([[-5, -5], [15, 5]], 0.25), [Sigmoid(range=3.0)],
...                       threshold=0.5, states=np.array([[0.0, 0.0, 0.0]]))
>>> sensor.fractions().round(3).tolist(), sensor.known_obstacles().names
([0.471, 0.0], ('near',))
>>> sensor.update(np.array([[7.5, 0.0, 0.0]]))
True
>>> sensor.fractions().round(3).tolist(), sensor.first_seen.tolist()
([0.471, 0.221], [0, 1])
"""

from __future__ import annotations

import math
import time
import warnings
from abc import ABC, abstractmethod

import numpy as np

from ..errors import ConfigError, GeometryError
from ..geometry.base import NearestPoints, ObstacleSet, empty_nearest

__all__ = [
    "KnownSurfaces",
    "MeshSensor",
    "PlanarSensor",
    "Sensor",
    "in_sensed_region",
    "known_parts",
    "make_sensor",
    "sensed_region",
    "visibility_polygon",
]

#: an update must grow a known area by more than this fraction of the obstacle's area
_AREA_GROWTH = 1e-10
#: snap-rounding precision of the 2-D overlays, relative to the map's scale
_PRECISION = 1e-7
#: golden-ratio offset of the first ray (in ray spacings), so rays avoid "nice"
#: angles through polygon vertices at round coordinates
_RAY_OFFSET = 0.3819660112501051
#: rays x edges per vectorised block in the 2-D ray cast
_CAST_BLOCK = 1 << 20


# ----------------------------------------------------------------- helpers
def _check_threshold(tau) -> float:
    try:
        t = float(tau)
    except (TypeError, ValueError):
        raise ConfigError(f"sensing.threshold: expected a number > 0, got {tau!r}") from None
    if not (math.isfinite(t) and t > 0):
        raise ConfigError(f"sensing.threshold: must be > 0 and finite, got {tau!r}")
    return t


def _check_count(name, value, least):
    if isinstance(value, bool) or int(value) != value or value < least:
        raise ConfigError(f"{name}: must be an integer >= {least}, got {value!r}")
    return int(value)


def _level_sets(descriptors, tau):
    sets = [d.level_set(tau) for d in descriptors]
    for i, ls in enumerate(sets):
        if not math.isfinite(ls.radius):
            raise ConfigError(
                f"agents[{i}]: the level set of tau = {tau:g} is unbounded; choose tau > 0"
            )
    if sets and all(ls.empty for ls in sets):
        peak = max(d.peak for d in descriptors)
        raise ConfigError(
            f"sensing.threshold: tau = {tau:g} is at or above what every agent's descriptor reaches "
            f"(largest peak {peak:g}), so no agent senses anything; choose tau below the peak"
        )
    return sets


def _states(states, n_agents, m):
    p = np.asarray(states, dtype=float)
    if p.shape != (n_agents, m + 1):
        raise ConfigError(f"states: expected shape ({n_agents}, {m + 1}), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ConfigError("states: must be finite")
    return p


def _known_flags(known, K):
    if known is None:
        return np.zeros(K, dtype=bool)
    flags = np.asarray(known, dtype=bool).reshape(-1)
    if flags.shape != (K,):
        raise ConfigError(f"known: expected {K} flags (one per obstacle), got {flags.shape[0]}")
    return flags


def in_sensed_region(level_set, state, points) -> np.ndarray:
    """Whether points lie in an agent's sensed region (exact, 2-D and 3-D).

    Parameters
    ----------
    level_set : LevelSet
        ``descriptor.level_set(tau)``: range rho and half-angle a.
    state : ndarray of shape (m + 1,)
        Agent state, position then heading (radians); in 3-D the heading
        direction is ``(cos psi, sin psi, 0)``.
    points : ndarray of shape (W, m)
        Query points.

    Returns
    -------
    ndarray of shape (W,), bool
        ``|q - x| <= rho`` and, when ``a < pi``, the angle between ``q - x``
        and the heading at most a (the agent's own position counts as
        inside a non-empty region).

    Examples
    --------
    >>> from descswarm_geo.descriptors import LevelSet
    >>> cone = LevelSet(2.0, math.radians(30))
    >>> pts = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [3.0, 0.0, 0.0]])
    >>> in_sensed_region(cone, np.array([0.0, 0.0, 0.0, 0.0]), pts).tolist()
    [True, False, False]
    """
    points = np.asarray(points, dtype=float)
    state = np.asarray(state, dtype=float)
    m = points.shape[1] if points.ndim == 2 else state.shape[0] - 1
    if points.size == 0:
        return np.zeros(0, dtype=bool)
    if level_set.empty:
        return np.zeros(points.shape[0], dtype=bool)
    delta = points - state[:m]
    rho = np.sqrt(np.einsum("ij,ij->i", delta, delta))
    inside = rho <= level_set.radius
    if level_set.half_angle < math.pi:
        psi = state[m]
        hdir = np.zeros(m)
        hdir[0], hdir[1] = math.cos(psi), math.sin(psi)
        with np.errstate(invalid="ignore", divide="ignore"):
            c = np.where(rho > 0, (delta @ hdir) / np.where(rho > 0, rho, 1.0), 1.0)
        inside &= np.arccos(np.clip(c, -1.0, 1.0)) <= level_set.half_angle
    return inside


def _arc_angles(theta, half_angle, count):
    """Angles of an arc ``theta +- half_angle``: both ends plus every multiple of ``2 pi / count`` between.

    The vertices sit at the same absolute angles whatever the heading, so the
    arcs of two agents (or of one agent at two steps) share their vertex
    directions (see the module docstring).  A full turn is the ``count``
    multiples themselves.
    """
    step = 2.0 * math.pi / count
    if half_angle >= math.pi:
        return step * np.arange(count)
    lo, hi = theta - half_angle, theta + half_angle
    k = np.arange(math.ceil(lo / step), math.floor(hi / step) + 1)
    mid = step * k
    mid = mid[(mid - lo > 1e-9 * step) & (hi - mid > 1e-9 * step)]
    if mid.size == 0:
        mid = np.array([theta])
    return np.concatenate([[lo], mid, [hi]])


def _region_coords(level_set, x, y, theta, segments):
    """Ring ``(V, 2)`` of the inscribed polygon of a disk or sector."""
    r, h = level_set.radius, level_set.half_angle
    t = _arc_angles(theta, h, segments)
    ring = np.column_stack([x + r * np.cos(t), y + r * np.sin(t)])
    return ring if h >= math.pi else np.vstack([[x, y], ring])


def sensed_region(descriptor, state, threshold, *, segments: int = 64):
    """The 2-D sensed region ``{q : d(p, q) >= tau}`` as an inscribed polygon.

    Parameters
    ----------
    descriptor : Descriptor
        The agent's descriptor.
    state : ndarray of shape (3,)
        ``(x, y, theta)``, heading in radians.
    threshold : float
        tau > 0.
    segments : int, optional
        Vertices on a full circle (>= 8, default 64), at the absolute angles
        ``2 pi j / segments`` whatever the heading; a sector's arc has its two
        end points and the multiples of ``2 pi / segments`` between them.

    Returns
    -------
    shapely.Polygon
        Disk (gaussian, sigmoid) or sector about the heading (sigmoid_fov),
        every vertex on the circle of radius rho, so the polygon lies inside
        the disk or sector; empty when the level set is.  Hausdorff error
        ``rho (1 - cos(pi / segments))``.

    Examples
    --------
    >>> from descswarm_geo.descriptors import Sigmoid, SigmoidFOV
    >>> disk = sensed_region(Sigmoid(range=2.0), np.array([0.0, 0.0, 0.0]), 0.5)
    >>> round(disk.area / (math.pi * 4.0), 4)
    0.9984
    >>> fov = SigmoidFOV(range=2.0, fov=math.radians(90), angular_steepness=8.0)
    >>> sector = sensed_region(fov, np.array([0.0, 0.0, math.pi / 2]), 0.5)
    >>> round(math.degrees(fov.level_set(0.5).half_angle)), round(sector.area, 2)
    (45, 3.13)
    """
    import shapely

    tau = _check_threshold(threshold)
    segments = _check_count("segments", segments, 8)
    s = np.asarray(state, dtype=float)
    if s.shape != (3,) or not np.all(np.isfinite(s)):
        raise ConfigError(f"state: expected 3 finite numbers (x, y, theta), got {s.tolist()}")
    ls = descriptor.level_set(tau)
    if ls.empty:
        return shapely.Polygon()
    if not math.isfinite(ls.radius):
        raise ConfigError(f"threshold: the level set of tau = {tau:g} is unbounded")
    return shapely.Polygon(_region_coords(ls, s[0], s[1], s[2], segments))


def _oriented_segments(geoms):
    """Edges ``(S, 2)`` start and ``(S, 2)`` vector, owner ``(S,)``, interior on the left."""
    import shapely

    geoms = np.asarray(list(geoms), dtype=object).reshape(-1)
    if geoms.size == 0:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype=np.intp)
    polys, owner = shapely.get_parts(geoms, return_index=True)
    if hasattr(shapely, "orient_polygons"):  # shapely >= 2.1
        polys = shapely.orient_polygons(polys, exterior_cw=False)
    else:  # pragma: no cover - shapely 2.0
        from shapely.geometry.polygon import orient

        polys = np.array([orient(p, 1.0) for p in polys], dtype=object)
    rings, ring_owner = shapely.get_rings(polys, return_index=True)
    coords, idx = shapely.get_coordinates(rings, return_index=True)
    same = idx[1:] == idx[:-1]  # consecutive vertices of one ring (rings are closed)
    start = coords[:-1][same]
    vec = coords[1:][same] - start
    seg_owner = owner[ring_owner[idx[:-1][same]]]
    keep = np.any(vec != 0, axis=1)
    return start[keep], vec[keep], seg_owner[keep].astype(np.intp)


def _ray_angles(theta, half_angle, rays):
    """Ray angles and whether they make a full turn (offset off "nice" angles when they do)."""
    if half_angle >= math.pi:
        return 2.0 * math.pi / rays * (_RAY_OFFSET + np.arange(rays)), True
    return _arc_angles(theta, half_angle, rays), False


def _cast(origin, angles, start, vec, radius):
    """Where each ray first leaves an obstacle.

    Returns
    -------
    t : ndarray of shape (R,)
        Distance along each ray, at most ``radius``.
    line : ndarray of shape (R,), int
        Index of the edge the ray stops on, -1 where it reaches ``radius``.
    """
    R = angles.shape[0]
    t_vis = np.full(R, float(radius))
    line = np.full(R, -1, dtype=np.intp)
    if start.shape[0] == 0:
        return t_vis, line
    d = np.column_stack([np.cos(angles), np.sin(angles)])
    rel = start - origin  # (S, 2)
    cross_rel_e = rel[:, 0] * vec[:, 1] - rel[:, 1] * vec[:, 0]  # (S,)
    block = max(1, _CAST_BLOCK // start.shape[0])
    for s in range(0, R, block):
        dd = d[s : s + block]
        denom = dd[:, :1] * vec[None, :, 1] - dd[:, 1:] * vec[None, :, 0]  # cross(d, e), (R, S)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = cross_rel_e[None, :] / denom
            u = (rel[None, :, 0] * dd[:, 1:] - rel[None, :, 1] * dd[:, :1]) / denom
        # cross(d, e) > 0: the interior (left of e) is behind the ray, so it exits
        hit = (denom > 0) & (u >= 0.0) & (u <= 1.0) & (t >= 0.0)
        t = np.where(hit, t, np.inf)
        j = np.argmin(t, axis=1)
        tj = t[np.arange(t.shape[0]), j]
        closer = tj < t_vis[s : s + block]
        t_vis[s : s + block] = np.where(closer, tj, t_vis[s : s + block])
        line[s : s + block] = np.where(closer, j, -1)
    return t_vis, line


def _region_exit(ring, origin, angles, level_set, theta, segments):
    """Where rays from the agent leave its own sensed polygon ``ring`` (from :func:`_region_coords`).

    Returns the distances ``(R,)`` and the index ``(R,)`` of the ring edge
    each ray leaves through (arc edges in angle order).
    """
    if level_set.half_angle >= math.pi:
        arc = ring
        a = np.mod(angles, 2.0 * math.pi)
        edge = np.minimum((a / (2.0 * math.pi / segments)).astype(np.intp), segments - 1)
    else:
        arc = ring[1:]
        vertex_angles = _arc_angles(theta, level_set.half_angle, segments)
        edge = np.clip(
            np.searchsorted(vertex_angles, angles, side="right") - 1, 0, arc.shape[0] - 2
        )
    a0 = arc[edge]
    e = arc[(edge + 1) % arc.shape[0]] - a0
    d = np.column_stack([np.cos(angles), np.sin(angles)])
    rel = a0 - origin
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rel[:, 0] * e[:, 1] - rel[:, 1] * e[:, 0]) / (d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0])
    t = np.where(np.isfinite(t) & (t >= 0), np.minimum(t, level_set.radius), level_set.radius)
    return t, edge


def _star_polygon(origin, angles, t, line, full):
    """Polygon through the ray end points; interior points of runs on one edge are dropped (collinear)."""
    import shapely

    pts = origin + t[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    if full:
        prev, nxt = np.roll(line, 1), np.roll(line, -1)
    else:
        prev = np.concatenate([[-2], line[:-1]])
        nxt = np.concatenate([line[1:], [-2]])
    keep = (line < 0) | (prev != line) | (nxt != line)
    pts = pts[keep]
    ring = pts if full else np.vstack([origin, pts])
    if ring.shape[0] < 3:
        return shapely.Polygon()
    poly = shapely.Polygon(ring)
    if not poly.is_valid:
        poly = _polygonal(shapely.make_valid(poly))
        if poly is None:
            poly = shapely.Polygon()
    return poly


def visibility_polygon(
    obstacles, origin, radius, *, heading=0.0, half_angle=math.pi, rays: int = 720
):
    """Ray-casting visibility polygon of a point among planar obstacles.

    Parameters
    ----------
    obstacles : PolygonObstacles or sequence of shapely Polygon / MultiPolygon
        The occluders (known or not: walls are opaque either way).
    origin : array_like of shape (2,)
        The viewpoint.
    radius : float
        Ray length (the sensing range), > 0.
    heading, half_angle : float, optional
        Restrict the rays to the sector ``heading +- half_angle`` (radians);
        the default ``half_angle = pi`` casts a full turn.
    rays : int, optional
        Rays per full turn (default 720, i.e. 0.5 deg); a sector gets its
        share, endpoints included.

    Returns
    -------
    shapely.Polygon
        The star-shaped polygon through the end points of the rays (and the
        origin, for a sector).  Each ray runs until it first *leaves* an
        obstacle, crossing an edge with the obstacle's interior on its left,
        or until ``radius``: the near part of the first obstacle along a ray
        is visible, anything behind it is not.  Between rays the boundary is
        a chord (angular error ``radius * 2 pi / rays``).

    Examples
    --------
    >>> from descswarm_geo.geometry.planar import box
    >>> wall, hidden = box([2, -3], [3, 3]), box([5, -1], [6, 1])
    >>> vis = visibility_polygon([wall, hidden], [0.0, 0.0], 8.0)
    >>> round(vis.intersection(wall).area, 1), vis.intersection(hidden).area
    (6.0, 0.0)
    """
    import shapely

    o = np.asarray(origin, dtype=float).reshape(-1)
    if o.shape != (2,) or not np.all(np.isfinite(o)):
        raise ConfigError(f"origin: expected 2 finite numbers, got {np.asarray(origin).tolist()}")
    r = float(radius)
    if not (math.isfinite(r) and r > 0):
        raise ConfigError(f"radius: must be > 0 and finite, got {radius!r}")
    rays = _check_count("rays", rays, 8)
    geoms = getattr(obstacles, "geoms", obstacles)
    geoms = [g for g in geoms if g is not None and not shapely.is_empty(g)]
    start, vec, _ = _oriented_segments(geoms)
    angles, full = _ray_angles(float(heading), float(half_angle), rays)
    t, line = _cast(o, angles, start, vec, r)
    return _star_polygon(o, angles, t, line, full)


def _polygonal(geom):
    """The polygonal part of a geometry (Polygon or MultiPolygon), or None if it has no area."""
    import shapely

    if geom is None or shapely.is_empty(geom):
        return None
    t = geom.geom_type
    if t == "Polygon":
        return geom if geom.area > 0 else None
    if t == "MultiPolygon":
        return geom if geom.area > 0 else None
    if t == "GeometryCollection":
        parts = [p for p in shapely.get_parts(geom) if p.geom_type in ("Polygon", "MultiPolygon")]
        polys = []
        for p in parts:
            polys.extend(shapely.get_parts(p))
        polys = [p for p in polys if p.area > 0]
        if not polys:
            return None
        return polys[0] if len(polys) == 1 else shapely.MultiPolygon(polys)
    return None


def _raster(geom, grid) -> np.ndarray:
    """Flat indices of the cells whose centre lies in ``geom``: one row of :meth:`PolygonObstacles.masks`."""
    import shapely

    b = np.asarray(shapely.bounds(geom), dtype=float).reshape(2, 2)
    pad = 1e-6 * grid.step  # as PolygonObstacles.masks: centres on a bbox edge survive rounding
    win = grid.box(*grid.index_range(b[0] - pad, b[1] + pad))
    if win.size == 0:
        return np.zeros(0, dtype=np.int64)
    hit = shapely.intersects_xy(geom, win.points[:, 0], win.points[:, 1])
    return win.index[hit].astype(np.int64)


def _mapping(geom):
    if geom is None:
        return None
    from shapely.geometry import mapping

    return mapping(geom)


def known_parts(known_geometry):
    """The known part of each obstacle from :meth:`Sensor.known_geometry` (e.g. ``known.json``).

    Parameters
    ----------
    known_geometry : dict
        As written to ``known.json``.

    Returns
    -------
    list, length K
        2-D: a shapely geometry per obstacle, or None where nothing is known
        (what :class:`~descswarm_geo.plotting.MissionView` takes as
        ``known``).  3-D: per obstacle an ``(F_k,)`` int array of the known
        face indices of its mesh.

    Examples
    --------
    >>> from descswarm_geo.geometry.planar import PolygonObstacles, box
    >>> from descswarm_geo.descriptors import Sigmoid
    >>> from descswarm_geo import Grid
    >>> s = PlanarSensor(PolygonObstacles([box([1, -1], [3, 1])]), Grid.from_bounds([[-4, -4], [4, 4]], 0.5),
    ...                  [Sigmoid(range=2.0)], threshold=0.5, states=np.zeros((1, 3)))
    >>> [round(g.area, 2) for g in known_parts(s.known_geometry())]
    [1.82]
    """
    if known_geometry.get("dim", 2) == 2:
        from shapely.geometry import shape

        return [None if g is None else shape(g) for g in known_geometry["parts"]]
    return [np.asarray(e.get("faces", []), dtype=np.int64) for e in known_geometry["obstacles"]]


# ------------------------------------------------------------------ sensors
class Sensor(ABC):
    """What :class:`~descswarm_geo.simulation.Simulation` drives (see the module docstring).

    Attributes
    ----------
    step : int
        Number of :meth:`update` calls so far; the initial sensing is step 0,
        so it is the index of the recorded state the known geometry belongs to.
    first_seen : ndarray of shape (K,), int
        Step at which something of each obstacle first became known (0 for
        obstacles known from the start), -1 if never.
    sensing_time : float
        Seconds spent in sensing so far.
    """

    dim: int

    def __init__(self, obstacles, grid, descriptors, *, threshold, occlusion, known, history):
        if grid.dim != self.dim:
            raise ConfigError(
                f"grid: a {self.dim}-D sensor needs a {self.dim}-D grid, got {grid.dim}-D"
            )
        if obstacles is not None and getattr(obstacles, "dim", self.dim) != self.dim:
            raise ConfigError(
                f"obstacles: a {self.dim}-D sensor needs {self.dim}-D obstacles, got {obstacles.dim}-D"
            )
        self.obstacles = obstacles
        self.grid = grid
        self.descriptors = list(descriptors)
        self.threshold = _check_threshold(threshold)
        self.occlusion = bool(occlusion)
        self.level_sets = _level_sets(self.descriptors, self.threshold)
        self.K = 0 if obstacles is None else len(obstacles)
        self.initially_known = _known_flags(known, self.K)
        self.step = 0
        self.first_seen = np.where(self.initially_known, 0, -1).astype(np.int64)
        self.sensing_time = 0.0
        self._fractions = np.where(self.initially_known, 1.0, 0.0)
        self.history = [] if history else None
        self._known_set = None
        self._known_rows = None
        self._known_index = np.zeros(0, dtype=np.intp)

    # ----------------------------------------------------------- interface
    @property
    def known_index(self) -> np.ndarray:
        """True obstacle id of each row of :meth:`known_obstacles`, ``(J,)``."""
        self.known_obstacles()
        return self._known_index.copy()

    def update(self, states) -> bool:
        """Sense at new states; True when the known geometry changed.

        Parameters
        ----------
        states : ndarray of shape (N, m + 1)
            Agent states, position then heading (radians).

        Returns
        -------
        bool
            True when some obstacle's known part grew (then
            :meth:`known_obstacles` and :meth:`known_masks` give the new
            set).  Advances :attr:`step` by one: the simulation calls it once
            per step, after moving the agents.
        """
        self.step += 1
        return self._sense(states)

    def _sense(self, states) -> bool:
        t0 = time.perf_counter()
        p = _states(states, len(self.descriptors), self.dim)
        changed = np.zeros(self.K, dtype=bool)
        if self.K:
            changed = self._sense_all(p)
        if np.any(changed):
            new = changed & (self.first_seen < 0) & (self._measure_known() > 0)
            self.first_seen[new] = self.step
            self._fractions = np.maximum(self._fractions, self._compute_fractions())
            self._known_set = None
            self._known_rows = None
            if self.history is not None:
                self._record(np.flatnonzero(changed))
        self.sensing_time += time.perf_counter() - t0
        return bool(np.any(changed))

    def fractions(self) -> np.ndarray:
        """Known fraction of each obstacle, ``(K,)`` in [0, 1], never decreasing."""
        return self._fractions.copy()

    def detected_fraction(self) -> float:
        """Known measure over true measure, all obstacles together (area / volume weighted)."""
        w = self._weights()
        total = float(np.sum(w))
        return float(np.sum(w * self._fractions) / total) if total > 0 else 0.0

    def metrics(self, result) -> dict:
        """Detection metrics merged into ``metrics.json``.

        Parameters
        ----------
        result : Result or None
            The finished run; its ``detected`` record, when present, gives
            the fractions of the last recorded state (and steps beyond it
            are not reported as seen).

        Returns
        -------
        dict
            ``detected_fraction`` (overall, weighted by area in 2-D and mask
            volume in 3-D), ``detected_fraction_per_obstacle`` and
            ``first_seen_step`` (per obstacle, None if never seen; 0 for
            obstacles known from the start), ``known_at_start``,
            ``sensing_time_s``.
        """
        frac = self._fractions
        T = None
        if (
            result is not None
            and getattr(result, "detected", None) is not None
            and len(result.detected)
        ):
            frac = np.asarray(result.detected[-1], dtype=float)
            T = int(result.detected.shape[0])
        w = self._weights()
        total = float(np.sum(w))
        seen = [None if (s < 0 or (T is not None and s >= T)) else int(s) for s in self.first_seen]
        return {
            "detected_fraction": float(np.sum(w * frac) / total) if total > 0 else 0.0,
            "detected_fraction_per_obstacle": [float(f) for f in frac],
            "first_seen_step": seen,
            "known_at_start": [bool(k) for k in self.initially_known],
            "sensing_time_s": float(self.sensing_time),
        }

    @abstractmethod
    def known_obstacles(self) -> ObstacleSet:
        """The known geometry as an obstacle set (rows: :attr:`known_index`)."""

    @abstractmethod
    def known_masks(self):
        """``scipy.sparse.csr_array (J, G)`` masks of the known cells, rows as :meth:`known_obstacles`."""

    @abstractmethod
    def known_geometry(self) -> dict:
        """JSON-serialisable description of what is known (``known.json``)."""

    # ------------------------------------------------------------ backend
    @abstractmethod
    def _sense_all(self, p) -> np.ndarray:
        """Sense at states ``p``; returns ``(K,)`` bool: which obstacles changed."""

    @abstractmethod
    def _measure_known(self) -> np.ndarray:
        """``(K,)`` measure of what is known of each obstacle (> 0 once seen)."""

    @abstractmethod
    def _compute_fractions(self) -> np.ndarray:
        """``(K,)`` known fraction from the current state."""

    @abstractmethod
    def _weights(self) -> np.ndarray:
        """``(K,)`` weights of the overall detected fraction."""

    @abstractmethod
    def _record(self, changed):
        """Append the changed obstacles' known state to :attr:`history`."""

    def _entry(self, k):
        seen = int(self.first_seen[k])
        return {
            "index": int(k),
            "name": self.obstacles.names[k],
            "fraction": float(self._fractions[k]),
            "first_seen_step": None if seen < 0 else seen,
            "known_at_start": bool(self.initially_known[k]),
        }


class PlanarSensor(Sensor):
    """Incremental detection of :class:`PolygonObstacles` (2-D).

    Parameters
    ----------
    obstacles : PolygonObstacles
        The true obstacles.
    grid : Grid
        The 2-D grid the controller works on (for the known masks).
    descriptors : sequence of Descriptor, length N
        One per agent.
    threshold : float
        tau > 0 of the super-level sets.
    occlusion : bool, optional
        Clip each sensed region to the agent's visibility polygon.
    known : array_like of bool, shape (K,), optional
        Obstacles known from the start.
    segments : int, optional
        Vertices of a full sensed disk (default 64).
    rays : int, optional
        Visibility rays per full turn with occlusion (default 720).
    min_gain : float, optional
        Area a step must add to an obstacle's known part before it is merged
        in (default a quarter of a grid cell, ``dV / 4``).  Sensing is
        sampled at the steps anyway; this keeps agents that hover near an
        obstacle from adding a sliver, and a few vertices, at every step.
        Until merged, a sliver is sensed again at the next step, so the known
        part misses less than ``min_gain`` of what is in view; a sliver that
        leaves the view before the gain reaches ``min_gain`` is not merged,
        so a full lawnmower sweep can leave about ``min_gain`` per obstacle
        part unknown (the tests allow ``2 min_gain``).
    states : ndarray of shape (N, 3), optional
        Initial states, sensed as step 0.
    history : bool, optional
        Keep every change in :attr:`history` as ``(step, k, geometry)``, for
        :meth:`known_at` (off by default: it keeps every intermediate
        geometry).

    Examples
    --------
    >>> from descswarm_geo import Grid
    >>> from descswarm_geo.descriptors import Gaussian
    >>> from descswarm_geo.geometry.planar import PolygonObstacles, box
    >>> obs = PolygonObstacles([box([1, 1], [2, 2])])
    >>> s = PlanarSensor(obs, Grid.from_bounds([[0, 0], [4, 4]], 0.5), [Gaussian(sigma=1.0)],
    ...                  threshold=0.5, states=np.array([[0.0, 0.0, 0.0]]))
    >>> len(s.known_obstacles()), s.fractions().tolist()
    (0, [0.0])
    >>> s.update(np.array([[1.5, 0.5, 0.0]])), s.known_index.tolist()
    (True, [0])
    """

    dim = 2

    def __init__(
        self,
        obstacles,
        grid,
        descriptors,
        *,
        threshold,
        occlusion=False,
        known=None,
        segments=64,
        rays=720,
        min_gain=None,
        states=None,
        history=False,
    ):
        import shapely

        super().__init__(
            obstacles,
            grid,
            descriptors,
            threshold=threshold,
            occlusion=occlusion,
            known=known,
            history=history,
        )
        self.segments = _check_count("segments", segments, 8)
        self.rays = _check_count("rays", rays, 8)
        self.min_gain = 0.25 * grid.dV if min_gain is None else float(min_gain)
        scale = max(1.0, float(np.max(np.abs(grid.bounds))))
        if self.K:
            scale = max(scale, float(np.max(np.abs(obstacles.bounds()))))
        #: snap-rounding grid of every overlay (see the module docstring)
        self.precision = _PRECISION * scale
        if not (math.isfinite(self.min_gain) and self.min_gain >= 0):
            raise ConfigError(f"min_gain: must be >= 0, got {min_gain!r}")
        K = self.K
        self._geoms = np.array(list(obstacles.geoms) if K else [], dtype=object).reshape(-1)
        self._area = shapely.area(self._geoms).astype(float).reshape(-1) if K else np.zeros(0)
        self._tree = shapely.STRtree(self._geoms)
        self._known = [g if f else None for g, f in zip(self._geoms, self.initially_known)]
        # the union of the sensed regions near each obstacle, clipped to its box
        # grown by 5 % (so that box and obstacle edges never nearly coincide)
        self._swept = [None] * K
        b = obstacles.bounds() if K else np.zeros((0, 2, 2))
        pad = (
            0.05 * (b[:, 1] - b[:, 0]).max(axis=1, initial=0.0)[:, None] + grid.step.max()
            if K
            else 0.0
        )
        self._boxes = (
            shapely.box(
                b[:, 0, 0] - pad[:, 0],
                b[:, 0, 1] - pad[:, 0],
                b[:, 1, 0] + pad[:, 0],
                b[:, 1, 1] + pad[:, 0],
            )
            if K
            else np.zeros(0, object)
        )
        self._area_known = np.where(self.initially_known, self._area, 0.0)
        self._rows = [None] * K  # cached mask column indices of the known parts
        if self.occlusion and K:
            start, vec, _ = _oriented_segments(self._geoms)
            self._seg_start, self._seg_vec = start, vec
            self._seg_tree = shapely.STRtree(
                shapely.linestrings(np.stack([start, start + vec], axis=1))
            )
        if self.history is not None:
            self.history.extend(
                (0, k, self._known[k]) for k in np.flatnonzero(self.initially_known)
            )
        if states is not None:
            self._sense(states)

    # -------------------------------------------------------------- sensing
    def sensed_regions(self, states) -> np.ndarray:
        """``(N,)`` shapely polygons: each agent's sensed region (occlusion applied)."""
        import shapely

        p = _states(states, len(self.descriptors), 2)
        out = np.empty(p.shape[0], dtype=object)
        for i, (ls, s) in enumerate(zip(self.level_sets, p)):
            if ls.empty:
                out[i] = shapely.Polygon()
                continue
            ring = _region_coords(ls, s[0], s[1], s[2], self.segments)
            region = shapely.Polygon(ring)
            if self.occlusion and self.K:
                near = self._seg_tree.query(region, predicate="intersects")
                if near.size:
                    # each ray stops where it first leaves an obstacle or the
                    # region; the star polygon through the stops is the visible
                    # part of the region
                    angles, full = _ray_angles(s[2], ls.half_angle, self.rays)
                    o = s[:2]
                    t, line = _cast(
                        o, angles, self._seg_start[near], self._seg_vec[near], 2.0 * ls.radius
                    )
                    t_r, line_r = _region_exit(ring, o, angles, ls, s[2], self.segments)
                    own = t_r <= t
                    t = np.where(own, t_r, t)
                    line = np.where(own, near.size + line_r, line)
                    region = _star_polygon(o, angles, t, line, full)
            out[i] = region
        return out

    def _sense_all(self, p):
        import shapely

        K = self.K
        q = self.precision
        changed = np.zeros(K, dtype=bool)
        regions = self.sensed_regions(p)
        live = np.flatnonzero(~shapely.is_empty(regions))
        if live.size == 0:
            return changed
        agent, obst = self._tree.query(regions[live], predicate="intersects")
        if agent.size == 0:
            return changed
        agent = live[agent]
        # obstacles already fully known (their true geometry) cannot grow
        todo = np.array([self._known[k] is not self._geoms[k] for k in obst], dtype=bool)
        agent, obst = agent[todo], obst[todo]
        if agent.size == 0:
            return changed
        # new obstacle area in view, per pair: |S_i n O_k| - |S_i n K_k| (K_k is a
        # subset of O_k).  Plain floating-point overlays: neither pair of
        # operands has nearly coincident edges, and nothing here is stored.
        gain = shapely.area(shapely.intersection(regions[agent], self._geoms[obst]))
        known = np.array([self._known[k] for k in obst], dtype=object)
        has = np.array([g is not None for g in known], dtype=bool)
        if np.any(has):
            gain[has] -= shapely.area(shapely.intersection(regions[agent[has]], known[has]))
        for k in np.unique(obst):
            sel = obst == k
            if float(gain[sel].max()) < max(self.min_gain, _AREA_GROWTH * self._area[k]):
                continue
            near = [
                _polygonal(g)
                for g in shapely.intersection(regions[agent[sel]], self._boxes[k], grid_size=q)
            ]
            near = [g for g in near + [self._swept[k]] if g is not None]
            swept = _polygonal(shapely.union_all(np.array(near, dtype=object), grid_size=q))
            if swept is None:
                continue
            new = _polygonal(shapely.intersection(swept, self._geoms[k], grid_size=q))
            if new is None:
                continue
            a_new = float(new.area)
            if a_new > self._area_known[k] + _AREA_GROWTH * self._area[k]:
                self._swept[k] = swept
                self._known[k] = new
                self._area_known[k] = a_new
                self._rows[k] = None
                changed[k] = True
        return changed

    def _measure_known(self):
        return self._area_known.copy()

    def _compute_fractions(self):
        with np.errstate(invalid="ignore", divide="ignore"):
            f = np.where(self._area > 0, self._area_known / self._area, 0.0)
        return np.clip(f, 0.0, 1.0)

    def _weights(self):
        return self._area

    def _record(self, changed):
        self.history.extend((self.step, int(k), self._known[k]) for k in changed)

    # ------------------------------------------------------------- outputs
    @property
    def known(self) -> tuple:
        """The known part of each obstacle, ``(K,)``: shapely geometry or None."""
        return tuple(self._known)

    def known_at(self, step):
        """The known parts ``(K,)`` as they were after sensing at ``step`` (needs ``history=True``)."""
        if self.history is None:
            raise ConfigError("known_at: build the sensor with history=True to look back in time")
        out = [None] * self.K
        for s, k, g in self.history:
            if s > step:
                break
            out[k] = g
        return tuple(out)

    def known_obstacles(self):
        """A :class:`PolygonObstacles` of the non-empty known parts, in obstacle order.

        The names are the true obstacles' names; :attr:`known_index` gives
        the true ids.  Rebuilt only after a change.
        """
        from ..geometry.planar import PolygonObstacles

        if self._known_set is None:
            idx = np.array([k for k in range(self.K) if self._known[k] is not None], dtype=np.intp)
            self._known_index = idx
            names = self.obstacles.names if self.K else ()
            self._known_set = PolygonObstacles._from_valid(
                [self._known[k] for k in idx], [names[k] for k in idx]
            )
        return self._known_set

    def known_masks(self):
        """Masks ``(J, G)`` of the known parts, rasterised as :meth:`PolygonObstacles.masks` does.

        Only obstacles whose known part changed are rasterised again (a test
        checks the rows against ``known_obstacles().masks(grid)``).
        """
        import scipy.sparse as sp

        self.known_obstacles()
        if self._known_rows is None:
            cols = []
            for k in self._known_index:
                if self._rows[k] is None:
                    self._rows[k] = _raster(self._known[k], self.grid)
                cols.append(self._rows[k])
            counts = [c.size for c in cols]
            indices = np.concatenate(cols) if cols else np.zeros(0, dtype=np.int64)
            indptr = np.concatenate([[0], np.cumsum(counts, dtype=np.int64)])
            self._known_rows = sp.csr_array(
                (np.ones(indices.size), indices, indptr),
                shape=(len(self._known_index), self.grid.size),
            )
        return self._known_rows.copy()

    def known_geometry(self) -> dict:
        """What is known, JSON-serialisable (``known.json``).

        Returns
        -------
        dict
            ``dim`` (2), ``step``, ``threshold``, ``occlusion``, ``parts``:
            per obstacle the known part as a GeoJSON-like mapping
            (:func:`shapely.geometry.mapping`) or None, which is what the
            plotting module draws green; and ``obstacles``: per obstacle
            ``index``, ``name``, ``fraction``, ``first_seen_step`` and
            ``known_at_start``.  :func:`known_parts` turns ``parts`` back into
            shapely geometry.
        """
        return {
            "dim": 2,
            "step": int(self.step),
            "threshold": self.threshold,
            "occlusion": self.occlusion,
            "parts": [_mapping(g) for g in self._known],
            "obstacles": [self._entry(k) for k in range(self.K)],
        }


# ----------------------------------------------------------------- 3-D
class KnownSurfaces(ObstacleSet):
    """The known part of 3-D obstacles: known sub-faces for distances, known voxels for masks.

    Built by :class:`MeshSensor`; the controller uses it like any obstacle set.

    Parameters
    ----------
    surfaces : sequence of MeshObstacles, length J
        One surface-only (``require_watertight=False``) set of one mesh per
        known obstacle: its known sub-faces.
    names : sequence of str, length J
    cells : sequence of ndarray of int, length J
        Flat grid indices of each obstacle's known voxels.
    grid : Grid
        The grid the cells refer to.

    Notes
    -----
    A known surface is an open patch, so :meth:`nearest` and
    :meth:`signed_distance` return *unsigned* distances (>= 0).
    :meth:`contains` tests the known voxels (the cell holding each point)
    and :meth:`measures` is their volume.
    """

    dim = 3

    def __init__(self, surfaces, names, cells, grid):
        self._surfaces = list(surfaces)
        self._names = tuple(names)
        self._cells = [np.asarray(c, dtype=np.int64) for c in cells]
        if not (len(self._surfaces) == len(self._names) == len(self._cells)):
            raise ConfigError(
                "KnownSurfaces: surfaces, names and cells need one entry per obstacle"
            )
        self.grid = grid
        self._boxes = None

    @property
    def names(self) -> tuple:
        """Names of the known obstacles, ``(J,)``."""
        return self._names

    def __repr__(self) -> str:
        return f"KnownSurfaces(J={len(self)}, names={self._names!r})"

    def nearest(self, points, *, within: float) -> NearestPoints:
        """Nearest points on the known sub-faces of pairs closer than ``within`` (unsigned)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(self) == 0 or p.shape[0] == 0:
            return empty_nearest(3)
        parts = []
        # box cull first (the gap to a box is a lower bound of the distance)
        near = np.flatnonzero(np.any(self._box_gap(p) < float(within), axis=0))
        for j in near:
            r = self._surfaces[j].nearest(p, within=within)
            if len(r):
                parts.append((r.agent, np.full(len(r), j, dtype=np.intp), r.point, r.distance))
        if not parts:
            return empty_nearest(3)
        agent, obstacle, point, distance = (np.concatenate(x) for x in zip(*parts))
        order = np.lexsort((obstacle, agent))
        return NearestPoints(
            agent[order].astype(np.intp), obstacle[order], point[order], distance[order]
        )

    def _box_gap(self, p):
        """Distance ``(N, J)`` from points to the boxes of the known surfaces."""
        if self._boxes is None:
            self._boxes = self.bounds()
        lo, hi = self._boxes[:, 0], self._boxes[:, 1]
        gap = np.maximum(np.maximum(lo[None] - p[:, None], p[:, None] - hi[None]), 0.0)
        return np.sqrt(np.einsum("nji,nji->nj", gap, gap))

    def signed_distance(self, points) -> np.ndarray:
        """Unsigned distance ``(N,)`` to the nearest known sub-face (``+inf`` if none).

        Surfaces are visited nearest box first and skipped where their box is
        already farther than the best distance found.
        """
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.full(p.shape[0], np.inf)
        if len(self) == 0 or p.shape[0] == 0:
            return out
        gap = self._box_gap(p)
        for j in np.argsort(gap.min(axis=0), kind="stable"):
            sel = np.flatnonzero(gap[:, j] < out)
            if sel.size:
                out[sel] = np.minimum(out[sel], self._surfaces[j].signed_distance(p[sel]))
        return out

    def contains(self, points) -> np.ndarray:
        """``(N,)`` bool: the grid cell holding the point is a known voxel (points off the grid: False)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        g = self.grid
        on = np.all((p >= g.lo) & (p <= g.hi), axis=1)
        out = np.zeros(p.shape[0], dtype=bool)
        if not np.any(on) or len(self) == 0:
            return out
        flat = g.flat_index(g.cell_index(p[on]))
        known = np.concatenate(self._cells) if self._cells else np.zeros(0, dtype=np.int64)
        out[on] = np.isin(flat, known)
        return out

    def masks(self, grid):
        """Known voxels as masks ``(J, G)`` (only on the sensor's grid)."""
        import scipy.sparse as sp

        g = self.grid
        if grid is not g and (
            grid.shape != g.shape
            or not np.allclose(grid.lo, g.lo)
            or not np.allclose(grid.hi, g.hi)
        ):
            raise GeometryError(
                "masks: known voxels exist only on the grid the sensor was built with"
            )
        counts = [c.size for c in self._cells]
        indices = np.concatenate(self._cells) if self._cells else np.zeros(0, dtype=np.int64)
        indptr = np.concatenate([[0], np.cumsum(counts, dtype=np.int64)])
        return sp.csr_array((np.ones(indices.size), indices, indptr), shape=(len(self), g.size))

    def measures(self) -> np.ndarray:
        """Known voxel volume of each obstacle ``(J,)``."""
        return np.array([c.size * self.grid.dV for c in self._cells], dtype=float)

    def bounds(self) -> np.ndarray:
        """``(J, 2, 3)`` boxes of the known surfaces."""
        if not self._surfaces:
            return np.zeros((0, 2, 3))
        return np.concatenate([s.bounds() for s in self._surfaces])


class MeshSensor(Sensor):
    """Incremental detection of :class:`MeshObstacles` (3-D): known faces and voxels.

    Parameters
    ----------
    obstacles : MeshObstacles
        The true (watertight) obstacles.
    grid : Grid
        The 3-D grid (the voxels are the cells of the obstacles' masks).
    descriptors : sequence of Descriptor, length N
    threshold : float
        tau > 0.
    occlusion : bool, optional
        Test the line of sight of every sample with trimesh's ray intersector.
    known : array_like of bool, shape (K,), optional
        Obstacles known from the start (every face and voxel).
    max_edge : float, optional
        Longest sub-face edge used for sensing (default: half the smallest
        non-empty sensing range, at least the largest grid step).
    states : ndarray of shape (N, 4), optional
        Initial states, sensed as step 0.
    history : bool, optional
        Keep ``(step, k, known sub-face indices, known cell entries)`` per change.

    Examples
    --------
    >>> from descswarm_geo import Grid
    >>> from descswarm_geo.descriptors import Sigmoid
    >>> from descswarm_geo.geometry.mesh import MeshObstacles, box
    >>> obs = MeshObstacles([box([1, -1, -1], [3, 1, 1])])
    >>> s = MeshSensor(obs, Grid.from_bounds([[-2, -2, -2], [4, 2, 2]], 0.25), [Sigmoid(range=2.0)],
    ...                threshold=0.5, states=np.zeros((1, 4)))
    >>> bool(0 < s.fractions()[0] < 0.5), len(s.known_obstacles())
    (True, 1)
    """

    dim = 3

    def __init__(
        self,
        obstacles,
        grid,
        descriptors,
        *,
        threshold,
        occlusion=False,
        known=None,
        max_edge=None,
        states=None,
        history=False,
    ):
        import trimesh
        from scipy.spatial import cKDTree

        super().__init__(
            obstacles,
            grid,
            descriptors,
            threshold=threshold,
            occlusion=occlusion,
            known=known,
            history=history,
        )
        K = self.K
        radii = [ls.radius for ls in self.level_sets if not ls.empty]
        if max_edge is None:
            max_edge = max(0.5 * min(radii), float(np.max(grid.step)))
        self.max_edge = float(max_edge)
        if not (math.isfinite(self.max_edge) and self.max_edge > 0):
            raise ConfigError(f"max_edge: must be > 0, got {max_edge!r}")
        meshes = obstacles.meshes if K else ()
        self._meshes = meshes
        tris, owner, parent, sub_v, sub_f, offsets = [], [], [], [], [], [0]
        for k, m in enumerate(meshes):
            v, f, idx = trimesh.remesh.subdivide_to_size(
                m.vertices, m.faces, self.max_edge, return_index=True
            )
            sub_v.append(np.asarray(v, dtype=float))
            sub_f.append(np.asarray(f, dtype=np.int64))
            tris.append(sub_v[-1][sub_f[-1]])
            owner.append(np.full(len(f), k, dtype=np.intp))
            parent.append(np.asarray(idx, dtype=np.int64))
            offsets.append(offsets[-1] + len(f))
        self._sub_v, self._sub_f = sub_v, sub_f
        self._face_offsets = np.asarray(offsets, dtype=np.int64)
        self._tris = np.concatenate(tris) if tris else np.zeros((0, 3, 3))
        self._face_owner = np.concatenate(owner) if owner else np.zeros(0, dtype=np.intp)
        self._face_parent = np.concatenate(parent) if parent else np.zeros(0, dtype=np.int64)
        self._face_area = trimesh.triangles.area(self._tris) if len(self._tris) else np.zeros(0)
        centroid = self._tris.mean(axis=1) if len(self._tris) else np.zeros((0, 3))
        self._centroid = centroid
        reach = (
            np.linalg.norm(self._tris - centroid[:, None], axis=2).max(axis=1)
            if len(self._tris)
            else np.zeros(0)
        )
        self._reach = float(reach.max(initial=0.0))
        self._face_tree = cKDTree(centroid) if len(centroid) else None
        self._surface_area = np.bincount(self._face_owner, weights=self._face_area, minlength=K)

        masks = obstacles.masks(grid) if K else None
        if K:
            counts = np.diff(masks.indptr)
            self._cell_owner = np.repeat(np.arange(K, dtype=np.intp), counts)
            self._cell = masks.indices.astype(np.int64)
            multi = np.stack(np.unravel_index(self._cell, grid.shape), axis=1)
            self._cell_centre = grid.lo + (multi + 0.5) * grid.step
            self._cell_count = counts.astype(float)
        else:
            self._cell_owner = np.zeros(0, dtype=np.intp)
            self._cell = np.zeros(0, dtype=np.int64)
            self._cell_centre = np.zeros((0, 3))
            self._cell_count = np.zeros(0)
        self._cell_tree = cKDTree(self._cell_centre) if len(self._cell) else None

        init_f = self.initially_known[self._face_owner] if K else np.zeros(0, dtype=bool)
        init_c = self.initially_known[self._cell_owner] if K else np.zeros(0, dtype=bool)
        self._face_known = init_f.copy()
        self._cell_known = init_c.copy()
        self._surfaces = [None] * K
        self._scene_scale = float(max(1.0, np.abs(obstacles.bounds()).max())) if K else 1.0
        self._ray = None
        if self.occlusion and K:
            combined = trimesh.util.concatenate(list(meshes))
            self._ray_normals = np.asarray(combined.face_normals, dtype=float)
            self._ray = combined.ray
        if self.history is not None:
            for k in np.flatnonzero(self.initially_known):
                self._record([k], step=0)
        if states is not None:
            self._sense(states)

    # -------------------------------------------------------------- sensing
    def _visible(self, origins, targets):
        """``(P,)`` bool: the segment origin -> target leaves no obstacle before the target."""
        P = origins.shape[0]
        out = np.ones(P, dtype=bool)
        if P == 0 or self._ray is None:
            return out
        vec = targets - origins
        dist = np.linalg.norm(vec, axis=1)
        ok = dist > 0
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return out
        dirs = vec[idx] / dist[idx, None]
        loc, ray, tri = self._ray.intersects_location(origins[idx], dirs, multiple_hits=True)
        if len(ray) == 0:
            return out
        t = np.einsum("ij,ij->i", loc - origins[idx][ray], dirs[ray])
        leaving = np.einsum("ij,ij->i", dirs[ray], self._ray_normals[tri]) > 0
        tol = 1e-4 * dist[idx][ray] + 1e-6 * self._scene_scale
        hidden = leaving & (t < dist[idx][ray] - tol)
        blocked = np.zeros(idx.size, dtype=bool)
        blocked[ray[hidden]] = True
        out[idx[blocked]] = False
        return out

    def _sense_all(self, p):
        import trimesh

        K = self.K
        changed = np.zeros(K, dtype=bool)
        face_cand, face_ok = [], []
        cell_cand, cell_ok = [], []
        ray_o, ray_t, ray_item = [], [], []  # occlusion: sample rays, item = (kind, candidate slot)
        for i, (ls, s) in enumerate(zip(self.level_sets, p)):
            if ls.empty:
                continue
            x = s[:3]
            if self._face_tree is not None:
                cand = np.asarray(
                    self._face_tree.query_ball_point(x, ls.radius + self._reach), dtype=np.int64
                )
                cand = cand[~self._face_known[cand]]
                if cand.size:
                    tri = self._tris[cand]
                    closest = trimesh.triangles.closest_point(
                        tri, np.repeat(x[None], cand.size, axis=0)
                    )
                    samples = np.concatenate(
                        [tri, self._centroid[cand][:, None], closest[:, None]], axis=1
                    )
                    inside = in_sensed_region(ls, s, samples.reshape(-1, 3)).reshape(cand.size, 5)
                    if self.occlusion:
                        r, c = np.nonzero(inside)
                        ray_o.append(np.repeat(x[None], r.size, axis=0))
                        ray_t.append(samples[r, c])
                        ray_item.append((0, len(face_cand), r))
                        face_ok.append(np.zeros(cand.size, dtype=bool))
                    else:
                        face_ok.append(inside.any(axis=1))
                    face_cand.append(cand)
            if self._cell_tree is not None:
                cand = np.asarray(self._cell_tree.query_ball_point(x, ls.radius), dtype=np.int64)
                cand = cand[~self._cell_known[cand]]
                if cand.size:
                    inside = in_sensed_region(ls, s, self._cell_centre[cand])
                    if self.occlusion:
                        r = np.flatnonzero(inside)
                        ray_o.append(np.repeat(x[None], r.size, axis=0))
                        ray_t.append(self._cell_centre[cand[r]])
                        ray_item.append((1, len(cell_cand), r))
                        cell_ok.append(np.zeros(cand.size, dtype=bool))
                    else:
                        cell_ok.append(inside)
                    cell_cand.append(cand)
        if self.occlusion and ray_o:
            vis = self._visible(np.concatenate(ray_o), np.concatenate(ray_t))
            pos = 0
            for (kind, slot, rows), o in zip(ray_item, ray_o):
                v = vis[pos : pos + len(o)]
                pos += len(o)
                target = face_ok if kind == 0 else cell_ok
                np.logical_or.at(target[slot], rows[v], True)
        for cand, ok in zip(face_cand, face_ok):
            new = cand[ok & ~self._face_known[cand]]
            if new.size:
                self._face_known[new] = True
                owners = np.unique(self._face_owner[new])
                changed[owners] = True
                for k in owners:
                    self._surfaces[k] = None
        for cand, ok in zip(cell_cand, cell_ok):
            new = cand[ok & ~self._cell_known[cand]]
            if new.size:
                self._cell_known[new] = True
                changed[np.unique(self._cell_owner[new])] = True
        return changed

    def _measure_known(self):
        cells = np.bincount(self._cell_owner[self._cell_known], minlength=self.K).astype(float)
        faces = np.bincount(
            self._face_owner[self._face_known],
            weights=self._face_area[self._face_known],
            minlength=self.K,
        )
        return cells + faces

    def _compute_fractions(self):
        cells = np.bincount(self._cell_owner[self._cell_known], minlength=self.K).astype(float)
        area = np.bincount(
            self._face_owner[self._face_known],
            weights=self._face_area[self._face_known],
            minlength=self.K,
        )
        with np.errstate(invalid="ignore", divide="ignore"):
            by_volume = np.where(
                self._cell_count > 0, cells / np.where(self._cell_count > 0, self._cell_count, 1), 0
            )
            by_area = np.where(
                self._surface_area > 0,
                area / np.where(self._surface_area > 0, self._surface_area, 1),
                0,
            )
        return np.clip(np.where(self._cell_count > 0, by_volume, by_area), 0.0, 1.0)

    def _weights(self):
        return self._cell_count * self.grid.dV

    def _record(self, changed, step=None):
        step = self.step if step is None else step
        for k in changed:
            f0, f1 = self._face_offsets[k], self._face_offsets[k + 1]
            faces = np.flatnonzero(self._face_known[f0:f1])
            cells = self._cell[(self._cell_owner == k) & self._cell_known]
            self.history.append((step, int(k), faces, cells))

    # ------------------------------------------------------------- outputs
    def known_faces(self, k) -> np.ndarray:
        """Indices of the faces of obstacle k's mesh with a known sub-face, sorted ``(F_k,)``."""
        f0, f1 = self._face_offsets[k], self._face_offsets[k + 1]
        return np.unique(self._face_parent[f0:f1][self._face_known[f0:f1]])

    def known_cells(self, k) -> np.ndarray:
        """Flat grid indices of obstacle k's known voxels ``(C_k,)``."""
        return self._cell[(self._cell_owner == k) & self._cell_known]

    def _surface(self, k):
        import trimesh

        from ..geometry.mesh import MeshObstacles

        if self._surfaces[k] is None:
            f0, f1 = self._face_offsets[k], self._face_offsets[k + 1]
            faces = self._sub_f[k][self._face_known[f0:f1]]
            mesh = trimesh.Trimesh(vertices=self._sub_v[k], faces=faces, process=False)
            self._surfaces[k] = MeshObstacles(
                [mesh], [self.obstacles.names[k]], require_watertight=False
            )
        return self._surfaces[k]

    def known_obstacles(self):
        """A :class:`KnownSurfaces` of the obstacles with at least one known sub-face."""
        if self._known_set is None:
            has = np.bincount(self._face_owner[self._face_known], minlength=self.K) > 0
            idx = np.flatnonzero(has).astype(np.intp)
            self._known_index = idx
            self._known_set = KnownSurfaces(
                [self._surface(k) for k in idx],
                [self.obstacles.names[k] for k in idx],
                [self.known_cells(k) for k in idx],
                self.grid,
            )
        return self._known_set

    def known_masks(self):
        """Known voxels ``(J, G)``, rows as :meth:`known_obstacles`."""
        return self.known_obstacles().masks(self.grid)

    def known_at(self, step):
        """Per obstacle ``(sub-face indices, cell indices)`` known after ``step`` (needs ``history=True``)."""
        if self.history is None:
            raise ConfigError("known_at: build the sensor with history=True to look back in time")
        out = [(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))] * self.K
        out = list(out)
        for s, k, faces, cells in self.history:
            if s > step:
                break
            out[k] = (faces, cells)
        return out

    def known_geometry(self) -> dict:
        """``{"dim": 3, ..., "obstacles": [...]}`` for ``known.json``.

        Each obstacle entry has ``index``, ``name``, ``fraction``,
        ``first_seen_step``, ``known_at_start``, ``faces`` (known face
        indices of the obstacle's mesh, as in ``MeshObstacles.meshes[k]``),
        ``n_faces`` and ``known_cells`` / ``mask_cells`` (voxel counts).
        """
        entries = []
        for k in range(self.K):
            e = self._entry(k)
            e["faces"] = self.known_faces(k).tolist()
            e["n_faces"] = len(self._meshes[k].faces)
            e["known_cells"] = int(np.count_nonzero(self._cell_known[self._cell_owner == k]))
            e["mask_cells"] = int(self._cell_count[k])
            entries.append(e)
        return {
            "dim": 3,
            "step": int(self.step),
            "threshold": self.threshold,
            "occlusion": self.occlusion,
            "max_edge": self.max_edge,
            "obstacles": entries,
        }


# ----------------------------------------------------------------- factory
def make_sensor(scenario, *, history=False, **options) -> Sensor:
    """The sensor of a scenario, having sensed its initial states (step 0).

    Parameters
    ----------
    scenario : Scenario
        Uses ``obstacles``, ``grid``, ``descriptors``, ``sensing`` (threshold,
        occlusion), ``known`` and ``initial_states``.
    history : bool, optional
        Keep the history of changes (see :class:`PlanarSensor`).
    **options
        Passed on: ``segments``, ``rays`` (2-D), ``max_edge`` (3-D).

    Returns
    -------
    PlanarSensor or MeshSensor

    Warns
    -----
    UserWarning
        When some agent's sensing range is not larger than the obstacle
        term's safety distance r: it can come within r of an obstacle before
        seeing it.
    """
    sc = scenario
    obstacles = sc.obstacles
    if obstacles is None:
        if sc.grid.dim == 2:
            from ..geometry.planar import PolygonObstacles

            obstacles = PolygonObstacles([])
        else:
            from ..geometry.mesh import MeshObstacles

            obstacles = MeshObstacles([])
    cls = PlanarSensor if sc.grid.dim == 2 else MeshSensor
    sensor = cls(
        obstacles,
        sc.grid,
        sc.descriptors,
        threshold=sc.sensing.threshold,
        occlusion=sc.sensing.occlusion,
        known=sc.known,
        states=sc.initial_states,
        history=history,
        **options,
    )
    term = sc.obstacle_term
    if term is not None:
        short = [i for i, ls in enumerate(sensor.level_sets) if ls.empty or ls.radius <= term.r]
        if short:
            warnings.warn(
                f"sensing: agents {short[:5]}{'...' if len(short) > 5 else ''} sense no farther than the "
                f"obstacle term's r = {term.r:g} at tau = {sensor.threshold:g}, so they can come within r of "
                "an obstacle before detecting it",
                UserWarning,
                stacklevel=2,
            )
    return sensor
