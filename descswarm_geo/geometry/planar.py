"""Planar obstacles: the 2-D backend of :class:`~descswarm_geo.geometry.base.ObstacleSet`.

Obstacles are shapely ``Polygon`` / ``MultiPolygon`` regions (holes allowed).
Every query is a thin layer over vectorised shapely kernels: an ``STRtree``
over the obstacle regions culls (agent, obstacle) pairs, and the nearest
boundary points c_i^k come from :func:`shapely.shortest_line`.

Sign convention (the package's, not shapely's, which has unsigned distances):
the signed distance is the distance to the obstacle's *boundary* (exterior
ring and holes), positive outside, zero on the boundary, negative strictly
inside.  A point in a hole is outside the obstacle.

Examples
--------
>>> obs = PolygonObstacles([box([0, 0], [2, 1]), circle([5, 0], 1.0)], ["wall", "pillar"])
>>> near = obs.nearest(np.array([[1.0, 3.0], [1.0, 0.5]]), within=2.5)
>>> near.agent.tolist(), near.obstacle.tolist(), near.distance.tolist()
([0, 1], [0, 0], [2.0, -0.5])
>>> obs.contains(np.array([[2.0, 1.0], [3.0, 0.0]])).tolist()
[True, False]
"""

from __future__ import annotations

import warnings
import weakref

import numpy as np
import shapely

from ..errors import ConfigError, GeometryError, GeometryWarning
from .base import NearestPoints, ObstacleSet, empty_nearest, subset_indices

__all__ = ["PolygonObstacles", "box", "circle", "from_coords"]

_POLYGONAL = ("Polygon", "MultiPolygon")


# --------------------------------------------------------------- helpers
def circle(center, radius, *, segments: int = 64) -> shapely.Polygon:
    """A disc as a regular polygon inscribed in the circle.

    Parameters
    ----------
    center : array_like of shape (2,)
        Centre of the disc.
    radius : float
        Radius r > 0.
    segments : int, optional
        Number of vertices n >= 3 (default 64).

    Returns
    -------
    shapely.Polygon
        Counter-clockwise n-gon with every vertex on the circle.

    Notes
    -----
    The polygon lies inside the disc; the largest gap between them (the chord
    error, at each edge midpoint) is ``r (1 - cos(pi / n)) ~ r pi^2 / (2 n^2)``,
    i.e. ``1.2e-3 r`` for the default n = 64 (2.4 cm for r = 20 m).  For a
    polygon that covers the disc, pass ``radius = r / cos(pi / n)``.

    Examples
    --------
    >>> c = circle([0.0, 0.0], 2.0, segments=8)
    >>> len(c.exterior.coords) - 1, round(c.area, 4)
    (8, 11.3137)
    """
    c = np.asarray(center, dtype=float)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise GeometryError(
            f"circle: center must be 2 finite numbers, got {np.asarray(center).tolist()}"
        )
    r = float(radius)
    if not (np.isfinite(r) and r > 0):
        raise GeometryError(f"circle: radius must be > 0 and finite, got {radius}")
    if isinstance(segments, bool) or int(segments) != segments or segments < 3:
        raise GeometryError(f"circle: segments must be an integer >= 3, got {segments}")
    t = 2.0 * np.pi * np.arange(int(segments)) / int(segments)
    return shapely.Polygon(np.column_stack([c[0] + r * np.cos(t), c[1] + r * np.sin(t)]))


def box(lo, hi) -> shapely.Polygon:
    """The axis-aligned rectangle ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : array_like of shape (2,)
        Lower-left and upper-right corners, ``lo < hi`` on both axes.

    Returns
    -------
    shapely.Polygon
        Counter-clockwise rectangle.

    Examples
    --------
    >>> box([0, 0], [2, 1]).area
    2.0
    """
    a = np.asarray(lo, dtype=float)
    b = np.asarray(hi, dtype=float)
    if (
        a.shape != (2,)
        or b.shape != (2,)
        or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b)))
    ):
        raise GeometryError(
            f"box: lo and hi must be 2 finite numbers each, got {np.asarray(lo).tolist()} and "
            f"{np.asarray(hi).tolist()}"
        )
    if not np.all(b > a):
        raise GeometryError(f"box: need lo < hi on both axes, got lo={a.tolist()}, hi={b.tolist()}")
    return shapely.box(a[0], a[1], b[0], b[1])


def from_coords(exterior, holes=None) -> shapely.Polygon:
    """A polygon from coordinate rows.

    Parameters
    ----------
    exterior : array_like of shape (n, 2)
        Vertices of the outer ring, open or closed, any orientation.
    holes : sequence of array_like of shape (n_j, 2), optional
        Vertices of each hole.

    Returns
    -------
    shapely.Polygon
        The polygon as given; its validity (simple rings, holes inside) is
        checked when it is passed to :class:`PolygonObstacles`.

    Examples
    --------
    >>> from_coords([[0, 0], [4, 0], [4, 4], [0, 4]], holes=[[[1, 1], [2, 1], [2, 2]]]).area
    15.5
    """
    rings = [("exterior", exterior)] + [(f"holes[{j}]", h) for j, h in enumerate(holes or [])]
    arrays = []
    for label, ring in rings:
        a = np.asarray(ring, dtype=float)
        if a.ndim != 2 or a.shape[1] != 2:
            raise GeometryError(
                f"from_coords: {label}: expected an array of shape (n, 2), got shape {a.shape}"
            )
        if a.shape[0] < 3:
            raise GeometryError(
                f"from_coords: {label}: ring needs at least 3 points, got {a.shape[0]}"
            )
        arrays.append(a)
    return shapely.Polygon(arrays[0], arrays[1:])


def _label(index: int, name: str) -> str:
    return f"obstacle {index} ({name!r})"


def _ring_problem(geom) -> str | None:
    """First ring of ``geom`` with fewer than 3 distinct points, described, or None."""
    parts = shapely.get_parts(geom)
    for p, part in enumerate(parts):
        prefix = f"part {p} " if geom.geom_type == "MultiPolygon" else ""
        for j, ring in enumerate(shapely.get_rings(part)):
            coords = shapely.get_coordinates(ring)[:-1]
            n = len(np.unique(coords, axis=0))
            if n < 3:
                which = "exterior ring" if j == 0 else f"hole {j - 1}"
                return f"{prefix}{which} needs at least 3 distinct points, got {n}"
    return None


def _polygonal_part(geom):
    """The polygonal part of a (repaired) geometry: a Polygon, a MultiPolygon, or None."""
    polys = []
    for part in shapely.get_parts(geom):
        if part.geom_type == "Polygon" and not part.is_empty:
            polys.append(part)
        elif part.geom_type in ("MultiPolygon", "GeometryCollection"):
            sub = _polygonal_part(part)
            if sub is not None:
                polys.extend(shapely.get_parts(sub))
    if not polys:
        return None
    return polys[0] if len(polys) == 1 else shapely.MultiPolygon(polys)


def _check(geom, index: int, name: str, repair: bool):
    """Validate one obstacle; return ``(geometry, repair note or None)``."""
    label = _label(index, name)
    if not isinstance(geom, shapely.Geometry) or geom.geom_type not in _POLYGONAL:
        got = geom.geom_type if isinstance(geom, shapely.Geometry) else type(geom).__name__
        raise GeometryError(f"{label}: expected a shapely Polygon or MultiPolygon, got {got}")
    if geom.is_empty:
        raise GeometryError(f"{label}: expected a non-empty polygon, got an empty {geom.geom_type}")
    if shapely.has_z(geom):
        raise GeometryError(f"{label}: expected 2-D coordinates (x, y), got coordinates with z")
    coords = shapely.get_coordinates(geom)
    bad = ~np.all(np.isfinite(coords), axis=1)
    if np.any(bad):
        v = int(np.flatnonzero(bad)[0])
        raise GeometryError(
            f"{label}: coordinates must be finite, got {coords[v].tolist()} at vertex {v} "
            f"({shapely.is_valid_reason(geom)})"
        )
    problem = _ring_problem(geom)
    if problem is None and shapely.is_valid(geom):
        return geom, None
    reason = shapely.is_valid_reason(geom)
    why = f"{problem} ({reason})" if problem else reason
    if not repair:
        raise GeometryError(
            f"{label}: invalid polygon: {why}; expected simple rings with holes inside the shell "
            "(pass repair=True to fix it with shapely.make_valid)"
        )
    fixed = _polygonal_part(shapely.make_valid(geom, method="structure", keep_collapsed=False))
    if fixed is None:
        raise GeometryError(
            f"{label}: invalid polygon: {why}; nothing polygonal remains after repair"
        )
    n_parts = shapely.get_num_geometries(fixed)
    note = (
        f"{label}: {why}; repaired with shapely.make_valid(method='structure') into a "
        f"{fixed.geom_type} of {n_parts} part(s), area {fixed.area:.6g}"
    )
    return fixed, note


def _as_points(points) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.size == 0:
        p = p.reshape(0, 2)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ConfigError(f"points: expected an array of shape (N, 2), got shape {p.shape}")
    bad = ~np.all(np.isfinite(p), axis=1)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise ConfigError(f"points: must be finite, got {p[i].tolist()} in row {i}")
    return p


# ---------------------------------------------------------------- backend
class PolygonObstacles(ObstacleSet):
    """K planar obstacles: closed polygonal regions, holes allowed.

    Parameters
    ----------
    geoms : sequence of shapely.Polygon or shapely.MultiPolygon, length K
        The obstacle regions.  Obstacles may overlap.
    names : sequence of str, length K, optional
        Obstacle names, used in messages; default ``"obstacle_0"``, ...
    repair : bool, optional
        If False (default), an invalid polygon (self-intersecting or crossing
        rings, a ring with fewer than 3 distinct points, a hole outside its
        shell) raises :class:`~descswarm_geo.errors.GeometryError`.  If True,
        it is fixed with ``shapely.make_valid(g, method="structure",
        keep_collapsed=False)``, only its polygonal parts are kept, the fix is
        recorded in :attr:`repairs` and a :class:`UserWarning` is emitted.
        Non-polygon types, empty geometries, z coordinates and non-finite
        coordinates are errors either way.

    Attributes
    ----------
    geoms : tuple of shapely.Polygon or shapely.MultiPolygon, (K,)
        The (validated, possibly repaired) regions.
    repairs : list of str
        One line per repaired obstacle, naming it and what was wrong.

    Raises
    ------
    GeometryError
        The message names the obstacle (index and name) and the reason, as
        given by :func:`shapely.is_valid_reason`.

    Examples
    --------
    >>> obs = PolygonObstacles([box([0, 0], [1, 1])], ["crate"])
    >>> len(obs), obs.names, obs.measures().tolist()
    (1, ('crate',), [1.0])
    >>> obs.signed_distance(np.array([[3.0, 0.5], [0.5, 0.5]])).tolist()
    [2.0, -0.5]
    """

    dim = 2

    def __init__(self, geoms, names=None, *, repair: bool = False):
        if isinstance(geoms, shapely.Geometry):
            raise GeometryError(
                f"geoms: expected a sequence of shapely Polygon/MultiPolygon, got a single "
                f"{geoms.geom_type}; wrap it in a list"
            )
        geoms = list(geoms)
        if names is None:
            names = [f"obstacle_{k}" for k in range(len(geoms))]
        else:
            names = list(names)
            if len(names) != len(geoms):
                raise ConfigError(
                    f"names: expected {len(geoms)} names (one per obstacle), got {len(names)}"
                )
            for k, n in enumerate(names):
                if not isinstance(n, str):
                    raise ConfigError(f"names[{k}]: expected a string, got {type(n).__name__}")
        checked, repairs = [], []
        for k, (g, n) in enumerate(zip(geoms, names)):
            g, note = _check(g, k, n, repair)
            checked.append(g)
            if note is not None:
                repairs.append(note)
        self._setup(checked, names, repairs)
        if repairs:
            warnings.warn(
                "repaired invalid obstacles: " + "; ".join(repairs), GeometryWarning, stacklevel=2
            )

    def _setup(self, geoms, names, repairs):
        self.geoms = tuple(geoms)
        self._names = tuple(names)
        self.repairs = list(repairs)
        self._geom_array = np.array(self.geoms, dtype=object).reshape(-1)
        shapely.prepare(self._geom_array)
        self._boundaries = shapely.boundary(self._geom_array)
        self._tree = shapely.STRtree(self._geom_array)
        b = self.bounds()
        self._scale = float(np.max(np.abs(b))) if b.size else 0.0
        self._mask_cache = weakref.WeakKeyDictionary()

    @classmethod
    def from_valid(cls, geoms, names) -> PolygonObstacles:
        """A set of regions that are already valid obstacles, built without checking them again.

        For geometry that comes out of this package's own overlays of valid
        obstacles (a subset, the sensor's known parts), where the checks of
        the constructor would only cost time.

        Parameters
        ----------
        geoms : sequence of shapely.Polygon or shapely.MultiPolygon, length K
            Valid, non-empty, finite 2-D polygonal regions: what the
            constructor would accept unchanged.  They are not checked.
        names : sequence of str, length K

        Returns
        -------
        PolygonObstacles
            With no :attr:`repairs`.

        Examples
        --------
        >>> obs = PolygonObstacles.from_valid([box([0, 0], [1, 1])], ["crate"])
        >>> obs.names, obs.measures().tolist()
        (('crate',), [1.0])
        """
        geoms, names = list(geoms), list(names)
        if len(names) != len(geoms):
            raise ConfigError(
                f"names: expected {len(geoms)} names (one per obstacle), got {len(names)}"
            )
        obj = cls.__new__(cls)
        obj._setup(geoms, names, [])
        return obj

    @property
    def names(self) -> tuple:
        """Names of the obstacles, ``(K,)`` strings."""
        return self._names

    def __repr__(self) -> str:
        return f"PolygonObstacles(K={len(self)}, names={self._names!r})"

    # ----------------------------------------------------------- queries
    def _signed_pairs(self, pts, agent, obstacle):
        """Nearest boundary points ``(P, 2)`` and signed distances ``(P,)`` of given pairs."""
        p = pts[agent]
        lines = shapely.shortest_line(shapely.points(p), self._boundaries[obstacle])
        c = shapely.get_coordinates(lines).reshape(-1, 2, 2)[:, 1]
        d = np.hypot(p[:, 0] - c[:, 0], p[:, 1] - c[:, 1])
        inside = shapely.contains_xy(self._geom_array[obstacle], p[:, 0], p[:, 1])
        return c, np.where(inside & (d > 0), -d, d)

    def pair_nearest(self, points, obstacle):
        """Nearest boundary points and signed distances of given (point, obstacle) pairs.

        Parameters
        ----------
        points : ndarray of shape (P, 2)
        obstacle : ndarray of shape (P,), int
            The obstacle of each point.

        Returns
        -------
        point : ndarray of shape (P, 2)
        distance : ndarray of shape (P,)
            As in :meth:`nearest`, without the range cull.

        Examples
        --------
        >>> obs = PolygonObstacles([box([0, 0], [1, 1]), box([3, 0], [4, 1])])
        >>> c, d = obs.pair_nearest(np.array([[2.0, 0.5], [2.0, 0.5]]), np.array([0, 1]))
        >>> c.tolist(), d.tolist()
        ([[1.0, 0.5], [3.0, 0.5]], [1.0, 1.0])
        """
        pts = _as_points(points)
        k = np.asarray(obstacle, dtype=np.intp).reshape(-1)
        if k.shape != (pts.shape[0],):
            raise ConfigError(f"obstacle: expected {pts.shape[0]} indices, got {k.shape}")
        if not pts.shape[0]:
            return np.zeros((0, 2)), np.zeros(0)
        return self._signed_pairs(pts, np.arange(pts.shape[0]), k)

    def nearest(self, points, *, within: float) -> NearestPoints:
        """Nearest boundary points c_i^k and signed distances of pairs closer than ``within``.

        Parameters
        ----------
        points : ndarray of shape (N, 2)
            Query points (agent positions).
        within : float
            Influence distance R > 0 (``inf`` for every pair).  Only pairs
            with signed distance strictly below R are returned: a point at
            distance exactly R is not.  Points inside an obstacle (signed
            distance <= 0) always are.

        Returns
        -------
        NearestPoints
            ``point`` is the nearest point of obstacle k's boundary (exterior
            or hole) to agent i, ``distance`` is ``|p_i - c_i^k|`` with a minus
            sign when p_i lies strictly inside obstacle k (a point in a hole
            is outside).  Sorted by (agent, obstacle).

        Examples
        --------
        >>> obs = PolygonObstacles([box([0, 0], [1, 1])])
        >>> obs.nearest(np.array([[3.0, 0.5]]), within=2.0).agent.size
        0
        >>> obs.nearest(np.array([[3.0, 0.5]]), within=2.5).point.tolist()
        [[1.0, 0.5]]
        """
        pts = _as_points(points)
        R = float(within)
        if not R > 0:
            raise ConfigError(f"within: must be > 0, got {within}")
        n, k = pts.shape[0], len(self)
        if n == 0 or k == 0:
            return empty_nearest(2)
        if np.isinf(R):
            agent = np.repeat(np.arange(n, dtype=np.intp), k)
            obstacle = np.tile(np.arange(k, dtype=np.intp), n)
        else:
            # dwithin is "distance <= d" and computed by GEOS; query a little wider
            # and filter exactly on our own distances below.
            slack = 1e-9 * (1.0 + R + self._scale + float(np.max(np.abs(pts))))
            pairs = self._tree.query(shapely.points(pts), predicate="dwithin", distance=R + slack)
            order = np.lexsort((pairs[1], pairs[0]))
            agent = pairs[0][order].astype(np.intp)
            obstacle = pairs[1][order].astype(np.intp)
        c, d = self._signed_pairs(pts, agent, obstacle)
        keep = d < R
        return NearestPoints(agent[keep], obstacle[keep], c[keep], d[keep])

    def signed_distance(self, points) -> np.ndarray:
        """Signed distance from each point to the obstacle set.

        Parameters
        ----------
        points : ndarray of shape (N, 2)
            Query points.

        Returns
        -------
        ndarray of shape (N,)
            ``min_k`` of the signed distance to obstacle k (> 0 outside every
            obstacle, 0 on a boundary, < 0 inside); ``+inf`` when K = 0.  No
            range cull.

        Examples
        --------
        >>> obs = PolygonObstacles([box([0, 0], [4, 4]), box([1, 1], [2, 2])])
        >>> obs.signed_distance(np.array([[1.5, 1.5], [5.0, 4.0]])).tolist()
        [-1.5, 1.0]
        """
        pts = _as_points(points)
        out = np.full(pts.shape[0], np.inf)
        if pts.shape[0] == 0 or len(self) == 0:
            return out
        # All obstacles at the least (unsigned) distance: for a point in some
        # obstacle's closed region these are all obstacles covering it.
        pairs = self._tree.query_nearest(shapely.points(pts), all_matches=True)
        agent, obstacle = pairs[0].astype(np.intp), pairs[1].astype(np.intp)
        _, d = self._signed_pairs(pts, agent, obstacle)
        np.minimum.at(out, agent, d)
        return out

    def contains(self, points) -> np.ndarray:
        """Whether each point lies in the closed region of some obstacle.

        Parameters
        ----------
        points : ndarray of shape (N, 2)
            Query points.

        Returns
        -------
        ndarray of shape (N,), bool
            True inside or on the boundary of an obstacle (a hole is outside).

        Examples
        --------
        >>> obs = PolygonObstacles([box([0, 0], [1, 1])])
        >>> obs.contains(np.array([[1.0, 0.5], [1.5, 0.5]])).tolist()
        [True, False]
        """
        pts = _as_points(points)
        out = np.zeros(pts.shape[0], dtype=bool)
        if pts.shape[0] == 0 or len(self) == 0:
            return out
        pairs = self._tree.query(shapely.points(pts), predicate="intersects")
        out[pairs[0]] = True
        return out

    def masks(self, grid):
        """Rasterised obstacle masks Q_obs^k on a 2-D grid.

        Each obstacle is tested only at the cells of its bounding box.

        Parameters
        ----------
        grid : descswarm_geo.grid.Grid
            A grid with 2 axes.

        Returns
        -------
        scipy.sparse.csr_array of shape (K, G), float64
            Entry (k, c) is 1 iff the centre of cell c lies in the closed
            region of obstacle k (boundary included).  Overlapping obstacles
            share cells.  Cached per grid object; a copy is returned.

        Examples
        --------
        >>> from descswarm_geo.grid import Grid
        >>> g = Grid.from_bounds([[-0.5, -0.5], [2.5, 2.5]], 1.0)
        >>> m = PolygonObstacles([box([0, 0], [1, 1])]).masks(g)
        >>> m.shape, int(m.sum())
        ((1, 9), 4)
        """
        import scipy.sparse

        if grid.dim != 2:
            raise GeometryError(f"grid: expected 2 axes for planar obstacles, got {grid.dim}")
        cached = self._mask_cache.get(grid)
        if cached is not None:
            return cached.copy()
        pad = 1e-6 * grid.step  # so that centres on a bbox edge survive rounding in index_range
        cols, counts = [], []
        for g, b in zip(self._geom_array, self.bounds()):
            win = grid.box(*grid.index_range(b[0] - pad, b[1] + pad))
            if win.size:
                hit = shapely.intersects_xy(g, win.points[:, 0], win.points[:, 1])
                cols.append(win.index[hit])
            else:
                cols.append(np.zeros(0, dtype=np.int64))
            counts.append(cols[-1].size)
        indices = np.concatenate(cols) if cols else np.zeros(0, dtype=np.int64)
        indptr = np.concatenate([[0], np.cumsum(counts, dtype=np.int64)])
        m = scipy.sparse.csr_array(
            (np.ones(indices.size), indices, indptr), shape=(len(self), grid.size), dtype=np.float64
        )
        self._mask_cache[grid] = m
        return m.copy()

    def measures(self) -> np.ndarray:
        """Area of each obstacle, ``(K,)`` (holes excluded)."""
        return shapely.area(self._geom_array).astype(float).reshape(-1)

    def bounds(self) -> np.ndarray:
        """``(K, 2, 2)`` bounding boxes ``[[xmin, ymin], [xmax, ymax]]`` per obstacle."""
        return shapely.bounds(self._geom_array).reshape(-1, 2, 2)

    def subset(self, indices) -> PolygonObstacles:
        """The obstacles at ``indices``, in that order, as a new set.

        Parameters
        ----------
        indices : array_like of int, or bool mask of shape (K,)
            Which obstacles to keep.

        Returns
        -------
        PolygonObstacles
            Same geometries and names; :attr:`repairs` of the new set is empty
            (the notes refer to the original indices).

        Examples
        --------
        >>> obs = PolygonObstacles([box([0, 0], [1, 1]), box([2, 0], [3, 1])], ["a", "b"])
        >>> obs.subset([1]).names
        ('b',)
        """
        idx = subset_indices(indices, len(self))
        return PolygonObstacles.from_valid(
            [self.geoms[i] for i in idx], [self._names[i] for i in idx]
        )
