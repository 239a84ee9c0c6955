"""3-D obstacles from triangle meshes (trimesh; a numba BVH, python-fcl as its reference).

Each obstacle is a :class:`trimesh.Trimesh` whose vertices have been merged by
position.  A *solid* obstacle (the default) must be watertight and
consistently wound (a closed, orientable surface; inverted meshes are turned
outward on construction; checks in :mod:`._mesh_check`).  A *surface*
obstacle (``solid=False``: walls, a room open at the top) may be any triangle
soup: it has unsigned distances and nearest points, and no interior.

Every query runs in the obstacle's **local frame** (:func:`._triangles.local_frame`:
coordinates of order 1 whatever the mesh's size and distance from the world
origin, by an exact power-of-two scaling and a shift exact to rounding of the
mesh's size), so distances are accurate to rounding relative to the mesh, not
to its coordinates (a millimetre CAD mesh, a building 1000 km away).

How each query is answered, and which library convention is converted:

* **Nearest points** c_i^k and unsigned distances: one bounding-volume
  hierarchy per mesh over its local triangles (:class:`._bvh.TriangleBVH`,
  built on first use and kept), queried for all points in one numba call; the
  closest point of each candidate triangle is computed relative to the query,
  so the result is the exact minimum over every triangle, also on and next to
  the surface.  The earlier path, FCL distance queries of a radius-0 sphere
  with an exact recheck near the surface, stays as the reference
  (``_closest_fcl``, tested against the BVH); its binding's traps are handled
  there and covered by tests:

  - nearest points come back in the *mesh's frame*: the FCL model holds the local
    coordinates at the identity transform, and queries are moved into it;
  - a reused ``fcl.DistanceResult`` only ever lowers ``min_distance`` and keeps
    the old points (a stale minimum): every query gets a fresh result;
  - ``nearest_points`` follow FCL's internal order (mesh first), not the
    argument order: the point on the mesh is found from ``result.o1/o2``;
  - touching or penetrating queries return distance 0 (or a denormal) with
    garbage points: results closer than ``1e-6 * unit`` to the surface, or
    inconsistent ones, are recomputed exactly by a scan of the candidate
    triangles (:class:`._triangles.NearestFaces`);
  - ``DistanceRequest.gjk_solver_type`` is silently ignored by the binding (it
    is passed positionally into FCL's ``rel_err`` slot), so it is never set;
  - a new ``fcl.CollisionObject`` leaks a few dozen bytes in the binding, so one
    query object per obstacle set is moved with ``setTranslation``.

* **Sign**: the oriented crossing count of the upward z ray (the mask's
  rule below; a numba kernel, :func:`._bvh.ray_counts`), with rays that pass
  within ``tol`` of a projected edge or vertex decided by the generalized
  winding number ``w(p) = (1/4 pi) sum_f Omega_f(p)`` (Van Oosterom-Strackee
  solid angles), exact for a closed surface away from it; ``|w| > 1/2`` means
  inside.  Only points inside the obstacle's bounding box are tested; all
  others are outside.
* **On the surface**: points within ``tol = 1e-12 * size + 4 eps * max
  |coordinate|`` of a surface (``size`` the mesh's largest side, ``eps`` the
  float64 machine epsilon: a relative part and a few ulps of the coordinates
  themselves) have distance exactly 0 and belong to the closed obstacle.
* **Masks**: an exact ray-crossing count along the grid's z columns in float64
  (not embree, which is float32 and skips hits within an offset), with
  columns that pass within ``tol`` of a projected triangle edge or vertex
  re-evaluated point by point with the winding number; cell centres within
  ``tol`` of a face count as inside.  Not ``voxelized().fill()``, which
  over-fills.

Sign convention, as everywhere in descswarm_geo: signed distance > 0 outside,
0 on the boundary, < 0 inside.  The objects keep per-instance state (the BVHs,
built on first use; FCL objects for the reference path) and are not thread safe.
"""

from __future__ import annotations

import os

import fcl
import numpy as np
import trimesh

from ..errors import ConfigError, GeometryError
from ._mesh_check import merge, prepare, volume
from ._triangles import Crossings, NearestFaces, local_frame, winding_number
from .base import NearestPoints, ObstacleSet, empty_nearest, subset_indices

__all__ = ["MeshObstacles", "box", "load_mesh", "sphere"]

#: points within this distance, relative to a mesh's largest side, lie on its surface
_REL_TOL = 1e-12
#: ... and so do points within this many times the magnitude of its coordinates (a few ulps)
_ULP_TOL = 4.0 * np.finfo(float).eps
#: FCL results closer than this to the surface (local units) are recomputed exactly
_FCL_RECHECK = 1e-6
#: an FCL nearest point is trusted only if | |p - c| - d | is below this (local units)
_FCL_CONSISTENT = 1e-10


# --------------------------------------------------------------------- helpers
def _as_points(points, name: str = "points") -> np.ndarray:
    """Validate query points as a float ``(N, 3)`` array (empty input allowed)."""
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(
            f"{name}: expected an array of shape (N, 3), got {type(points).__name__}"
        ) from None
    if p.size == 0:
        return np.zeros((0, 3))
    if p.ndim != 2 or p.shape[1] != 3:
        raise ConfigError(f"{name}: expected an array of shape (N, 3), got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        bad = int(np.count_nonzero(~np.isfinite(p).all(axis=1)))
        raise ConfigError(f"{name}: coordinates must be finite, got {bad} row(s) with nan or inf")
    return p


def _as_vector3(value, name: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected 3 numbers, got {value!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ConfigError(f"{name}: expected 3 finite numbers, got {np.asarray(value).tolist()!r}")
    return v


def _check_within(within) -> float:
    try:
        R = float(within)
    except (TypeError, ValueError):
        raise ConfigError(f"within: expected a number > 0, got {within!r}") from None
    if not R > 0:
        raise ConfigError(f"within: must be > 0, got {within!r}")
    return R


def _mesh_point(result, mesh_geometry):
    """The nearest point on the mesh from an ``fcl.DistanceResult``.

    FCL orders ``nearest_points`` as it dispatched the pair (BVH first for
    sphere-mesh), not as the arguments were given; ``result.o1``/``o2`` say
    which geometry each point belongs to.  Returns ``None`` when the result
    names neither.
    """
    if result.o1 is mesh_geometry:
        return result.nearest_points[0]
    if result.o2 is mesh_geometry:
        return result.nearest_points[1]
    return None


# --------------------------------------------------------------- constructors
def sphere(center, radius, *, subdivisions: int = 3) -> trimesh.Trimesh:
    """An icosphere mesh (vertices on the sphere, so slightly inside it).

    Parameters
    ----------
    center : array_like of shape (3,)
        Centre in metres.
    radius : float
        Radius > 0 in metres.
    subdivisions : int, optional
        Icosahedron subdivisions in 0 .. 6; ``20 * 4**subdivisions`` faces.

    Returns
    -------
    trimesh.Trimesh
        Watertight, outward facing.

    Examples
    --------
    >>> m = sphere([0, 0, 1], 0.5, subdivisions=2)
    >>> len(m.faces), bool(m.is_watertight)
    (320, True)
    """
    c = _as_vector3(center, "center")
    r = float(radius)
    if not (np.isfinite(r) and r > 0):
        raise ConfigError(f"radius: must be a finite number > 0, got {radius!r}")
    if int(subdivisions) != subdivisions or not 0 <= subdivisions <= 6:
        raise ConfigError(f"subdivisions: must be an integer in 0 .. 6, got {subdivisions!r}")
    m = trimesh.creation.icosphere(subdivisions=int(subdivisions), radius=r)
    m.apply_translation(c)
    return m


def box(lo, hi) -> trimesh.Trimesh:
    """An axis-aligned box mesh ``[lo, hi]`` (12 triangles).

    Parameters
    ----------
    lo, hi : array_like of shape (3,)
        Opposite corners in metres, ``lo < hi`` on every axis.

    Returns
    -------
    trimesh.Trimesh
        Watertight, outward facing.

    Examples
    --------
    >>> m = box([0, 0, 0], [2, 1, 1])
    >>> float(m.volume), m.bounds.tolist()
    (2.0, [[0.0, 0.0, 0.0], [2.0, 1.0, 1.0]])
    """
    lo = _as_vector3(lo, "lo")
    hi = _as_vector3(hi, "hi")
    if not np.all(hi > lo):
        raise ConfigError(
            f"box: need lo < hi on every axis, got lo={lo.tolist()}, hi={hi.tolist()}"
        )
    return trimesh.creation.box(bounds=np.stack([lo, hi]))


def load_mesh(path, *, scale: float = 1.0, translate=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """Load one triangle mesh from an STL (binary or ASCII), OBJ or PLY file.

    Scenes and multi-object files are concatenated into one mesh (transforms
    applied); vertices are merged by position, ignoring normals and texture
    coordinates, so e.g. an OBJ cube with per-corner normals becomes
    watertight.  Binary STL files whose header starts with ``solid`` load
    correctly (trimesh checks the size against the triangle count).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    scale : float, optional
        Factor > 0 applied to the coordinates first (e.g. 0.001 for mm to m).
    translate : array_like of shape (3,), optional
        Offset in metres added after scaling.

    Returns
    -------
    trimesh.Trimesh
        World coordinates ``scale * v + translate``.  Watertightness is not
        checked here; :class:`MeshObstacles` does that.

    Raises
    ------
    GeometryError
        The file is missing, unreadable, or holds no triangles; the message
        starts with the path.
    """
    name = os.fspath(path)
    s = float(scale)
    if not (np.isfinite(s) and s > 0):
        raise ConfigError(f"{name}: scale: must be a finite number > 0, got {scale!r}")
    t = _as_vector3(translate, f"{name}: translate")
    if not os.path.isfile(name):
        raise GeometryError(f"{name}: no such file")
    try:
        loaded = trimesh.load_mesh(name, process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise GeometryError(
            f"{name}: could not be read as a mesh ({type(exc).__name__}: {exc})"
        ) from exc
    if not isinstance(loaded, trimesh.Trimesh):
        raise GeometryError(f"{name}: expected a triangle mesh, got {type(loaded).__name__}")
    faces = np.asarray(loaded.faces)
    if faces.ndim != 2 or len(faces) == 0:
        raise GeometryError(f"{name}: no triangles found (empty, point-only or not a mesh file)")
    vertices = np.asarray(loaded.vertices, dtype=float)
    if not np.all(np.isfinite(vertices)):
        raise GeometryError(f"{name}: vertex coordinates must be finite")
    mesh = trimesh.Trimesh(vertices=vertices * s + t, faces=faces.copy(), process=False)
    merge(mesh)
    mesh.metadata["file_name"] = os.path.basename(name)
    return mesh


def _solid_flags(solid, require_watertight, K: int) -> np.ndarray:
    """``(K,)`` bool from ``solid`` (one flag or one per mesh) or its older name."""
    if require_watertight is not None:
        if solid is not True:
            raise ConfigError("solid, require_watertight: give at most one of them")
        solid = require_watertight
    flags = np.asarray(solid)
    if flags.size == 0:
        flags = flags.astype(bool)
    if flags.ndim == 0:
        flags = np.full(K, bool(flags))
    if flags.shape != (K,) or flags.dtype != bool:
        raise ConfigError(
            f"solid: expected a bool or {K} bools, one per mesh, got {np.asarray(solid).tolist()!r}"
        )
    return flags.copy()


# ---------------------------------------------------------------- the backend
class MeshObstacles(ObstacleSet):
    """K closed triangle-mesh obstacles in 3-D.

    Parameters
    ----------
    meshes : sequence of trimesh.Trimesh
        The obstacles, in world coordinates (metres).  They are copied with
        vertices merged by position; the inputs are not modified.
    names : sequence of str, optional
        One name per mesh (default ``mesh0``, ``mesh1``, ...), used in error
        messages.
    solid : bool or sequence of bool, optional
        One flag for all meshes, or one per mesh (default True).  A solid mesh
        must be watertight and consistently wound after merging, or
        :class:`GeometryError` is raised naming it, saying what is wrong (an
        open boundary, non-manifold edges, inconsistent winding) and how to
        accept or repair it.  A mesh with ``solid=False`` is a *surface*
        (open or closed): :meth:`nearest` and :meth:`signed_distance` give
        its unsigned distance (>= 0) and it has no interior: :meth:`contains`
        is False, :meth:`masks` has no cells and :meth:`measures` is 0 for it.
    require_watertight : bool, optional
        The older name of ``solid`` (one flag for all meshes); give at most
        one of the two.

    Notes
    -----
    A point within ``1e-12 * size + 4 eps * max |coordinate|`` of a surface
    (``size`` the largest side of the mesh's box, ``eps`` the float64 machine
    epsilon, coordinates of the box) lies on it: distance 0, contained if solid.  All
    queries run in the mesh's local frame, so results are accurate to rounding
    relative to the mesh's size wherever it lies.  See the module docstring
    for the frame and how FCL's conventions are converted.

    Meshes should not intersect themselves.  If one mesh holds overlapping
    closed parts (e.g. a multi-object file concatenated by :func:`load_mesh`),
    :meth:`contains` and :meth:`masks` give their union (winding number != 0),
    but :meth:`measures` counts the overlap once per part and nearest points
    may lie on faces inside the union; pass such parts as separate obstacles.

    Examples
    --------
    >>> obs = MeshObstacles([box([0, 0, 0], [1, 1, 1])], ["crate"])
    >>> res = obs.nearest(np.array([[0.5, 0.5, 2.0], [0.5, 0.5, 0.75]]), within=1.5)
    >>> res.agent.tolist(), res.distance.tolist(), res.point[1].tolist()
    ([0, 1], [1.0, -0.25], [0.5, 0.5, 1.0])
    >>> obs.contains(np.array([[0.5, 0.5, 1.0], [2.0, 0.0, 0.0]])).tolist()
    [True, False]

    A room open at the top (its walls and floor) is a surface:

    >>> room = box([0, 0, 0], [4, 4, 3])
    >>> walls = trimesh.Trimesh(room.vertices, room.faces[room.face_normals[:, 2] < 0.5])
    >>> inside = np.array([[2.0, 1.0, 1.5]])
    >>> walls_only = MeshObstacles([walls], ["room"], solid=False)
    >>> walls_only.signed_distance(inside).tolist(), walls_only.contains(inside).tolist()
    ([1.0], [False])
    """

    dim = 3

    def __init__(self, meshes, names=None, *, solid=True, require_watertight=None):
        if isinstance(meshes, trimesh.Trimesh):
            raise GeometryError(
                "meshes: expected a sequence of trimesh.Trimesh, got one Trimesh; wrap it in a list"
            )
        meshes = list(meshes)
        if names is None:
            names = [f"mesh{k}" for k in range(len(meshes))]
        else:
            names = list(names)
            if len(names) != len(meshes):
                raise ConfigError(
                    f"names: expected {len(meshes)} names, one per mesh, got {len(names)}"
                )
            for k, n in enumerate(names):
                if not isinstance(n, str):
                    raise ConfigError(f"names[{k}]: expected a str, got {type(n).__name__}")
        self._names = tuple(names)
        self._solid = _solid_flags(solid, require_watertight, len(meshes))
        self._meshes = tuple(
            prepare(m, f"obstacle {n!r} (index {k})", bool(self._solid[k]))
            for k, (m, n) in enumerate(zip(meshes, names))
        )
        K = len(self._meshes)
        if K:
            self._lo = np.stack([m.bounds[0] for m in self._meshes]).astype(float)
            self._hi = np.stack([m.bounds[1] for m in self._meshes]).astype(float)
        else:
            self._lo = np.zeros((0, 3))
            self._hi = np.zeros((0, 3))
        frames = [local_frame(lo, hi) for lo, hi in zip(self._lo, self._hi)]
        self._origin = np.array([f[0] for f in frames]).reshape(K, 3)
        self._unit = np.array([f[1] for f in frames], dtype=float)
        # triangles in the local frame, (F, 3, 3) per mesh
        self._triangles = [
            np.ascontiguousarray((np.asarray(m.triangles, dtype=float) - o) / u)
            for m, o, u in zip(self._meshes, self._origin, self._unit)
        ]
        size = (self._hi - self._lo).max(axis=1, initial=0.0)
        magnitude = np.abs(np.concatenate([self._lo, self._hi], axis=1)).max(axis=1, initial=0.0)
        self._tol = _REL_TOL * size + _ULP_TOL * magnitude  # metres
        self._tol_local = self._tol / self._unit
        self._bvh = [None] * K
        self._fcl = [None] * K
        self._exact = [None] * K
        self._crossings = [None] * K
        self._query = None
        self._request = fcl.DistanceRequest(enable_nearest_points=True)

    # ------------------------------------------------------------ properties
    @property
    def names(self) -> tuple:
        """Names of the obstacles, ``(K,)`` strings."""
        return self._names

    @property
    def solid(self) -> bool:
        """True if every obstacle is solid (inside/outside defined for all)."""
        return bool(self._solid.all())

    @property
    def solid_flags(self) -> np.ndarray:
        """``(K,)`` bool: which obstacles are solid (the others are surfaces)."""
        return self._solid.copy()

    @property
    def meshes(self) -> tuple:
        """Copies of the prepared meshes (merged, outward), ``(K,)``."""
        return tuple(m.copy() for m in self._meshes)

    def __repr__(self) -> str:
        kind = "solid" if self.solid else "surface-only" if not self._solid.any() else "mixed"
        return f"MeshObstacles({len(self)} {kind} meshes: {', '.join(self._names)})"

    # ------------------------------------------------------------ FCL layer
    def _fcl_mesh(self, k: int):
        """(geometry, object) of mesh k, built on first use, identity transform."""
        if self._fcl[k] is None:
            m = self._meshes[k]
            geom = fcl.BVHModel()
            geom.beginModel(len(m.vertices), len(m.faces))
            local = (np.asarray(m.vertices, dtype=float) - self._origin[k]) / self._unit[k]
            geom.addSubModel(local, np.asarray(m.faces, dtype=np.int64))
            geom.endModel()
            # local coordinates in the BVH, identity pose: FCL reports mesh
            # points in the mesh's frame, which is then our local frame
            self._fcl[k] = (geom, fcl.CollisionObject(geom, fcl.Transform()))
        return self._fcl[k]

    def _to_local(self, k: int, p: np.ndarray) -> np.ndarray:
        """World points ``(n, 3)`` in mesh k's local frame."""
        return (p - self._origin[k]) / self._unit[k]

    def _exact_closest(self, k: int, q: np.ndarray):
        """Exact nearest points ``(n, 3)`` and distances ``(n,)`` of local points ``q`` to mesh
        k."""
        if self._exact[k] is None:
            self._exact[k] = NearestFaces(self._triangles[k])
        return self._exact[k].closest(q)

    def _query_object(self):
        if self._query is None:
            self._query = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform())
        return self._query

    def _tree(self, k: int):
        """The BVH of mesh k (:class:`._bvh.TriangleBVH`), built on first use and kept."""
        if self._bvh[k] is None:
            from ._bvh import TriangleBVH

            self._bvh[k] = TriangleBVH(self._triangles[k])
        return self._bvh[k]

    def _closest(self, k: int, points: np.ndarray):
        """Nearest surface points ``(n, 3)`` and unsigned distances ``(n,)`` to mesh k, all
        local: the exact minimum over every triangle, by the mesh's BVH."""
        if len(points) == 0:
            return np.full((0, 3), np.nan), np.full(0, np.nan)
        c, d, _ = self._tree(k).nearest(points)
        return c, d

    def _closest_fcl(self, k: int, points: np.ndarray):
        """:meth:`_closest` by FCL, with the exact recheck near the surface (the reference)."""
        n = len(points)
        c = np.full((n, 3), np.nan)
        d = np.full(n, np.nan)
        if n == 0:
            return c, d
        geom, obj = self._fcl_mesh(k)
        query = self._query_object()
        request = self._request
        for j in range(n):
            query.setTranslation(points[j])
            result = fcl.DistanceResult()  # fresh: a reused result keeps a stale minimum
            dj = fcl.distance(query, obj, request, result)
            cj = _mesh_point(result, geom)
            if cj is not None:
                c[j] = cj
                d[j] = dj
        with np.errstate(invalid="ignore", over="ignore"):
            gap = np.abs(np.linalg.norm(points - c, axis=1) - d)
            redo = ~(d > _FCL_RECHECK) | ~(gap <= _FCL_CONSISTENT)
        if redo.any():
            # touching/penetrating (or otherwise unusable) FCL answers: exact scan
            c[redo], d[redo] = self._exact_closest(k, points[redo])
        return c, d

    # ------------------------------------------------------------ internals
    def _box_gap(self, p: np.ndarray) -> np.ndarray:
        """Distance ``(N, K)`` from points to the obstacles' bounding boxes (0 inside)."""
        gap = np.maximum(np.maximum(self._lo[None] - p[:, None], p[:, None] - self._hi[None]), 0.0)
        return np.sqrt(np.einsum("nki,nki->nk", gap, gap))

    def _in_box(self, k: int, p: np.ndarray) -> np.ndarray:
        t = self._tol[k]
        return np.all((p >= self._lo[k] - t) & (p <= self._hi[k] + t), axis=1)

    def _evaluate(self, p: np.ndarray, agent: np.ndarray, obstacle: np.ndarray):
        """Nearest points and (signed if solid) distances of the given pairs."""
        P = len(agent)
        c = np.empty((P, 3))
        d = np.empty(P)
        for k in np.unique(obstacle):
            k = int(k)
            sel = np.flatnonzero(obstacle == k)
            pk = p[agent[sel]]
            q = self._to_local(k, pk)
            ck, dk = self._closest(k, q)
            on = dk <= self._tol_local[k]
            dk[on] = 0.0
            if self._solid[k]:
                test = self._in_box(k, pk) & ~on  # outside the box means outside
                if test.any():
                    idx = np.flatnonzero(test)
                    idx = idx[self._inside(k, q[idx], distance=dk[idx])]
                    dk[idx] = -dk[idx]
            c[sel] = ck * self._unit[k] + self._origin[k]  # back to metres
            d[sel] = dk * self._unit[k]
        return c, d

    def _crossing(self, k: int) -> Crossings:
        if self._crossings[k] is None:
            self._crossings[k] = Crossings(self._triangles[k], float(self._tol_local[k]))
        return self._crossings[k]

    def _inside(self, k: int, p: np.ndarray, distance=None) -> np.ndarray:
        """``(n,)`` bool: local points ``p`` in the closed region of mesh k.

        Counts the oriented crossings of the upward ray from each point
        (winding number along the ray); a point within tol of a crossed
        triangle's plane is on the surface.  Rays that pass within tol of a
        projected edge or vertex are decided exactly instead: distance <= tol
        (``distance``, if given, are the unsigned local distances), else the
        generalized winding number.
        """
        n = len(p)
        if n == 0:
            return np.zeros(0, dtype=bool)
        cr = self._crossing(k)
        tol = cr.tol
        wind, on, ambiguous = cr.counts(p)
        # a grazing ray may miss or double a crossing: its count is not used
        out = on | (~ambiguous & (wind != 0))
        redo = np.flatnonzero(ambiguous & ~on)
        if len(redo):
            d = self._closest(k, p[redo])[1] if distance is None else np.asarray(distance)[redo]
            ok = d <= tol
            rest = redo[~ok]
            out[redo[ok]] = True
            if len(rest):
                out[rest] = np.abs(winding_number(self._triangles[k], p[rest])) > 0.5
        return out

    # --------------------------------------------------------- the interface
    def nearest(self, points, *, within: float) -> NearestPoints:
        """Nearest surface points c_i^k and signed distances of pairs within ``within``.

        Parameters
        ----------
        points : ndarray of shape (N, 3)
            Agent positions.
        within : float
            Influence distance R > 0 (``inf`` allowed); pairs with signed
            distance < R are returned, so points inside an obstacle always are.

        Returns
        -------
        NearestPoints
            ``point`` is the closest point of obstacle k's surface (also for
            agents inside it); ``distance`` is > 0 outside, 0 on the surface,
            < 0 inside (unsigned for a surface, ``solid=False``).
            Pairs are sorted by (agent, obstacle).

        Examples
        --------
        >>> obs = MeshObstacles([box([0, 0, 0], [1, 1, 1]), box([3, 0, 0], [4, 1, 1])])
        >>> res = obs.nearest(np.array([[1.5, 0.5, 0.5]]), within=1.0)
        >>> res.obstacle.tolist(), res.distance.tolist()
        ([0], [0.5])
        """
        p = _as_points(points)
        R = _check_within(within)
        if len(p) == 0 or len(self) == 0:
            return empty_nearest(3)
        # AABB cull, vectorised: the box distance is a lower bound of the distance
        agent, obstacle = np.nonzero(self._box_gap(p) < R)  # row-major: sorted by (agent, obstacle)
        if len(agent) == 0:
            return empty_nearest(3)
        c, d = self._evaluate(p, agent, obstacle)
        keep = d < R
        return NearestPoints(
            agent[keep].astype(np.intp), obstacle[keep].astype(np.intp), c[keep], d[keep]
        )

    def signed_distance(self, points) -> np.ndarray:
        """Signed distance ``(N,)`` from each point to the nearest obstacle.

        Minimum over obstacles of the per-obstacle signed distance (> 0
        outside all, 0 on a surface, < 0 inside one; a surface obstacle's is its
        unsigned distance); ``+inf`` when the set is empty.

        Examples
        --------
        >>> obs = MeshObstacles([box([0, 0, 0], [1, 1, 1])])
        >>> obs.signed_distance(np.array([[0.5, 0.5, 3.0], [0.5, 0.5, 0.5]])).tolist()
        [2.0, -0.5]
        """
        p = _as_points(points)
        out = np.full(len(p), np.inf)
        if len(p) == 0 or len(self) == 0:
            return out
        lower = self._box_gap(p)
        # every box holds surface points, so its farthest corner bounds the distance
        far = np.maximum(np.abs(p[:, None] - self._lo[None]), np.abs(p[:, None] - self._hi[None]))
        upper = np.sqrt(np.einsum("nki,nki->nk", far, far)).min(axis=1)
        agent, obstacle = np.nonzero(lower <= upper[:, None])
        _, d = self._evaluate(p, agent, obstacle)
        np.minimum.at(out, agent, d)
        return out

    def contains(self, points) -> np.ndarray:
        """``(N,)`` bool: the point lies in the closed region of some obstacle.

        Points within the surface tolerance count as contained.  Surface
        obstacles (``solid=False``) contain nothing.
        """
        p = _as_points(points)
        out = np.zeros(len(p), dtype=bool)
        for k in np.flatnonzero(self._solid):
            idx = np.flatnonzero(self._in_box(k, p) & ~out)
            if len(idx):
                out[idx] = self._inside(k, self._to_local(k, p[idx]))
        return out

    def masks(self, grid):
        """Rasterised obstacle masks Q_obs^k on a 3-D ``grid``.

        Parameters
        ----------
        grid : descswarm_geo.grid.Grid
            A 3-D grid.

        Returns
        -------
        scipy.sparse.csr_array of shape (K, G), float64
            Entry (k, c) is 1 iff the centre of cell c lies in the closed
            region of obstacle k (it agrees with :meth:`contains` at the cell
            centres); the row of a surface obstacle is empty.  Overlapping
            obstacles share cells.

        Examples
        --------
        >>> from descswarm_geo.grid import Grid
        >>> obs = MeshObstacles([box([0, 0, 0], [1, 1, 1])])
        >>> M = obs.masks(Grid([0, 0, 0], [2, 2, 2], 0.5))
        >>> M.shape, float(M.sum())
        ((1, 64), 8.0)
        """
        from scipy import sparse

        if getattr(grid, "dim", None) != 3:
            raise GeometryError(
                "masks: mesh obstacles need a 3-D grid, "
                f"got {getattr(grid, 'dim', type(grid).__name__)}-D"
            )
        rows, cols = [], []
        for k in np.flatnonzero(self._solid):
            cells = self._mask_cells(int(k), grid)
            rows.append(np.full(len(cells), k, dtype=np.int64))
            cols.append(cells)
        K, G = len(self), grid.size
        if rows:
            rows = np.concatenate(rows)
            cols = np.concatenate(cols)
        else:
            rows = cols = np.zeros(0, dtype=np.int64)
        M = sparse.csr_array((np.ones(len(rows)), (rows, cols)), shape=(K, G), dtype=np.float64)
        M.sum_duplicates()
        M.sort_indices()
        return M

    def measures(self) -> np.ndarray:
        """Volume of each obstacle ``(K,)`` in cubic metres (0 for a surface)."""
        return np.array(
            [
                volume(m, o, u) if s else 0.0
                for m, o, u, s in zip(self._meshes, self._origin, self._unit, self._solid)
            ],
            dtype=float,
        )

    def bounds(self) -> np.ndarray:
        """``(K, 2, 3)`` axis-aligned bounding boxes ``[lo, hi]`` per obstacle."""
        return np.stack([self._lo, self._hi], axis=1) if len(self) else np.zeros((0, 2, 3))

    def subset(self, indices) -> MeshObstacles:
        """The obstacles at ``indices`` (ints or a (K,) bool mask), in that order, as a new set."""
        idx = subset_indices(indices, len(self))
        return MeshObstacles([self._meshes[i] for i in idx], [self._names[i] for i in idx],
                             solid=self._solid[idx])

    # --------------------------------------------------------------- masks
    def _mask_cells(self, k: int, grid) -> np.ndarray:
        """Flat grid indices of cells whose centre lies in closed mesh k.

        The same crossing count as :meth:`_inside`, once per z column of cells
        in the mesh's box: each crossed triangle adds its orientation to every
        cell above its plane (by more than tol); cells within tol of the plane
        are on the surface.  Columns that pass within tol of a projected edge
        or vertex are ambiguous and their cells are decided by
        :meth:`_inside` point by point.  Cropped to the box in metres, counted
        in the local frame.
        """
        tol = self._tol[k]
        lo, hi = self._lo[k], self._hi[k]
        starts, centres = [], []
        for a in range(3):
            cen = grid.axis_centres(a)
            s = int(np.searchsorted(cen, lo[a] - tol, side="left"))
            e = int(np.searchsorted(cen, hi[a] + tol, side="right"))
            starts.append(s)
            centres.append(cen[s:e])
        nx, ny, nz = (len(c) for c in centres)
        if nx * ny * nz == 0:
            return np.zeros(0, dtype=np.int64)
        # the rest in the local frame (monotone, so the centres stay sorted)
        xs, ys, zs = ((c - self._origin[k, a]) / self._unit[k] for a, c in enumerate(centres))
        ambiguous = np.zeros(nx * ny, dtype=bool)
        on = np.zeros(nx * ny * nz, dtype=bool)
        wind = np.zeros((nx * ny, nz + 1), dtype=np.int64)
        for col, pos, delta, on_col, on_k in self._crossing(k).column_events(xs, ys, zs,
                                                                             ambiguous):
            on[on_col * nz + on_k] = True
            np.add.at(wind, (col, pos), delta)
        inside = (np.cumsum(wind, axis=1)[:, :nz] != 0).reshape(-1) | on

        amb = np.flatnonzero(ambiguous)
        if len(amb):
            ai, aj = np.divmod(amb, ny)
            pts = np.column_stack(
                [np.repeat(xs[ai], nz), np.repeat(ys[aj], nz), np.tile(zs, len(amb))]
            )
            flat = (amb[:, None] * nz + np.arange(nz)[None]).reshape(-1)
            inside[flat] = self._inside(k, pts)

        cells = np.flatnonzero(inside)
        ci, rem = np.divmod(cells, ny * nz)
        cj, ck = np.divmod(rem, nz)
        _, Ny, Nz = grid.shape
        return ((starts[0] + ci) * Ny + (starts[1] + cj)) * Nz + (starts[2] + ck)
