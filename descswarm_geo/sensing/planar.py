"""Incremental detection of planar obstacles: :class:`PlanarSensor` (2-D, ``docs/sensing.md``).

The known part of each obstacle is a shapely geometry, the intersection of
the obstacle with the union of the sensed regions that met it; shapely is
imported where it is used.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from .base import Sensor, check_count, check_states
from .visibility import oriented_segments, polygonal_part, region_ring, visible_part

__all__ = ["PlanarSensor"]

#: an update must grow a known area by more than this fraction of the obstacle's area
_AREA_GROWTH = 1e-10
#: snap-rounding precision of the 2-D overlays, relative to the map's scale
_PRECISION = 1e-7


def _raster(geom, grid) -> np.ndarray:
    """Flat indices of the cells whose centre lies in ``geom``.

    One row of :meth:`PolygonObstacles.masks`, rasterised the same way.
    """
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
        self.segments = check_count("segments", segments, 8)
        self.rays = check_count("rays", rays, 8)
        self.min_gain = 0.25 * grid.dV if min_gain is None else float(min_gain)
        scale = max(1.0, float(np.max(np.abs(grid.bounds))))
        if self.K:
            scale = max(scale, float(np.max(np.abs(obstacles.bounds()))))
        #: snap-rounding grid of every overlay (see ``docs/sensing.md``, Known part)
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
            start, vec, _ = oriented_segments(self._geoms)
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

        p = check_states(states, len(self.descriptors), 2)
        out = np.empty(p.shape[0], dtype=object)
        for i, (ls, s) in enumerate(zip(self.level_sets, p)):
            if ls.empty:
                out[i] = shapely.Polygon()
                continue
            ring = region_ring(ls, s[0], s[1], s[2], self.segments)
            region = shapely.Polygon(ring)
            if self.occlusion and self.K:
                near = self._seg_tree.query(region, predicate="intersects")
                if near.size:
                    region = visible_part(ls, s, ring, self._seg_start[near], self._seg_vec[near],
                                          segments=self.segments, rays=self.rays)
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
                polygonal_part(g)
                for g in shapely.intersection(regions[agent[sel]], self._boxes[k], grid_size=q)
            ]
            near = [g for g in near + [self._swept[k]] if g is not None]
            swept = polygonal_part(shapely.union_all(np.array(near, dtype=object), grid_size=q))
            if swept is None:
                continue
            new = polygonal_part(shapely.intersection(swept, self._geoms[k], grid_size=q))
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
        """The known parts ``(K,)`` as they were after sensing at ``step``.

        Needs ``history=True``.
        """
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
            self._known_set = PolygonObstacles.from_valid(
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
            ``known_at_start``.  :func:`~descswarm_geo.sensing.base.known_parts` turns
            ``parts`` back into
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
