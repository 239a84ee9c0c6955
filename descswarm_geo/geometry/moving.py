r"""Obstacles that move: :class:`MovingObstacles`, an obstacle set at a time t.

The geometry is built once, at the map pose.  A query at time t moves the
*query points* into each moving obstacle's map frame
(:func:`~.motion.world_to_body`), asks the static backend (shapely in 2-D,
FCL in 3-D) and moves the nearest points back, so a step costs a rigid
transform of the points near each moving obstacle, never a rebuilt polygon,
BVH or tree.  Distances are invariant under the rigid transform.

Masks are kept per grid and updated as the obstacles move: each moving
obstacle's cells are recomputed on the cells of its bounding box at the new
pose (the cell centres moved into its frame and tested there, the same closed-
region test as the backend's ``contains``), and :meth:`MovingObstacles.mask_changes`
says which cells entered or left each footprint, so the controller updates
its grid state on those cells only (``docs/moving-obstacles.md``).

Examples
--------
>>> from descswarm_geo.geometry.planar import PolygonObstacles, box
>>> from descswarm_geo.geometry.motion import ConstantVelocity
>>> static = PolygonObstacles([box([0, 0], [1, 1]), box([5, 0], [6, 1])], ["cart", "wall"])
>>> law = ConstantVelocity(np.array([0.5, 0.5]), velocity=np.array([1.0, 0.0]))
>>> obs = MovingObstacles(static, [law, None])
>>> obs.set_time(2.0)
>>> obs.signed_distance(np.array([[2.5, 0.5], [4.0, 0.5]])).tolist()
[-0.5, 1.0]
>>> obs.poses().tolist()
[[2.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .base import NearestPoints, ObstacleSet, empty_nearest, subset_indices
from .motion import Motion, body_to_world, world_to_body

__all__ = ["MaskChange", "MovingObstacles", "posed_bounds"]


def posed_bounds(lo, hi, ref, pose) -> np.ndarray:
    """World box ``(2, m)`` that holds the box ``[lo, hi]`` moved by ``pose``."""
    m = lo.shape[0]
    bits = (np.arange(2**m)[:, None] >> np.arange(m)[None]) & 1
    corners = np.where(bits == 1, hi[None], lo[None])
    w = body_to_world(corners, ref, pose)
    return np.stack([w.min(axis=0), w.max(axis=0)])


@dataclass(frozen=True, eq=False)
class MaskChange:
    """What one move did to the masks on a grid.

    Attributes
    ----------
    masks : scipy.sparse.csr_array of shape (K, G)
        The masks at the new time.
    rows : ndarray of shape (C,), int
        The obstacles whose footprint changed.
    entered, left : list of ndarray of int, length C
        Flat cells that entered / left the footprint of each of ``rows``.
    """

    masks: object
    rows: np.ndarray
    entered: list
    left: list

    @property
    def cells(self) -> np.ndarray:
        """Every cell whose mask entry changed, sorted, unique ``(n,)``."""
        parts = self.entered + self.left
        if not parts:
            return np.zeros(0, dtype=np.int64)
        return np.unique(np.concatenate(parts)).astype(np.int64)


def _edges(geom) -> np.ndarray:
    """``(E, 2, 2)`` edges of every ring (exteriors and holes) of a polygonal region."""
    import shapely

    parts = []
    for ring in shapely.get_rings(shapely.get_parts(geom)):
        c = shapely.get_coordinates(ring)
        parts.append(np.stack([c[:-1], c[1:]], axis=1))
    return np.concatenate(parts) if parts else np.zeros((0, 2, 2))


def scanline_cells(edges, grid) -> list:
    """Flat cells (sorted) whose centre lies in each region bounded by ``edges``.

    See :func:`scanline_keys`; returns one array per region, list of length B.
    """
    B = len(edges)
    key = scanline_keys(edges, grid)
    G = int(grid.size)
    split = np.searchsorted(key, np.arange(1, B) * G)
    return [part - k * G for k, part in enumerate(np.split(key, split))]


def scanline_keys(edges, grid) -> np.ndarray:
    """Cells whose centre lies in each region bounded by ``edges``, as sorted keys.

    Parameters
    ----------
    edges : sequence of ndarray of shape (E_b, 2, 2), length B
        The ring edges (exteriors and holes) of each region, world coordinates.
    grid : Grid
        A 2-D grid.

    Returns
    -------
    ndarray of int64
        ``b * G + c`` for every cell c in region b, sorted (so grouped by region).

    Notes
    -----
    Even-odd rule along each grid row: every edge is crossed by the rows whose
    centre height lies in its y-range (half-open, so a vertex counts once);
    sorted by (region, row, x), each row's crossings pair up into the
    x-intervals inside (a closed ring crosses a row an even number of times),
    and the cells whose centre lies in an interval (ends included) are in.
    The work is the (edge, row) crossings plus the cells returned, not the
    cells of the regions' boxes.  Centres exactly on a horizontal edge may
    fall either way (the backends count the boundary in).
    """
    empty = np.zeros(0, dtype=np.int64)
    B = len(edges)
    if B == 0 or not sum(len(e) for e in edges):
        return empty
    seg = np.concatenate([np.asarray(e, dtype=float).reshape(-1, 2, 2) for e in edges])
    region = np.repeat(np.arange(B), [len(e) for e in edges])
    glo, step = np.asarray(grid.lo, float), np.asarray(grid.step, float)
    nx, ny = (int(v) for v in grid.shape)
    xa, ya, xb, yb = seg[:, 0, 0], seg[:, 0, 1], seg[:, 1, 0], seg[:, 1, 1]
    lo, hi = np.minimum(ya, yb), np.maximum(ya, yb)
    # candidate rows, one wider each way; the exact test below is on the rows' own centres
    j0 = np.clip(np.ceil((lo - glo[1]) / step[1] - 0.5) - 1, 0, ny).astype(np.int64)
    j1 = np.clip(np.ceil((hi - glo[1]) / step[1] - 0.5) + 1, 0, ny).astype(np.int64)
    count = np.maximum(j1 - j0, 0)
    e = np.repeat(np.arange(seg.shape[0]), count)
    j = j0[e] + np.arange(e.size) - np.repeat(np.cumsum(count) - count, count)
    y = glo[1] + (j + 0.5) * step[1]
    hit = (y >= lo[e]) & (y < hi[e])
    e, j, y = e[hit], j[hit], y[hit]
    if not e.size:
        return empty
    x = xa[e] + (y - ya[e]) / (yb[e] - ya[e]) * (xb[e] - xa[e])
    order = np.lexsort((x, j, region[e]))
    x, j, own = x[order], j[order], region[e][order]
    a, b, j, own = x[0::2], x[1::2], j[0::2], own[0::2]
    i_lo = np.clip(np.ceil((a - glo[0]) / step[0] - 0.5), 0, nx).astype(np.int64)
    i_hi = np.clip(np.floor((b - glo[0]) / step[0] - 0.5) + 1, 0, nx).astype(np.int64)
    length = np.maximum(i_hi - i_lo, 0)
    total = int(length.sum())
    if total == 0:
        return empty
    which = np.repeat(np.arange(length.size), length)
    i = i_lo[which] + np.arange(total) - np.repeat(np.cumsum(length) - length, length)
    return np.sort(own[which].astype(np.int64) * int(grid.size) + i * ny + j[which])


def _members(a, b):
    """``(len(a),)`` bool: which of the sorted ``a`` are in the sorted ``b``."""
    if b.size == 0:
        return np.zeros(a.size, dtype=bool)
    i = np.minimum(np.searchsorted(b, a), b.size - 1)
    return b[i] == a


class _GridState:
    """The masks of one grid: static rows once, each moving obstacle's cells and their pose."""

    def __init__(self, static_rows, moving_cells, poses):
        self.static_rows = static_rows  # list of (n,) int per obstacle (empty for moving ones)
        self.moving_cells = moving_cells  # dict k -> (n,) int, sorted
        self.poses = poses  # (K, m + 1): the poses the cells are for


class MovingObstacles(ObstacleSet):
    """K obstacles, some of which move by a pose law; every query is at the current time.

    Parameters
    ----------
    static : ObstacleSet
        The K obstacles at their map pose (:class:`~.planar.PolygonObstacles`
        or :class:`~.mesh.MeshObstacles`; any set with ``subset``).
    motions : sequence of Motion or None, length K
        The pose law of each obstacle (None: it does not move).
    t : float, optional
        The initial time (default 0).

    Notes
    -----
    Nearest points, signed distances and containment are those of the same
    geometry built at the pose (to rounding of the transform); masks are
    rasterised at the cell centres as the backends do.  :meth:`subset` keeps
    the laws and the time.  The current poses are :meth:`poses`.
    """

    def __init__(self, static: ObstacleSet, motions, *, t: float = 0.0):
        motions = list(motions)
        if len(motions) != len(static):
            raise ConfigError(
                f"motions: expected {len(static)} entries (one per obstacle), got {len(motions)}"
            )
        for k, law in enumerate(motions):
            if law is not None and (not isinstance(law, Motion) or law.dim != static.dim):
                raise ConfigError(
                    f"motions[{k}]: expected a {static.dim}-D Motion or None, got {law!r}"
                )
        self.dim = static.dim
        self.static = static
        self.motions = tuple(motions)
        self.moving = np.array([k for k, law in enumerate(motions) if law is not None],
                               dtype=np.intp)
        self.still = np.array([k for k, law in enumerate(motions) if law is None], dtype=np.intp)
        self._still_set = static.subset(self.still) if self.still.size else None
        self._single = {int(k): static.subset([int(k)]) for k in self.moving}
        b = static.bounds() if len(static) else np.zeros((0, 2, self.dim))
        self._body_bounds = b
        self._ref = {int(k): motions[k].reference for k in self.moving}
        # radius of a ball about the reference point that holds the obstacle (for the culls)
        self._radius = {}
        for k in self.moving:
            lo, hi, ref = b[k, 0], b[k, 1], self._ref[int(k)]
            far = np.maximum(np.abs(lo - ref), np.abs(hi - ref))
            self._radius[int(k)] = float(np.linalg.norm(far))
        self._ref_array = np.array([self._ref[int(k)] for k in self.moving]).reshape(-1, self.dim)
        self._radius_array = np.array([self._radius[int(k)] for k in self.moving], dtype=float)
        # 2-D polygons: the moving obstacles' pairs in one vectorised call
        self._pairwise = self.dim == 2 and hasattr(static, "pair_nearest")
        self._grids = weakref.WeakKeyDictionary()
        self._ones = np.ones(0)
        # 2-D: each moving obstacle's ring edges in its map frame (masks by scanline)
        self._edges = {int(k): _edges(static.geoms[k]) for k in self.moving} \
            if self.dim == 2 else {}
        self.t = None
        self.set_time(t)

    # ------------------------------------------------------------- time
    def set_time(self, t: float):
        """Move every obstacle to its pose at time ``t``."""
        t = float(t)
        if not np.isfinite(t):
            raise ConfigError(f"t: must be finite, got {t}")
        self.t = t
        self._poses = self.poses_at(t)

    def set_poses(self, poses):
        """Put the obstacles at given poses ``(K, m + 1)`` (e.g. a run's recorded
        ``obstacle_pose``); the time is then unknown (nan)."""
        p = np.asarray(poses, dtype=float)
        if p.shape != self._poses.shape or not np.all(np.isfinite(p)):
            raise ConfigError(f"poses: expected finite numbers of shape {self._poses.shape}, "
                              f"got {p.shape}")
        self.t = float("nan")
        self._poses = p.copy()

    def poses_at(self, t) -> np.ndarray:
        """Poses ``(K, m + 1)`` at time ``t`` (zeros for the static obstacles)."""
        out = np.zeros((len(self.static), self.dim + 1))
        for k in self.moving:
            out[k] = self.motions[k].pose(t)
        return out

    def poses(self) -> np.ndarray:
        """The current poses ``(K, m + 1)``: ``(dx, dy(, dz), yaw)`` per obstacle."""
        return self._poses.copy()

    def speed_bound(self, k: int, distance: float = 0.0) -> float:
        """Bound of the speed of obstacle k's points within ``distance`` of its box."""
        law = self.motions[k]
        if law is None:
            return 0.0
        return law.speed_bound() + law.yaw_rate_bound() * (self._radius[int(k)] + distance)

    @property
    def names(self) -> tuple:
        return self.static.names

    def __repr__(self) -> str:
        return (f"MovingObstacles(K={len(self)}, moving={self.moving.tolist()}, "
                f"t={self.t:g})")

    # ------------------------------------------------------------ queries
    def _candidates(self, k, p, reach, pose):
        """Rows of ``p`` that can lie within ``reach`` of moving obstacle k at ``pose``."""
        centre = self._ref[k] + pose[: self.dim]
        gap = np.linalg.norm(p - centre, axis=1) - self._radius[k]
        return np.flatnonzero(gap < reach)

    def _near_moving(self, p, reach, poses):
        """``(N, Km)`` bool: point i can lie within ``reach`` (a number, or ``(N, 1)``) of moving
        obstacle j (all at once)."""
        mv = self.moving
        centre = self._ref_array + poses[mv, : self.dim]
        diff = p[:, None, :] - centre[None]
        gap = np.sqrt(np.einsum("nkd,nkd->nk", diff, diff)) - self._radius_array[None]
        return gap < reach

    def _pairs_2d(self, p, near, poses):
        """Nearest points (world) and signed distances of the (point, moving obstacle) pairs
        ``near`` ``(N, Km)``, all in one shapely call (2-D)."""
        i, j = np.nonzero(near)
        k = self.moving[j]
        ref = self._ref_array[j]
        d, yaw = poses[k, :2], poses[k, 2]
        c, s = np.cos(yaw), np.sin(yaw)
        rel = p[i] - ref - d
        q = np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]]) + ref
        cb, dist = self.static.pair_nearest(q, k)
        rb = cb - ref
        cw = np.column_stack([c * rb[:, 0] - s * rb[:, 1], s * rb[:, 0] + c * rb[:, 1]]) + ref + d
        return i, k, cw, dist

    def _moving_parts(self, p, R, poses):
        parts = []
        if self._pairwise:
            near = self._near_moving(p, R, poses) if np.isfinite(R) else \
                np.ones((len(p), self.moving.size), dtype=bool)
            i, k, c, d = self._pairs_2d(p, near, poses)
            keep = d < R
            return [(i[keep], k[keep].astype(np.intp), c[keep], d[keep])] if keep.any() else []
        near = self._near_moving(p, R, poses) if np.isfinite(R) else None
        for j, k in enumerate(self.moving):
            k = int(k)
            sel = np.flatnonzero(near[:, j]) if near is not None else np.arange(len(p))
            if not sel.size:
                continue
            q = world_to_body(p[sel], self._ref[k], poses[k])
            r = self._single[k].nearest(q, within=R)
            if len(r):
                c = body_to_world(r.point, self._ref[k], poses[k])
                parts.append((sel[r.agent], np.full(len(r), k, dtype=np.intp), c, r.distance))
        return parts

    def nearest(self, points, *, within: float, poses=None) -> NearestPoints:
        """Nearest points c_i^k(t) and signed distances of the pairs within ``within``.

        As :meth:`ObstacleSet.nearest`, at the current time (or at ``poses``
        ``(K, m + 1)`` when given).
        """
        p = np.asarray(points, dtype=float).reshape(-1, self.dim)
        R = float(within)
        if not R > 0:
            raise ConfigError(f"within: must be > 0, got {within}")
        if len(p) == 0 or len(self) == 0:
            return empty_nearest(self.dim)
        poses = self._poses if poses is None else poses
        parts = []
        if self._still_set is not None:
            r = self._still_set.nearest(p, within=R)
            if len(r):
                parts.append((r.agent, self.still[r.obstacle], r.point, r.distance))
        parts += self._moving_parts(p, R, poses)
        if not parts:
            return empty_nearest(self.dim)
        agent, obstacle, point, distance = (np.concatenate(x) for x in zip(*parts))
        order = np.lexsort((obstacle, agent))
        return NearestPoints(agent[order].astype(np.intp), obstacle[order].astype(np.intp),
                             point[order], distance[order])

    def signed_distance(self, points, *, poses=None) -> np.ndarray:
        """Signed distance ``(N,)`` to the nearest obstacle at the current time (or ``poses``)."""
        p = np.asarray(points, dtype=float).reshape(-1, self.dim)
        out = np.full(len(p), np.inf)
        if len(p) == 0 or len(self) == 0:
            return out
        poses = self._poses if poses is None else poses
        if self._still_set is not None:
            out = self._still_set.signed_distance(p)
        if self._pairwise:
            # only pairs whose obstacle can be nearer than what was found so far
            near = self._near_moving(p, out[:, None], poses)
            i, _, _, d = self._pairs_2d(p, near, poses)
            np.minimum.at(out, i, d)
            return out
        for k in self.moving:
            k = int(k)
            # only points that could be nearer to k than to what was found so far
            sel = np.flatnonzero(
                np.linalg.norm(p - (self._ref[k] + poses[k][: self.dim]), axis=1)
                - self._radius[k] < out
            )
            if sel.size:
                q = world_to_body(p[sel], self._ref[k], poses[k])
                out[sel] = np.minimum(out[sel], self._single[k].signed_distance(q))
        return out

    def contains(self, points, *, poses=None) -> np.ndarray:
        """``(N,)`` bool: the point lies in the closed region of some obstacle now."""
        p = np.asarray(points, dtype=float).reshape(-1, self.dim)
        out = np.zeros(len(p), dtype=bool)
        if len(p) == 0 or len(self) == 0:
            return out
        poses = self._poses if poses is None else poses
        if self._still_set is not None:
            out |= self._still_set.contains(p)
        for k in self.moving:
            k = int(k)
            sel = self._candidates(k, p, 1e-9 * (1.0 + self._radius[k]), poses[k])
            sel = sel[~out[sel]]
            if sel.size:
                q = world_to_body(p[sel], self._ref[k], poses[k])
                out[sel] = self._single[k].contains(q)
        return out

    # -------------------------------------------------------------- masks
    def _cells_at(self, k, grid, pose):
        """Flat cells ``(n,)`` (sorted) whose centre lies in moving obstacle k at ``pose``."""
        b = self._body_bounds[k]
        box = posed_bounds(b[0], b[1], self._ref[k], pose)
        if self.dim == 2:
            return self._cells_2d([k], grid, pose[None])[0]
        pad = 1e-6 * np.asarray(grid.step)
        win = grid.box(*grid.index_range(box[0] - pad, box[1] + pad))
        if win.size == 0:
            return np.zeros(0, dtype=np.int64)
        q = world_to_body(win.points, self._ref[k], pose)
        hit = self._single[k].contains(q)
        return np.sort(np.asarray(win.index, dtype=np.int64)[hit])

    def _cells_2d(self, ks, grid, poses, *, keys=False):
        """Cells of the 2-D moving obstacles ``ks`` at ``poses`` ``(len(ks), 3)``, one pass
        (``keys``: as :func:`scanline_keys`, ``j G + c`` for the j-th of ``ks``)."""
        e = [self._edges[k] for k in ks]
        counts = np.array([len(x) for x in e])
        pts = np.concatenate(e).reshape(-1, 2, 2)
        who = np.repeat(np.arange(len(ks)), counts)
        ref = np.array([self._ref[k] for k in ks])[who]
        c, s = np.cos(poses[:, 2])[who], np.sin(poses[:, 2])[who]
        rel = pts - ref[:, None]
        moved = np.empty_like(pts)
        moved[..., 0] = c[:, None] * rel[..., 0] - s[:, None] * rel[..., 1]
        moved[..., 1] = s[:, None] * rel[..., 0] + c[:, None] * rel[..., 1]
        moved += (ref + poses[who, :2])[:, None]
        parts = np.split(moved, np.cumsum(counts)[:-1])
        return (scanline_keys if keys else scanline_cells)(parts, grid)

    def _grid_state(self, grid):
        st = self._grids.get(grid)
        if st is None:
            K = len(self)
            rows = [np.zeros(0, dtype=np.int64)] * K
            if self._still_set is not None:
                M = self._still_set.masks(grid).tocsr()
                for j, k in enumerate(self.still):
                    rows[k] = np.asarray(M.indices[M.indptr[j]:M.indptr[j + 1]], dtype=np.int64)
            st = _GridState(rows, {int(k): self._cells_at(int(k), grid, self._poses[k])
                                   for k in self.moving}, self._poses.copy())
            self._grids[grid] = st
        return st

    def _assemble(self, grid, st):
        import scipy.sparse as sp

        rows = [st.moving_cells[int(k)] if int(k) in st.moving_cells else st.static_rows[k]
                for k in range(len(self))]
        counts = np.array([r.size for r in rows], dtype=np.int64)
        indices = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
        indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        if self._ones.size < indices.size:  # the values, all 1, kept between steps
            self._ones = np.ones(2 * indices.size)
            self._ones.flags.writeable = False
        return sp.csr_array((self._ones[: indices.size], indices, indptr),
                            shape=(len(self), grid.size))

    def mask_changes(self, grid) -> MaskChange:
        """Masks at the current time and the cells that entered / left each footprint.

        Changes are counted from the poses of the previous call on this grid
        (the first call, or :meth:`masks`, on a grid starts at the current
        poses); obstacles whose pose did not change are not looked at.  The
        work is the cells of each moving obstacle's box at its new pose.
        """
        st = self._grid_state(grid)
        rows, entered, left = [], [], []
        moved = [int(k) for k in self.moving if not np.array_equal(st.poses[k], self._poses[k])]
        if self.dim == 2 and moved:
            return self._changes_2d(grid, st, moved)
        cells = {k: self._cells_at(k, grid, self._poses[k]) for k in moved}
        for k in moved:
            new = cells[k]
            old = st.moving_cells[k]
            st.poses[k] = self._poses[k]
            if new.size == old.size and np.array_equal(new, old):
                continue
            rows.append(k)
            entered.append(new[~_members(new, old)])
            left.append(old[~_members(old, new)])
            st.moving_cells[k] = new
        return MaskChange(self._assemble(grid, st), np.array(rows, dtype=np.int64), entered, left)

    def _changes_2d(self, grid, st, moved):
        """:meth:`mask_changes` for 2-D obstacles: every moved obstacle in one pass."""
        G = int(grid.size)
        new = self._cells_2d(moved, grid, self._poses[moved], keys=True)
        old = np.concatenate([st.moving_cells[k] + j * G for j, k in enumerate(moved)])
        came = new[~_members(new, old)]
        went = old[~_members(old, new)]
        bounds = np.arange(1, len(moved)) * G
        parts = np.split(new, np.searchsorted(new, bounds))
        came = np.split(came, np.searchsorted(came, bounds))
        went = np.split(went, np.searchsorted(went, bounds))
        rows, entered, left = [], [], []
        for j, k in enumerate(moved):
            st.poses[k] = self._poses[k]
            if came[j].size or went[j].size:
                rows.append(k)
                entered.append(came[j] - j * G)
                left.append(went[j] - j * G)
                st.moving_cells[k] = parts[j] - j * G
        return MaskChange(self._assemble(grid, st), np.array(rows, dtype=np.int64), entered, left)

    def masks(self, grid):
        """Masks Q_obs^k(t) ``(K, G)`` at the current time.

        Does not advance what :meth:`mask_changes` compares against, so any
        caller may ask for them.
        """
        st = self._grid_state(grid)
        if np.array_equal(st.poses, self._poses):
            return self._assemble(grid, st)
        now = _GridState(st.static_rows, {int(k): self._cells_at(int(k), grid, self._poses[k])
                                          for k in self.moving}, self._poses)
        return self._assemble(grid, now)

    def measures(self) -> np.ndarray:
        """Area / volume of each obstacle ``(K,)`` (a rigid motion keeps it)."""
        return self.static.measures()

    def bounds(self) -> np.ndarray:
        """``(K, 2, m)`` boxes that hold the obstacles at the current poses (the map box of a
        moving obstacle, moved: exact without yaw, a little larger with it)."""
        b = self._body_bounds.copy()
        for k in self.moving:
            b[k] = posed_bounds(b[k, 0], b[k, 1], self._ref[int(k)], self._poses[k])
        return b

    def subset(self, indices) -> MovingObstacles:
        """The obstacles at ``indices``, with their laws, at the current time."""
        idx = subset_indices(indices, len(self))
        return MovingObstacles(self.static.subset(idx), [self.motions[i] for i in idx], t=self.t)

