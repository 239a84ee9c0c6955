"""The known part of 3-D obstacles as an obstacle set: :class:`KnownSurfaces`.

What a :class:`~descswarm_geo.sensing.MeshSensor` has seen of each obstacle:
its known sub-faces (an open surface, for distances and nearest points) and
its known voxels (for the masks).  The controller uses it like any
:class:`~descswarm_geo.geometry.base.ObstacleSet`; see ``docs/sensing.md``.
Nothing here imports trimesh: the surfaces are
:class:`~descswarm_geo.geometry.mesh.MeshObstacles` built by the caller.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError, GeometryError
from .base import NearestPoints, ObstacleSet, empty_nearest

__all__ = ["KnownSurfaces"]


class KnownSurfaces(ObstacleSet):
    """The known part of 3-D obstacles: known sub-faces for distances, known voxels for masks.

    Built by :class:`~descswarm_geo.sensing.MeshSensor`; the controller uses it
    like any obstacle set.

    Parameters
    ----------
    surfaces : sequence of MeshObstacles, length J
        One surface-only (``solid=False``) set of one mesh per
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

    Examples
    --------
    >>> from descswarm_geo import Grid
    >>> from descswarm_geo.geometry.mesh import MeshObstacles, box
    >>> grid = Grid.from_bounds([[-2, -2, -2], [2, 2, 2]], 0.5)
    >>> seen = MeshObstacles([box([0, 0, 0], [1, 1, 1])], ["crate"], solid=False)
    >>> cell = grid.flat_index(grid.cell_index(np.array([[0.25, 0.25, 0.25]])))
    >>> known = KnownSurfaces([seen], ["crate"], [cell], grid)
    >>> known.signed_distance(np.array([[3.0, 0.5, 0.5]])).tolist()
    [2.0]
    >>> known.contains(np.array([[0.3, 0.3, 0.3], [0.7, 0.7, 0.7]])).tolist()
    [True, False]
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
        """``(N,)`` bool: the cell holding each point is a known voxel (off the grid: False)."""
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
