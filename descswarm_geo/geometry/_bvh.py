"""A bounding-volume hierarchy over one mesh's triangles, queried in numba.

Built once per mesh (:class:`TriangleBVH`, kept by ``MeshObstacles`` across
calls) and queried for all points in one call:

* :func:`nearest_faces` -- exact nearest surface points: a depth-first
  traversal, nearer child first, pruned by the box distance, with the closest
  point of each leaf triangle computed as :func:`._triangles.closest_relative`
  does (corners relative to the query, the nearest edge or the projection
  inside the triangle), so the answer is the true minimum over all triangles.
* :func:`ray_counts` -- the upward z-ray crossing count of
  :meth:`._triangles.Crossings.counts` (the same bucket index, edge test and
  plane height, in the same arithmetic).

The tree is implicit: a complete binary tree over ``L = 2**depth`` leaves,
node ``i`` has children ``2 i`` and ``2 i + 1``, leaves are nodes ``L .. 2 L - 1``
and leaf ``l`` holds the sorted triangles ``start[l] .. start[l + 1] - 1``
(between ``LEAF / 2`` and ``LEAF`` of them).  Each node's triangles are split
at its middle leaf along the longest axis of their centroids (median split).
The kernels are serial, cached (``cache=True``) and never use fastmath.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["LEAF", "TriangleBVH", "nearest_faces", "ray_counts"]

#: most triangles per leaf
LEAF = 4
#: numba options: serial, cached, exact IEEE arithmetic (no fastmath)
_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


class TriangleBVH:
    """The implicit median-split tree over triangles ``(F, 3, 3)`` (F >= 1).

    Attributes
    ----------
    order : ndarray of shape (F,)
        Input face index of each sorted triangle.
    triangles : ndarray of shape (F, 3, 3)
        The triangles in tree order.
    lo, hi : ndarray of shape (2 L, 3)
        Node boxes (row 0 unused).
    tri_lo, tri_hi : ndarray of shape (F, 3)
        Boxes of the sorted triangles.
    start : ndarray of shape (L + 1,)
        First sorted triangle of each leaf.

    Examples
    --------
    >>> tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 1], [1, 0, 1], [0, 1, 1]]])
    >>> c, d, face = TriangleBVH(tri).nearest(np.array([[0.25, 0.25, 0.75]]))
    >>> c.tolist(), d.tolist(), face.tolist()
    ([[0.25, 0.25, 1.0]], [0.25], [1])
    """

    def __init__(self, triangles: np.ndarray):
        tri = np.asarray(triangles, dtype=float)
        F = len(tri)
        depth = max(0, math.ceil(math.log2(max(1.0, F / LEAF))))
        L = 1 << depth
        start = (np.arange(L + 1, dtype=np.int64) * F) // L
        centroid = tri.mean(axis=1)
        perm = np.arange(F)
        for level in range(depth):  # sort each node's range along its longest centroid axis
            bounds = start[:: L >> level]  # node ranges at this level
            seg = np.repeat(np.arange(len(bounds) - 1), np.diff(bounds))
            c = centroid[perm]
            first = bounds[:-1]
            ext = np.maximum.reduceat(c, first, axis=0) - np.minimum.reduceat(c, first, axis=0)
            axis = np.argmax(ext, axis=1)
            perm = perm[np.lexsort((c[np.arange(F), axis[seg]], seg))]
        self.order = perm
        self.triangles = np.ascontiguousarray(tri[perm])
        self.tri_lo = np.ascontiguousarray(self.triangles.min(axis=1))
        self.tri_hi = np.ascontiguousarray(self.triangles.max(axis=1))
        lo = np.full((2 * L, 3), np.inf)
        hi = np.full((2 * L, 3), -np.inf)
        lo[L:] = np.minimum.reduceat(self.tri_lo, start[:-1], axis=0)
        hi[L:] = np.maximum.reduceat(self.tri_hi, start[:-1], axis=0)
        for level in range(depth - 1, -1, -1):
            i = np.arange(1 << level, 2 << level)
            lo[i] = np.minimum(lo[2 * i], lo[2 * i + 1])
            hi[i] = np.maximum(hi[2 * i], hi[2 * i + 1])
        self.lo, self.hi, self.start = lo, hi, start

    def nearest(self, q: np.ndarray):
        """Nearest points ``(n, 3)``, distances ``(n,)`` and face indices ``(n,)`` of ``q``."""
        q = np.ascontiguousarray(q, dtype=float)
        n = len(q)
        c = np.empty((n, 3))
        d2 = np.empty(n)
        face = np.empty(n, dtype=np.int64)
        if n:
            nearest_faces(q, self.triangles, self.tri_lo, self.tri_hi, self.lo, self.hi,
                          self.start, c, d2, face)
        return c, np.sqrt(d2), self.order[face]


@nb.njit(**_JIT)
def _box_d2(lo, hi, node, px, py, pz):
    """Squared distance from a point to box ``node`` of ``lo, hi`` (0 inside)."""
    gx = max(lo[node, 0] - px, px - hi[node, 0], 0.0)
    gy = max(lo[node, 1] - py, py - hi[node, 1], 0.0)
    gz = max(lo[node, 2] - pz, pz - hi[node, 2], 0.0)
    return gx * gx + gy * gy + gz * gz


@nb.njit(**_JIT)
def _segment(ux, uy, uz, vx, vy, vz):
    """Closest point of segment uv to the origin (``_triangles._segment_relative``)."""
    ex, ey, ez = vx - ux, vy - uy, vz - uz
    ee = ex * ex + ey * ey + ez * ez
    t = -(ux * ex + uy * ey + uz * ez) / ee if ee > 0 else 0.0
    t = min(max(t, 0.0), 1.0)
    return ux + t * ex, uy + t * ey, uz + t * ez


@nb.njit(**_JIT)
def _closest_relative(ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point of triangle abc to the origin, and its squared norm
    (``_triangles.closest_relative`` for one triangle)."""
    rx, ry, rz = _segment(ax, ay, az, bx, by, bz)
    d2 = rx * rx + ry * ry + rz * rz
    sx, sy, sz = _segment(bx, by, bz, cx, cy, cz)
    e2 = sx * sx + sy * sy + sz * sz
    if e2 < d2:
        rx, ry, rz, d2 = sx, sy, sz, e2
    sx, sy, sz = _segment(cx, cy, cz, ax, ay, az)
    e2 = sx * sx + sy * sy + sz * sz
    if e2 < d2:
        rx, ry, rz, d2 = sx, sy, sz, e2
    # n = (b - a) x (c - a)
    ux, uy, uz = bx - ax, by - ay, bz - az
    vx, vy, vz = cx - ax, cy - ay, cz - az
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    nn = nx * nx + ny * ny + nz * nz
    if nn > 0:
        # signed volumes n . (a x b), n . (b x c), n . (c x a)
        s1 = nx * (ay * bz - az * by) + ny * (az * bx - ax * bz) + nz * (ax * by - ay * bx)
        s2 = nx * (by * cz - bz * cy) + ny * (bz * cx - bx * cz) + nz * (bx * cy - by * cx)
        s3 = nx * (cy * az - cz * ay) + ny * (cz * ax - cx * az) + nz * (cx * ay - cy * ax)
        if s1 >= 0 and s2 >= 0 and s3 >= 0:
            h = ax * nx + ay * ny + az * nz
            if h * h / nn < d2:
                f = h / nn
                rx, ry, rz = nx * f, ny * f, nz * f
                d2 = rx * rx + ry * ry + rz * rz
    return rx, ry, rz, d2


@nb.njit(**_JIT)
def nearest_faces(points, triangles, tri_lo, tri_hi, lo, hi, start, out_point, out_d2, out_face):
    """Exact nearest points of ``points (n, 3)`` on a :class:`TriangleBVH`'s triangles.

    Fills ``out_point (n, 3)``, ``out_d2 (n,)`` (squared distances) and
    ``out_face (n,)`` (sorted triangle index).  A subtree or a triangle is
    skipped only when its box is farther than the best distance so far, so the
    result is the minimum over every triangle (the first one found among
    equally near ones).
    """
    leaves = len(start) - 1
    stack = np.empty(128, dtype=np.int64)  # nodes to visit, and their box distances
    stack_d2 = np.empty(128)
    for i in range(len(points)):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        best, bx, by, bz, bf = np.inf, np.nan, np.nan, np.nan, -1
        stack[0], stack_d2[0] = 1, 0.0
        top = 1
        while top > 0:
            top -= 1
            node = stack[top]
            if stack_d2[top] > best:
                continue
            if node >= leaves:
                leaf = node - leaves
                for t in range(start[leaf], start[leaf + 1]):
                    if _box_d2(tri_lo, tri_hi, t, px, py, pz) > best:
                        continue
                    rx, ry, rz, d2 = _closest_relative(
                        triangles[t, 0, 0] - px, triangles[t, 0, 1] - py, triangles[t, 0, 2] - pz,
                        triangles[t, 1, 0] - px, triangles[t, 1, 1] - py, triangles[t, 1, 2] - pz,
                        triangles[t, 2, 0] - px, triangles[t, 2, 1] - py, triangles[t, 2, 2] - pz,
                    )
                    if d2 < best:
                        best, bx, by, bz, bf = d2, px + rx, py + ry, pz + rz, t
                continue
            left, right = 2 * node, 2 * node + 1
            dl = _box_d2(lo, hi, left, px, py, pz)
            dr = _box_d2(lo, hi, right, px, py, pz)
            if dl <= dr:
                near, far, d_near, d_far = left, right, dl, dr
            else:
                near, far, d_near, d_far = right, left, dr, dl
            if d_far <= best:  # pushed first, so visited after the nearer child
                stack[top], stack_d2[top] = far, d_far
                top += 1
            if d_near <= best:
                stack[top], stack_d2[top] = near, d_near
                top += 1
        out_point[i, 0], out_point[i, 1], out_point[i, 2] = bx, by, bz
        out_d2[i] = best
        out_face[i] = bf


@nb.njit(**_JIT)
def ray_counts(points, lo, h, shape, indptr, tris, start, edge, length, zsign, up, corner, tol,
               wind, on, ambiguous):
    """Upward z-ray crossings of ``points (n, 3)`` through one mesh's bucket index.

    The arguments are those of :class:`._triangles.Crossings` (``start``,
    ``edge``, ``length``, ``zsign``, ``up``, ``corner`` = ``a``, ``tol``) and
    its bucket index (``lo``, ``h``, ``shape``, ``indptr``, ``tris``).  Fills
    ``wind (n,)`` (oriented count of triangles crossed above the point by more
    than tol), ``on (n,)`` (a crossed triangle's plane within tol) and
    ``ambiguous (n,)`` (the ray passes within tol of a projected edge or
    vertex), exactly as :meth:`._triangles.Crossings.counts`.
    """
    for i in range(len(points)):
        qx, qy, qz = points[i, 0], points[i, 1], points[i, 2]
        b0 = np.floor((qx - lo[0]) / h)
        b1 = np.floor((qy - lo[1]) / h)
        if not (b0 >= 0 and b0 < shape[0] and b1 >= 0 and b1 < shape[1]):
            continue
        bucket = np.int64(b0 * shape[1] + b1)
        for j in range(indptr[bucket], indptr[bucket + 1]):
            t = tris[j]
            z = zsign[t]
            near = False
            agree = True
            for e in range(3):
                rx, ry = qx - start[t, e, 0], qy - start[t, e, 1]
                ex, ey = edge[t, e, 0], edge[t, e, 1]
                cr = ex * ry - ey * rx
                L = length[t, e]
                line = abs(cr) / L if L > tol else math.sqrt(rx * rx + ry * ry)
                if line <= tol:
                    near = True
                if not ((cr > 0 and z > 0) or (cr < 0 and z < 0)):
                    agree = False
            if near:
                ambiguous[i] = True
                continue
            if z == 0 or not agree:
                continue
            hgt = (up[t, 0] * (qx - corner[t, 0]) + up[t, 1] * (qy - corner[t, 1])
                   + up[t, 2] * (qz - corner[t, 2]))
            if abs(hgt) <= tol:
                on[i] = True
            elif hgt < -tol:
                wind[i] += z
