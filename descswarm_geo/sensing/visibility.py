"""2-D sensed polygons and ray-casting visibility (Section II-E; ``docs/sensing.md``).

A sensed region is the inscribed polygon of a disk or sector
(:func:`sensed_region`, :func:`region_ring`); with occlusion the sensor keeps
the part of it seen past the obstacles' edges (:func:`visible_part`, and
:func:`visibility_polygon` for a point among obstacles).  Edges are oriented
with the obstacle's interior on their left (:func:`oriented_segments`), so a
ray stops where it *leaves* an obstacle without any parity bookkeeping.
shapely is imported where it is used.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from .base import check_count, check_threshold

__all__ = ["oriented_segments", "polygonal_part", "region_ring", "sensed_region",
           "visibility_polygon", "visible_part"]

#: golden-ratio offset of the first ray (in ray spacings), so rays avoid "nice"
#: angles through polygon vertices at round coordinates
_RAY_OFFSET = 0.3819660112501051
#: rays x edges per vectorised block in the 2-D ray cast
_CAST_BLOCK = 1 << 20


def _arc_angles(theta, half_angle, count):
    """Angles of an arc ``theta +- half_angle``: its ends and the multiples of ``2 pi / count``.

    The multiples are those strictly between the ends.  The vertices sit at
    the same absolute angles whatever the heading, so the arcs of two agents
    (or of one agent at two steps) share their vertex directions (see
    ``docs/sensing.md``, Sensed region).  A full turn is the ``count``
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


def region_ring(level_set, x, y, theta, segments) -> np.ndarray:
    """Ring of the inscribed polygon of a disk or sector: what :func:`sensed_region` is made of.

    Parameters
    ----------
    level_set : LevelSet
        ``descriptor.level_set(tau)``, not empty: range rho and half-angle a.
    x, y, theta : float
        The agent's position and heading (radians).
    segments : int
        Vertices on a full circle, at the absolute angles ``2 pi j / segments``.

    Returns
    -------
    ndarray of shape (V, 2)
        Counter-clockwise vertices on the circle of radius rho; a sector
        starts at the agent's position.  Not closed (first != last).

    Examples
    --------
    >>> from descswarm_geo.descriptors import LevelSet
    >>> region_ring(LevelSet(1.0, math.pi), 0.0, 0.0, 0.0, 8).shape
    (8, 2)
    """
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

    tau = check_threshold(threshold)
    segments = check_count("segments", segments, 8)
    s = np.asarray(state, dtype=float)
    if s.shape != (3,) or not np.all(np.isfinite(s)):
        raise ConfigError(f"state: expected 3 finite numbers (x, y, theta), got {s.tolist()}")
    ls = descriptor.level_set(tau)
    if ls.empty:
        return shapely.Polygon()
    if not math.isfinite(ls.radius):
        raise ConfigError(f"threshold: the level set of tau = {tau:g} is unbounded")
    return shapely.Polygon(region_ring(ls, s[0], s[1], s[2], segments))


def oriented_segments(geoms):
    """The edges of polygonal geometries, oriented with the interior on their left.

    Parameters
    ----------
    geoms : sequence of shapely.Polygon or shapely.MultiPolygon, length K

    Returns
    -------
    start, vec : ndarray of shape (S, 2)
        Start point and vector of each edge (exteriors counter-clockwise,
        holes clockwise; zero-length edges dropped).
    owner : ndarray of shape (S,), int
        Index in ``geoms`` of the geometry each edge belongs to.

    Examples
    --------
    >>> from descswarm_geo.geometry.planar import box
    >>> start, vec, owner = oriented_segments([box([0, 0], [1, 1])])
    >>> start.shape, owner.tolist()
    ((4, 2), [0, 0, 0, 0])
    """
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
    """Where rays from the agent leave its own sensed polygon ``ring`` (from :func:`region_ring`).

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
    """Polygon through the ray end points; inner points of runs on one edge dropped (collinear)."""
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
        poly = polygonal_part(shapely.make_valid(poly))
        if poly is None:
            poly = shapely.Polygon()
    return poly


def visible_part(level_set, state, ring, start, vec, *, segments, rays):
    """The part of an agent's sensed polygon that it sees past occluding edges.

    Parameters
    ----------
    level_set : LevelSet
        The agent's ``descriptor.level_set(tau)``, not empty.
    state : ndarray of shape (3,)
        ``(x, y, theta)``, heading in radians.
    ring : ndarray of shape (V, 2)
        The sensed polygon, ``region_ring(level_set, x, y, theta, segments)``.
    start, vec : ndarray of shape (S, 2)
        The occluding edges, as :func:`oriented_segments` gives them
        (interior on the left).
    segments, rays : int
        Vertices of a full sensed disk; rays per full turn.

    Returns
    -------
    shapely.Polygon
        The star polygon through the points where each ray first leaves an
        obstacle or the sensed polygon: the near side of the first obstacle
        along a ray is visible, nothing behind it is.  Between rays the
        boundary is a chord (angular error ``rho * 2 pi / rays``).

    Examples
    --------
    >>> from descswarm_geo.descriptors import LevelSet
    >>> from descswarm_geo.geometry.planar import box
    >>> disk = LevelSet(8.0, math.pi)
    >>> state = np.array([0.0, 0.0, 0.0])
    >>> ring = region_ring(disk, 0.0, 0.0, 0.0, 64)
    >>> wall, hidden = box([2, -3], [3, 3]), box([5, -1], [6, 1])
    >>> start, vec, _ = oriented_segments([wall, hidden])
    >>> seen = visible_part(disk, state, ring, start, vec, segments=64, rays=720)
    >>> round(seen.intersection(wall).area, 1), seen.intersection(hidden).area
    (6.0, 0.0)
    """
    state = np.asarray(state, dtype=float)
    start, vec = np.asarray(start, dtype=float), np.asarray(vec, dtype=float)
    # each ray stops where it first leaves an obstacle or the region; the star
    # polygon through the stops is the visible part of the region
    angles, full = _ray_angles(state[2], level_set.half_angle, rays)
    o = state[:2]
    t, line = _cast(o, angles, start, vec, 2.0 * level_set.radius)
    t_r, line_r = _region_exit(ring, o, angles, level_set, state[2], segments)
    own = t_r <= t
    t = np.where(own, t_r, t)
    line = np.where(own, start.shape[0] + line_r, line)
    return _star_polygon(o, angles, t, line, full)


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
    rays = check_count("rays", rays, 8)
    geoms = getattr(obstacles, "geoms", obstacles)
    geoms = [g for g in geoms if g is not None and not shapely.is_empty(g)]
    start, vec, _ = oriented_segments(geoms)
    angles, full = _ray_angles(float(heading), float(half_angle), rays)
    t, line = _cast(o, angles, start, vec, r)
    return _star_polygon(o, angles, t, line, full)


def polygonal_part(geom):
    """The polygonal part of a geometry (Polygon or MultiPolygon), or None if it has no area.

    Overlays and :func:`shapely.make_valid` can return collections with lines
    and points; only the parts with area are kept.

    Examples
    --------
    >>> import shapely
    >>> from descswarm_geo.geometry.planar import box
    >>> polygonal_part(shapely.intersection(box([0, 0], [1, 1]), box([1, 0], [2, 1]))) is None
    True
    """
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
