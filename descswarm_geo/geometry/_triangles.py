"""Exact triangle-surface kernels behind :mod:`descswarm_geo.geometry.mesh`.

Everything here works in a mesh's *local frame* (coordinates of order 1, see
``MeshObstacles``): closest points by a scan of candidate triangles,
the generalized winding number, and ray-crossing counts.  Vectors from the
query point to the corners are formed first, so results are accurate to
rounding relative to the distances involved, not to the coordinates.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

__all__ = [
    "Crossings",
    "NearestFaces",
    "chunks",
    "closest_relative",
    "expand",
    "local_frame",
    "winding_number",
]

#: elements per vectorised block (bounds temporary memory to a few tens of MB)
CHUNK = 1 << 18


def expand(counts: np.ndarray):
    """Enumerate ``(owner, local)`` for ``counts[o]`` items per owner ``o``."""
    counts = np.asarray(counts, dtype=np.int64)
    owner = np.repeat(np.arange(len(counts)), counts)
    first = np.cumsum(counts) - counts
    local = np.arange(int(counts.sum()), dtype=np.int64) - first[owner]
    return owner, local


def chunks(counts: np.ndarray):
    """Split owners into consecutive slices holding about ``CHUNK`` items each."""
    counts = np.asarray(counts, dtype=np.int64)
    if len(counts) == 0:
        return
    group = (np.cumsum(counts) - counts) // CHUNK
    cuts = np.flatnonzero(np.diff(group)) + 1
    bounds = np.concatenate([[0], cuts, [len(counts)]])
    for s, e in itertools.pairwise(bounds):
        yield slice(int(s), int(e))


def local_frame(lo: np.ndarray, hi: np.ndarray):
    """``(origin (3,), unit)`` of the local frame ``(x - origin) / unit`` of a box ``[lo, hi]``.

    ``unit`` is the power of two in ``(size, 2 size]`` (``size`` the largest
    side; 1 for a point), so dividing by it is exact; ``origin`` is the
    multiple of ``unit`` nearest the centre (0 for a mesh around the world
    origin), so local coordinates lie in ``[-1, 1]`` and ``x - origin`` is
    exact to rounding of the mesh's size (exact when ``x`` and ``origin`` are
    within a factor 2, as for a mesh far from the world origin).
    """
    size = float(np.max(hi - lo))
    unit = math.ldexp(1.0, math.frexp(size)[1]) if size > 0 else 1.0
    origin = unit * np.round(0.5 * (lo + hi) / unit)
    return origin + 0.0, unit  # + 0.0: no -0.0


def _dot(u, v):
    return np.einsum("mi,mi->m", u, v)


def _segment_relative(u, v):
    """Closest points ``(m, 3)`` of segments uv to the origin (corners relative to the query)."""
    e = v - u
    ee = _dot(e, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(ee > 0, -_dot(u, e) / ee, 0.0)
    return u + np.clip(t, 0.0, 1.0)[:, None] * e


def closest_relative(a, b, c):
    """Closest points of triangles to a query point, relative to it.

    Parameters
    ----------
    a, b, c : ndarray of shape (m, 3)
        Triangle corners minus the query point.

    Returns
    -------
    ndarray of shape (m, 3)
        Closest point of each triangle minus the query point; its norm is the
        distance.  The nearest of the three edges, or the projection onto the
        plane when it falls inside the triangle (every signed volume
        ``n . (a x b)``, ``n . (b x c)``, ``n . (c x a)`` >= 0); degenerate
        (zero-area) triangles are their edges.
    """
    best = _segment_relative(a, b)
    d2 = _dot(best, best)
    for u, v in ((b, c), (c, a)):
        r = _segment_relative(u, v)
        e2 = _dot(r, r)
        better = e2 < d2
        best[better] = r[better]
        d2[better] = e2[better]
    n = np.cross(b - a, c - a)
    nn = _dot(n, n)
    inside = (nn > 0) & (_dot(n, np.cross(a, b)) >= 0) & (_dot(n, np.cross(b, c)) >= 0) \
        & (_dot(n, np.cross(c, a)) >= 0)
    if inside.any():
        i = np.flatnonzero(inside)
        h = _dot(a[i], n[i])
        r = n[i] * (h / nn[i])[:, None]
        closer = h * h / nn[i] < d2[i]
        best[i[closer]] = r[closer]
    return best


class NearestFaces:
    """Exact nearest surface points of one triangle mesh, by a scan of candidate faces.

    The nearest vertex (a k-d tree) bounds each query's distance; every
    triangle whose bounding box meets the cube of that half-width around the
    query (an r-tree) is a candidate, and the true minimum over the candidates
    is taken (ties are equally near, so any of them is a nearest point).  Meant
    for queries next to the surface, where few triangles are candidates.

    Parameters
    ----------
    triangles : ndarray of shape (F, 3, 3)
        Triangle corners, in a frame with coordinates of order 1.
    """

    def __init__(self, triangles: np.ndarray):
        from scipy.spatial import cKDTree

        self.triangles = triangles
        self._vertices = cKDTree(np.unique(triangles.reshape(-1, 3), axis=0))
        self._boxes = None

    def _tree(self):
        if self._boxes is None:
            import rtree

            tri = self.triangles
            boxes = np.hstack([tri.min(axis=1), tri.max(axis=1)])
            prop = rtree.index.Property(dimension=3)
            self._boxes = rtree.index.Index(
                ((f, boxes[f], None) for f in range(len(boxes))), properties=prop
            )
        return self._boxes

    def _candidates(self, q: np.ndarray):
        """Candidate faces (flat) and their count per query."""
        bound = self._vertices.query(q)[0]
        # widen by a few ulps of the query so rounding in q +- bound never drops a face
        pad = bound * (1.0 + 1e-12) + 1e-15 * (1.0 + np.abs(q).max(axis=1))
        lo, hi = q - pad[:, None], q + pad[:, None]
        tree = self._tree()
        try:
            faces, counts = tree.intersection_v(lo, hi)
        except AttributeError:  # rtree < 1.4: one query per point
            hits = [
                np.fromiter(tree.intersection(np.concatenate([a, b])), dtype=np.int64)
                for a, b in zip(lo, hi)
            ]
            counts = np.array([len(h) for h in hits], dtype=np.int64)
            faces = np.concatenate(hits) if hits else np.zeros(0, dtype=np.int64)
        return np.asarray(faces, dtype=np.int64), np.asarray(counts, dtype=np.int64)

    def closest(self, q: np.ndarray):
        """Nearest surface points ``(n, 3)`` and distances ``(n,)`` of queries ``q (n, 3)``."""
        n = len(q)
        c = np.empty((n, 3))
        d = np.empty(n)
        if n == 0:
            return c, d
        faces, counts = self._candidates(q)
        missing = np.flatnonzero(counts == 0)  # cannot happen (the nearest vertex's faces qualify)
        first = np.cumsum(counts) - counts
        tri = self.triangles
        for part in chunks(counts):
            owner, local = expand(counts[part])
            row = owner + part.start
            f = faces[first[row] + local]
            p = q[row]
            r = closest_relative(tri[f, 0] - p, tri[f, 1] - p, tri[f, 2] - p)
            d2 = _dot(r, r)
            order = np.lexsort((d2, row))  # per query, nearest candidate first
            head = np.flatnonzero(np.r_[True, row[order][1:] != row[order][:-1]])
            pick = order[head]
            c[row[pick]] = p[pick] + r[pick]
            d[row[pick]] = np.sqrt(d2[pick])
        for j in missing:  # a full scan, for safety
            p = q[j]
            r = closest_relative(tri[:, 0] - p, tri[:, 1] - p, tri[:, 2] - p)
            d2 = _dot(r, r)
            i = int(np.argmin(d2))
            c[j] = p + r[i]
            d[j] = np.sqrt(d2[i])
        return c, d


def winding_number(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalized winding number of a triangle surface at points.

    Parameters
    ----------
    triangles : ndarray of shape (F, 3, 3)
        Triangle corners.
    points : ndarray of shape (N, 3)
        Query points.

    Returns
    -------
    ndarray of shape (N,)
        ``(1/4 pi) sum_f Omega_f``, with the signed solid angle ``Omega_f`` of
        Van Oosterom and Strackee (1983).  For a closed outward surface it is
        1 inside and 0 outside (an integer away from the surface).
    """
    n, F = len(points), len(triangles)
    out = np.zeros(n)
    if n == 0 or F == 0:
        return out
    A, B, C = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    step = max(1, CHUNK // F)
    for s in range(0, n, step):
        p = points[s : s + step, None, :]
        a, b, c = A - p, B - p, C - p
        la = np.sqrt(np.einsum("mfi,mfi->mf", a, a))
        lb = np.sqrt(np.einsum("mfi,mfi->mf", b, b))
        lc = np.sqrt(np.einsum("mfi,mfi->mf", c, c))
        det = np.einsum("mfi,mfi->mf", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("mfi,mfi->mf", a, b) * lc
            + np.einsum("mfi,mfi->mf", b, c) * la
            + np.einsum("mfi,mfi->mf", c, a) * lb
        )
        out[s : s + step] = np.arctan2(det, den).sum(axis=1)
    return out / (2.0 * np.pi)


class Crossings:
    """Exact crossing tests of vertical (z) rays with the triangles of one mesh.

    A ray through ``(x, y)`` crosses triangle t robustly when its distance to
    each of t's projected edge lines is > ``tol`` and it lies on the inner side
    of all three; it is *near* t (ambiguous: it may graze an edge or vertex)
    when some distance is <= ``tol``.  A 2-D bucket index over the projected
    triangle boxes (inflated by ``tol``) finds the candidates of a ray.
    """

    def __init__(self, triangles: np.ndarray, tol: float):
        self.tol = tol
        tri = triangles
        self.a = np.ascontiguousarray(tri[:, 0])
        # corner by corner: a reduction over the middle axis of (F, 3, 3) is ~7x slower
        self.tmin = np.minimum(np.minimum(tri[:, 0], tri[:, 1]), tri[:, 2])
        self.tmax = np.maximum(np.maximum(tri[:, 0], tri[:, 1]), tri[:, 2])
        self.start = np.ascontiguousarray(tri[:, :, :2])  # (F, 3, 2): A, B, C
        self.edge = np.roll(tri, -1, axis=1)[:, :, :2] - self.start  # AB, BC, CA
        self.length = np.sqrt(np.einsum("fei,fei->fe", self.edge, self.edge))
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        self.zsign = np.sign(normal[:, 2]).astype(np.int64)
        with np.errstate(divide="ignore", invalid="ignore"):
            # unit normal oriented upwards (n_z >= 0), so height > 0 means above
            self.up = normal * (self.zsign / np.linalg.norm(normal, axis=1))[:, None]
        self._index = None

    def edge_test(self, q: np.ndarray, t: np.ndarray):
        """``near, inside`` (both ``(n,)`` bool) for rays at ``q (n, 2)`` and triangles ``t``."""
        rel = q[:, None, :] - self.start[t]
        edge = self.edge[t]
        cross = edge[:, :, 0] * rel[:, :, 1] - edge[:, :, 1] * rel[:, :, 0]
        L = self.length[t]
        with np.errstate(divide="ignore", invalid="ignore"):
            line = np.where(
                L > self.tol, np.abs(cross) / L, np.sqrt(np.einsum("nei,nei->ne", rel, rel))
            )
        near = np.any(line <= self.tol, axis=1)
        z = self.zsign[t]
        inside = ~near & (z != 0) & np.all(np.sign(cross) == z[:, None], axis=1)
        return near, inside

    def column_events(self, xs, ys, zs, ambiguous):
        """The crossings of the z columns of a box of cells with the triangles, chunk by chunk.

        ``xs, ys, zs``: the sorted cell centres of the box along each axis (local frame);
        column ``i * len(ys) + j`` is the ray through ``(xs[i], ys[j])``.  ``ambiguous``
        ``(len(xs) * len(ys),)`` bool is set where a column passes within tol of a projected
        edge or vertex (its cells are to be decided point by point).

        Yields
        ------
        col, pos, delta : ndarray of shape (n,)
            For each robust (triangle, column) crossing: the winding number of the cells
            ``pos ..`` of column ``col`` changes by ``delta`` (the cells above the triangle's
            plane by more than tol; crossing a face upwards changes it by ``-sign(n_z)``).
        on_col, on_k : ndarray of shape (n_on,)
            Cells ``(column, z index)`` within tol of a crossed triangle's plane (on the
            surface).
        """
        tol = self.tol
        ny = len(ys)
        i0 = np.searchsorted(xs, self.tmin[:, 0] - tol, side="left")
        i1 = np.searchsorted(xs, self.tmax[:, 0] + tol, side="right")
        j0 = np.searchsorted(ys, self.tmin[:, 1] - tol, side="left")
        j1 = np.searchsorted(ys, self.tmax[:, 1] + tol, side="right")
        nj = j1 - j0
        counts = np.maximum(i1 - i0, 0) * np.maximum(nj, 0)
        for part in chunks(counts):
            owner, local = expand(counts[part])
            t = owner + part.start
            ii = i0[t] + local // nj[t]
            jj = j0[t] + local % nj[t]
            col = ii * ny + jj
            q = np.stack([xs[ii], ys[jj]], axis=1)
            near, cross = self.edge_test(q, t)
            ambiguous[col[near]] = True
            if not cross.any():
                continue
            t, col, q = t[cross], col[cross], q[cross]
            # only cells within the triangle's z extent need the plane test
            kz0 = np.searchsorted(zs, self.tmin[t, 2] - tol, side="left")
            kz1 = np.searchsorted(zs, self.tmax[t, 2] + tol, side="right")
            span = kz1 - kz0
            above = np.zeros(len(t), dtype=np.int64)
            on_col, on_k = [], []
            for sub in chunks(span):
                o, m = expand(span[sub])
                o = o + sub.start
                kz = kz0[o] + m
                h = self.height(np.column_stack([q[o], zs[kz]]), t[o])
                hit = np.abs(h) <= tol
                on_col.append(col[o[hit]])
                on_k.append(kz[hit])
                np.add.at(above, o, h > tol)
            empty = np.zeros(0, dtype=np.int64)
            yield (col, kz1 - above, -self.zsign[t],
                   np.concatenate(on_col) if on_col else empty,
                   np.concatenate(on_k) if on_k else empty)

    def height(self, p: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Signed distance ``(n,)`` of points ``p (n, 3)`` above the planes of triangles ``t``."""
        return np.einsum("ni,ni->n", self.up[t], p - self.a[t])

    def counts(self, p: np.ndarray):
        """Crossings of the upward rays from local points ``p (n, 3)``, by the numba kernel.

        Returns
        -------
        wind : ndarray of shape (n,), int64
            Oriented count (``zsign``) of the triangles crossed above the
            point by more than ``tol``.
        on : ndarray of shape (n,), bool
            A crossed triangle's plane passes within ``tol`` of the point.
        ambiguous : ndarray of shape (n,), bool
            The ray passes within ``tol`` of a projected edge or vertex of a
            candidate triangle (its count is not to be trusted).
        """
        from ._bvh import ray_counts

        p = np.ascontiguousarray(p, dtype=float)
        n = len(p)
        wind = np.zeros(n, dtype=np.int64)
        on = np.zeros(n, dtype=bool)
        ambiguous = np.zeros(n, dtype=bool)
        if n == 0:
            return wind, on, ambiguous
        if self._index is None:
            self._build_index()
        lo, h, shape, indptr, tris = self._index
        ray_counts(p, lo, float(h), shape, indptr, tris, self.start, self.edge, self.length,
                   self.zsign, self.up, self.a, float(self.tol), wind, on, ambiguous)
        return wind, on, ambiguous

    def counts_naive(self, p: np.ndarray):
        """:meth:`counts` in vectorised NumPy (the reference the kernel is tested against)."""
        n = len(p)
        wind = np.zeros(n, dtype=np.int64)
        on = np.zeros(n, dtype=bool)
        ambiguous = np.zeros(n, dtype=bool)
        for ray, t in self.candidates(p[:, :2]):
            near, cross = self.edge_test(p[ray, :2], t)
            ambiguous[ray[near]] = True
            ray, t = ray[cross], t[cross]
            h = self.height(p[ray], t)
            on[ray[np.abs(h) <= self.tol]] = True
            below = h < -self.tol  # the triangle is crossed above the point
            np.add.at(wind, ray[below], self.zsign[t[below]])
        return wind, on, ambiguous

    def _build_index(self):
        tol = self.tol
        lo = self.tmin[:, :2].min(axis=0) - tol
        hi = self.tmax[:, :2].max(axis=0) + tol
        F = len(self.a)
        ext = self.tmax[:, :2] - self.tmin[:, :2]
        h = float(np.median(ext.max(axis=1)))
        area = float(np.prod(hi - lo))
        h = max(h, np.sqrt(area / (4.0 * F)), float((hi - lo).max()) / 4096.0, tol)
        shape = np.maximum(1, np.ceil((hi - lo) / h)).astype(np.int64)
        b0 = np.clip(np.floor((self.tmin[:, :2] - tol - lo) / h), 0, shape - 1).astype(np.int64)
        b1 = np.clip(np.floor((self.tmax[:, :2] + tol - lo) / h), 0, shape - 1).astype(np.int64)
        nb = b1 - b0 + 1
        owner, local = expand(nb[:, 0] * nb[:, 1])
        bucket = (
            (b0[owner, 0] + local // nb[owner, 1]) * shape[1] + b0[owner, 1] + local % nb[owner, 1]
        )
        order = np.argsort(bucket, kind="stable")
        indptr = np.zeros(int(shape.prod()) + 1, dtype=np.int64)
        np.add.at(indptr, bucket + 1, 1)
        self._index = (lo, h, shape, np.cumsum(indptr), owner[order])

    def candidates(self, q: np.ndarray):
        """Yield ``(ray, triangle)`` index pairs, in blocks, for rays at ``q (n, 2)``."""
        if self._index is None:
            self._build_index()
        lo, h, shape, indptr, tris = self._index
        b = np.floor((q - lo) / h)
        valid = np.all((b >= 0) & (b < shape), axis=1)
        bucket = np.where(valid, (b[:, 0] * shape[1] + b[:, 1]), 0).astype(np.int64)
        counts = np.where(valid, indptr[bucket + 1] - indptr[bucket], 0)
        for part in chunks(counts):
            owner, local = expand(counts[part])
            ray = owner + part.start
            yield ray, tris[indptr[bucket[ray]] + local]
