r"""Obstacles that move: :class:`MovingObstacles`, an obstacle set at a time t.

The geometry is built once, at the map pose.  A query at time t moves the
*query points* into each moving obstacle's map frame
(:func:`~.motion.world_to_body`), asks the static backend (shapely in 2-D,
FCL in 3-D) and moves the nearest points back, so a step costs a rigid
transform of the points near each moving obstacle, never a rebuilt polygon,
BVH or tree.  Distances are invariant under the rigid transform.

Masks are kept per grid and updated as the obstacles move.  In 2-D each
footprint is kept as runs of flat cells, one per grid column, found from the
moved ring edges (work ∝ its boundary, :mod:`._footprint`); in 3-D as runs
along the z columns, from the mask's column crossing count on the obstacle's
triangles turned to the pose (work ∝ its surface, :mod:`._posed_mesh`; the
same cells as the backend's closed-region test at the moved cell centres).
:meth:`MovingObstacles.mask_changes` says which cells entered or left
each footprint, so the controller updates its grid state on those cells only
(``docs/moving-obstacles.md``).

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
from ._footprint import cells_to_runs, expand_runs, run_changes
from ._posed_mesh import is_mesh_set, posed_mask_runs
from .base import NearestPoints, ObstacleSet, empty_nearest, subset_indices
from .motion import Motion, body_to_world, world_to_body

__all__ = ["MaskChange", "MovingObstacles", "posed_bounds", "posed_box_cells"]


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
        """Every cell whose mask entry changed, sorted, unique ``(n,)`` (computed once; both
        controllers' updates read it)."""
        cached = self.__dict__.get("_cells")
        if cached is None:
            parts = self.entered + self.left
            cached = (np.unique(np.concatenate(parts)).astype(np.int64) if parts
                      else np.zeros(0, dtype=np.int64))
            cached.flags.writeable = False
            self.__dict__["_cells"] = cached
        return cached


def _grid_args(grid):
    """The posed kernels' grid arguments: first corner, cell size, cells per axis."""
    nx, ny = (int(v) for v in grid.shape)
    return np.asarray(grid.lo, dtype=float), np.asarray(grid.step, dtype=float), nx, ny


def _edges(geom) -> np.ndarray:
    """``(E, 2, 2)`` edges of every ring (exteriors and holes) of a polygonal region."""
    import shapely

    parts = []
    for ring in shapely.get_rings(shapely.get_parts(geom)):
        c = shapely.get_coordinates(ring)
        parts.append(np.stack([c[:-1], c[1:]], axis=1))
    return np.concatenate(parts) if parts else np.zeros((0, 2, 2))


def posed_box_cells(obstacle, bounds, grid, ref, pose) -> np.ndarray:
    """Cells (sorted) whose centre lies in a one-obstacle set at ``pose``, by brute force.

    Every cell centre of the posed box of ``bounds`` ``(2, m)`` (the map box)
    is moved into the map frame and tested with the set's closed-region
    ``contains``: work of the box's cells.  The reference the column runs of
    :mod:`._posed_mesh` are tested and measured against, and the path of 3-D
    sets that are not meshes.
    """
    box = posed_bounds(bounds[0], bounds[1], ref, pose)
    pad = 1e-6 * np.asarray(grid.step)
    win = grid.box(*grid.index_range(box[0] - pad, box[1] + pad))
    if win.size == 0:
        return np.zeros(0, dtype=np.int64)
    hit = obstacle.contains(world_to_body(win.points, ref, pose))
    return np.sort(np.asarray(win.index, dtype=np.int64)[hit])


class _GridState:
    """The masks of one grid: static rows once, each moving obstacle's cells (in 2-D also as
    runs) and the poses they are for."""

    def __init__(self, static_rows, moving_cells, moving_runs, poses):
        self.static_rows = static_rows  # list of (n,) int per obstacle (empty for moving ones)
        self.moving_cells = moving_cells  # dict k -> (n,) int, sorted
        self.moving_runs = moving_runs  # dict k -> (starts, stops), sorted disjoint runs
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
        self._edge_cache = {}  # _posed_args' concatenated edges per set of moving obstacles
        # 2-D: each moving obstacle's ring edges in its map frame (masks as runs)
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
    def _runs_at(self, k, grid, pose):
        """Sorted disjoint runs ``(starts, stops)`` of the cells of moving obstacle k at
        ``pose`` (3-D: the column count on its moved triangles, :mod:`._posed_mesh`)."""
        if self.dim == 2:
            return self._runs_2d([k], grid, pose[None])[0]
        if is_mesh_set(self._single[k]):
            return posed_mask_runs(self._single[k], 0, grid, self._ref[k], pose)
        # any other 3-D set (the known part of an obstacle a sensor builds)
        return cells_to_runs(posed_box_cells(self._single[k], self._body_bounds[k], grid,
                                             self._ref[k], pose))

    def _moved_edges(self, ks, poses):
        """Ring edges of the 2-D moving obstacles ``ks`` at ``poses`` ``(len(ks), 3)``, world
        coordinates: a list of ``(E_k, 2, 2)``.  NumPy, the reference the tests hold the masks'
        numba path (:func:`~._footprint_kernels._posed_edges`, the same arithmetic) to."""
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
        return np.split(moved, np.cumsum(counts)[:-1])

    def _posed_args(self, ks, poses):
        """The posed kernels' obstacle arguments for the 2-D moving obstacles ``ks`` at
        ``poses`` ``(len(ks), 3)``: map-frame edges, owner of each edge, reference points
        (kept per set of obstacles: the same set moves step after step), cos and sin of the
        yaws, the shifts."""
        key = tuple(int(k) for k in ks)
        edges = self._edge_cache.get(key)
        if edges is None:
            e = [self._edges[k] for k in key]
            who = np.repeat(np.arange(len(key), dtype=np.int64), [len(x) for x in e])
            ref = np.array([self._ref[k] for k in key], dtype=float).reshape(-1, 2)
            edges = (np.ascontiguousarray(np.concatenate(e).reshape(-1, 2, 2), dtype=float),
                     who, ref)
            if len(self._edge_cache) >= 8:
                self._edge_cache.clear()
            self._edge_cache[key] = edges
        poses = np.asarray(poses, dtype=float)
        return (*edges, np.cos(poses[:, 2]), np.sin(poses[:, 2]),
                np.ascontiguousarray(poses[:, :2]))

    def _runs_2d(self, ks, grid, poses, *, keyed=False):
        """Footprints of the 2-D moving obstacles ``ks`` at ``poses`` ``(len(ks), 3)``, one
        pass: per obstacle its sorted, disjoint runs ``(starts, stops)`` of flat cells (``keyed``:
        all in one pair, as :func:`~._footprint.footprint_runs`, ``j (G + 1) + c`` for the j-th
        of ``ks``)."""
        # the numba kernel of footprint_runs (the same runs, tests/geometry/test_footprint.py;
        # imported here: loading a map needs no numba), on the edges moved as mask_changes
        # moves them, so that a footprint computed either way is the same
        from ._footprint_kernels import posed_column_runs

        starts, stops = posed_column_runs(*self._posed_args(ks, poses), *_grid_args(grid))
        if keyed:
            return starts, stops
        stride = int(grid.size) + 1
        cut = np.searchsorted(starts, np.arange(1, len(ks)) * stride)
        return [(a - j * stride, b - j * stride)
                for j, (a, b) in enumerate(zip(np.split(starts, cut), np.split(stops, cut)))]

    def _moving_state(self, grid, poses):
        """Cells and runs of every moving obstacle at ``poses``: two dicts k -> ..."""
        ks = [int(k) for k in self.moving]
        if self.dim == 2 and ks:  # every footprint in one scanline pass
            runs = dict(zip(ks, self._runs_2d(ks, grid, poses[self.moving])))
        else:
            runs = {k: self._runs_at(k, grid, poses[k]) for k in ks}
        return {k: expand_runs(*r) for k, r in runs.items()}, runs

    def _grid_state(self, grid):
        st = self._grids.get(grid)
        if st is None:
            K = len(self)
            rows = [np.zeros(0, dtype=np.int64)] * K
            if self._still_set is not None:
                M = self._still_set.masks(grid).tocsr()
                for j, k in enumerate(self.still):
                    rows[k] = np.asarray(M.indices[M.indptr[j]:M.indptr[j + 1]], dtype=np.int64)
            cells, runs = self._moving_state(grid, self._poses)
            st = _GridState(rows, cells, runs, self._poses.copy())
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
        poses); obstacles whose pose did not change are not looked at.

        In 2-D each footprint is kept as sorted runs of flat cells (one run per
        grid column it covers, :func:`~._footprint.footprint_runs`): the new runs
        come from the moved ring edges, the entered and left cells are the
        differences of the new and the old runs, found run against run
        (:func:`~._footprint.run_changes`), and only then listed.  The arithmetic
        of a step is so ∝ each moved footprint's boundary in cells, plus the
        changed cells.  The masks returned still list every cell of every
        footprint (the controllers take CSR rows): a moved footprint's cells are
        its runs expanded, a copy ∝ its area (no sort, no test per cell), and
        the CSR assembly copies every obstacle's row.  In 3-D the runs are the
        z-column runs of the column crossing count on the obstacle's triangles
        turned to the pose (:func:`~._posed_mesh.posed_mask_runs`): the work is
        its surface's (triangle, column) crossings, not its box's cells.
        """
        st = self._grid_state(grid)
        rows, entered, left = [], [], []
        mv = self.moving
        moved = mv[np.any(st.poses[mv] != self._poses[mv], axis=1)].tolist()
        if self.dim == 2 and moved:
            return self._changes_2d(grid, st, moved)
        for k in moved:
            new = self._runs_at(k, grid, self._poses[k])
            came, went = run_changes(*new, *st.moving_runs[k])
            st.poses[k] = self._poses[k]
            if not (came[0].size or went[0].size):
                continue
            rows.append(k)
            entered.append(expand_runs(*came))
            left.append(expand_runs(*went))
            st.moving_runs[k] = new
            st.moving_cells[k] = expand_runs(*new)
        return MaskChange(self._assemble(grid, st), np.array(rows, dtype=np.int64), entered, left)

    def _changes_2d(self, grid, st, moved):
        """:meth:`mask_changes` for 2-D obstacles: every moved obstacle in one numba call
        (:func:`~._footprint_kernels.posed_mask_changes`: the moved edges, their column runs,
        entered and left run against run)."""
        from ._footprint_kernels import posed_mask_changes

        off = np.arange(len(moved), dtype=np.int64) * (int(grid.size) + 1)
        old_s = np.concatenate([st.moving_runs[k][0] + off[j] for j, k in enumerate(moved)])
        old_e = np.concatenate([st.moving_runs[k][1] + off[j] for j, k in enumerate(moved)])
        (starts, stops, run_cut, cells, cell_cut, came, came_cut, went,
         went_cut) = posed_mask_changes(*self._posed_args(moved, self._poses[moved]), old_s,
                                        old_e, *_grid_args(grid))
        run_cut, cell_cut = run_cut.tolist(), cell_cut.tolist()
        came_cut, went_cut = came_cut.tolist(), went_cut.tolist()
        st.poses[moved] = self._poses[moved]
        rows, entered, left = [], [], []
        for j, k in enumerate(moved):
            c, w = came[came_cut[j]:came_cut[j + 1]], went[went_cut[j]:went_cut[j + 1]]
            if c.size or w.size:
                rows.append(k)
                entered.append(c)
                left.append(w)
                r = slice(run_cut[j], run_cut[j + 1])
                st.moving_runs[k] = (starts[r], stops[r])
                st.moving_cells[k] = cells[cell_cut[j]:cell_cut[j + 1]]
        return MaskChange(self._assemble(grid, st), np.array(rows, dtype=np.int64), entered, left)

    def masks(self, grid):
        """Masks Q_obs^k(t) ``(K, G)`` at the current time.

        Does not advance what :meth:`mask_changes` compares against, so any
        caller may ask for them.
        """
        st = self._grid_state(grid)
        if np.array_equal(st.poses, self._poses):
            return self._assemble(grid, st)
        cells, runs = self._moving_state(grid, self._poses)
        return self._assemble(grid, _GridState(st.static_rows, cells, runs, self._poses))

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

