"""The discretised domain Q and its integration rule.

Normative conventions (issue 2):

* the domain is the box ``bounds = [[lo...], [hi...]]`` with 2 or 3 axes;
* with resolution ``h``, axis ``a`` has ``n_a = max(1, round((hi_a - lo_a) / h))``
  cells of width ``step_a = (hi_a - lo_a) / n_a``;
* cell centres are ``lo_a + (k + 1/2) step_a``, ``k = 0 .. n_a - 1``;
* every integral over Q is ``sum_c integrand(c) * sigma(c) * dV`` with
  ``dV = prod_a step_a``.

Grid quantities are flat arrays of shape ``(G,)`` with ``G = prod n_a``; the
flat index is the C-order ravel of the multi-index ``(i_0, i_1[, i_2])`` where
axis 0 is x.  Reshape with :attr:`Grid.shape` only to plot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ConfigError

__all__ = ["Grid", "Window"]


def _ball_mask(points, center, radius, lo_last, step_last, k_last):
    """Which cells of a box are within ``radius`` of ``center``, row by row (see :meth:`Grid.ball`).

    ``points`` are the cell centres ``(W, m)``, ``k_last`` their index along
    the last axis.  The arithmetic is the kernels' (``descswarm_geo._kernels``):
    ``rem = r*r - d_0*d_0 [- d_1*d_1]`` over the fixed axes, then the index range
    of ``center_last +- sqrt(rem)`` widened by 1e-9 of a cell.
    """
    m = points.shape[1]
    rem = np.full(points.shape[0], radius * radius)
    for a in range(m - 1):
        d = points[:, a] - center[a]
        rem = rem - d * d
    ok = rem >= 0.0
    hw = np.sqrt(np.where(ok, rem, 0.0))
    eps = 1e-9
    first = np.ceil((center[-1] - hw - lo_last) / step_last - 0.5 - eps)
    last = np.floor((center[-1] + hw - lo_last) / step_last - 0.5 + eps)
    return ok & (k_last >= first) & (k_last <= last)


#: cells of the boxes a grid keeps for :meth:`Grid.box` (about 6 MB of index and centres in 2-D)
_BOX_CACHE_CELLS = 1 << 18


def _box_inside(box, center, radius, lo, step):
    """True when every cell centre of ``box`` is within ``radius`` of ``center`` by a margin
    (1e-6 of the radius) that no rounding of :func:`_ball_mask`'s rule can cross: the ball is
    then the box, and the mask need not be computed."""
    far = 0.0
    for a in range(center.shape[0]):
        q0 = lo[a] + (box.start[a] + 0.5) * step[a]
        q1 = lo[a] + (box.stop[a] - 0.5) * step[a]
        far += max(abs(q0 - center[a]), abs(q1 - center[a])) ** 2
    return math.sqrt(far) < radius * (1.0 - 1e-6)


@dataclass(frozen=True, eq=False)
class Window:
    """Cells of a box of the grid, the part of the grid around one agent.

    Attributes
    ----------
    start, stop : tuple of int
        Per-axis cell index range ``[start_a, stop_a)`` of the box.
    index : ndarray of shape (W,)
        Flat grid indices of the window's cells (C order over the box; all of
        the box for :meth:`Grid.window`, the cells within the radius for
        :meth:`Grid.ball`).
    points : ndarray of shape (W, m)
        Centres of those cells.
    """

    start: tuple
    stop: tuple
    index: np.ndarray
    points: np.ndarray

    @property
    def size(self) -> int:
        return int(self.index.shape[0])


@dataclass(frozen=True, eq=False)
class Grid:
    """A regular grid of cells over the box ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : array_like of shape (m,)
        Lower and upper corners of the domain, ``m`` in {2, 3}, ``lo < hi``.
    resolution : float
        Requested cell width h > 0; the actual step per axis follows the
        normative rule in the module docstring.

    Examples
    --------
    >>> g = Grid.from_bounds([[0, 0], [2, 1]], 0.5)
    >>> g.shape, g.size, float(g.dV)
    ((4, 2), 8, 0.25)
    >>> g.centres()[:2].tolist()
    [[0.25, 0.25], [0.25, 0.75]]
    """

    lo: np.ndarray
    hi: np.ndarray
    resolution: float
    shape: tuple = field(init=False)
    step: np.ndarray = field(init=False)

    def __post_init__(self):
        lo = np.asarray(self.lo, dtype=float).reshape(-1)
        hi = np.asarray(self.hi, dtype=float).reshape(-1)
        h = float(self.resolution)
        if lo.shape != hi.shape or lo.shape[0] not in (2, 3):
            raise ConfigError(
                f"bounds: need [[lo...], [hi...]] with 2 or 3 numbers each, got {lo.tolist()} "
                f"and {hi.tolist()}"
            )
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ConfigError(f"bounds: must be finite, got {lo.tolist()}, {hi.tolist()}")
        if not np.all(hi > lo):
            raise ConfigError(
                f"bounds: need lo < hi on every axis, got {lo.tolist()}, {hi.tolist()}"
            )
        if not (np.isfinite(h) and h > 0):
            raise ConfigError(f"resolution: must be > 0, got {self.resolution}")
        ratio = (hi - lo) / h
        if not np.all(np.isfinite(ratio)):
            raise ConfigError(f"resolution: {h:g} is too fine for the bounds (infinite cells)")
        # Python ints: a cell count never wraps around int64 (the memory check refuses it)
        shape = tuple(max(1, round(float(v))) for v in ratio)
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "resolution", h)
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "step", (hi - lo) / np.array(shape, dtype=float))
        self._reset_cache()

    def _reset_cache(self):
        # the boxes of :meth:`box`, oldest first, and their cell count (not pickled)
        object.__setattr__(self, "_box_cache", {})
        object.__setattr__(self, "_box_cache_cells", [0])

    def __getstate__(self):
        state = dict(self.__dict__)
        state.pop("_box_cache", None)
        state.pop("_box_cache_cells", None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._reset_cache()

    @classmethod
    def from_bounds(cls, bounds, resolution) -> Grid:
        """Build from ``bounds = [[lo...], [hi...]]`` and a resolution."""
        b = np.asarray(bounds, dtype=float)
        if b.ndim != 2 or b.shape[0] != 2:
            raise ConfigError(f"bounds: need [[lo...], [hi...]], got {np.asarray(bounds).tolist()}")
        return cls(b[0], b[1], resolution)

    # ------------------------------------------------------------------ sizes
    @property
    def dim(self) -> int:
        """Number of axes m."""
        return len(self.shape)

    @property
    def size(self) -> int:
        """Number of cells G (exact, a Python int)."""
        return math.prod(self.shape)

    @property
    def dV(self) -> float:
        """Cell volume (area in 2-D)."""
        return float(np.prod(self.step))

    @property
    def bounds(self) -> np.ndarray:
        """``(2, m)`` array ``[lo, hi]``."""
        return np.stack([self.lo, self.hi])

    def axis_centres(self, axis: int) -> np.ndarray:
        """Cell centres along one axis, shape ``(n_axis,)``."""
        return self.lo[axis] + (np.arange(self.shape[axis]) + 0.5) * self.step[axis]

    def centres(self) -> np.ndarray:
        """All cell centres, shape ``(G, m)``, in flat-index order."""
        axes = [self.axis_centres(a) for a in range(self.dim)]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.reshape(-1) for g in mesh], axis=1)

    # ------------------------------------------------------------- locating
    def cell_index(self, points) -> np.ndarray:
        """Multi-index ``(N, m)`` of the cells holding ``points`` (clipped to the grid)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        k = np.floor((p - self.lo) / self.step).astype(np.int64)
        return np.clip(k, 0, np.asarray(self.shape) - 1)

    def flat_index(self, multi) -> np.ndarray:
        """Flat indices ``(N,)`` of multi-indices ``(N, m)``."""
        multi = np.asarray(multi, dtype=np.int64)
        return np.ravel_multi_index(tuple(multi.T), self.shape)

    def index_range(self, lo, hi) -> tuple:
        """Per-axis index ranges of the cells whose centres lie in ``[lo, hi]``.

        Returns ``(start, stop)`` tuples (``stop`` exclusive, possibly empty).
        """
        lo = np.asarray(lo, dtype=float)
        hi = np.asarray(hi, dtype=float)
        n = np.asarray(self.shape)
        # clip in floating point first: infinite radii select the whole axis.
        # A centre exactly on the range edge must count despite rounding, so
        # the range is widened by 1e-9 of a cell (callers re-test membership).
        eps = 1e-9
        start = np.clip(np.ceil((lo - self.lo) / self.step - 0.5 - eps), 0, n).astype(np.int64)
        stop = np.clip(np.floor((hi - self.lo) / self.step - 0.5 + eps) + 1, 0, n).astype(np.int64)
        stop = np.maximum(stop, start)
        return tuple(int(v) for v in start), tuple(int(v) for v in stop)

    def box(self, start, stop) -> Window:
        """The window of cells with multi-index in ``[start, stop)``.

        Its arrays are read-only: the most recent boxes are kept (at most
        ``_BOX_CACHE_CELLS`` cells in all) and handed out again, which is what
        the exact path asks for step after step on maps that the agents'
        windows cover whole.
        """
        key = (tuple(int(v) for v in start), tuple(int(v) for v in stop))
        cache = self._box_cache
        hit = cache.get(key)
        if hit is not None:
            return hit
        axes = [np.arange(s, e, dtype=np.int64) for s, e in zip(*key)]
        counts = [a.shape[0] for a in axes]
        m = self.dim
        # flat index and centres by broadcasting the per-axis ranges (C order over the box);
        # the centre of cell k on axis a is lo_a + (k + 1/2) step_a, as in axis_centres
        index = np.zeros(counts, dtype=np.int64)
        points = np.empty(counts + [m])
        stride = 1
        for a in range(m - 1, -1, -1):
            shape = [1] * m
            shape[a] = counts[a]
            index += (axes[a] * stride).reshape(shape)
            points[..., a] = (self.lo[a] + (axes[a] + 0.5) * self.step[a]).reshape(shape)
            stride *= self.shape[a]
        win = Window(key[0], key[1], index.reshape(-1), points.reshape(-1, m))
        win.index.flags.writeable = False
        win.points.flags.writeable = False
        size = win.size
        if size <= _BOX_CACHE_CELLS:
            cache[key] = win
            self._box_cache_cells[0] += size
            while self._box_cache_cells[0] > _BOX_CACHE_CELLS:
                self._box_cache_cells[0] -= cache.pop(next(iter(cache))).size
        return win

    def window(self, center, radius) -> Window:
        """Cells whose centres lie in the axis-aligned box ``center +- radius``."""
        c = np.asarray(center, dtype=float)[: self.dim]
        start, stop = self.index_range(c - radius, c + radius)
        return self.box(start, stop)

    def ball(self, center, radius) -> Window:
        """Cells whose centres lie within ``radius`` of ``center`` (a disc in 2-D, a ball in 3-D).

        ``start, stop`` of the window are its bounding box.  Membership is
        decided per row of cells along the last axis: for the row's fixed
        coordinates the half-width ``w = sqrt(radius^2 - d^2)`` (``d`` the
        distance across the row) selects the cells whose last coordinate lies
        in ``center +- w``, with the same rounding rule as
        :meth:`index_range`.  The fast controller's kernels compute the same
        runs with the same arithmetic (``descswarm_geo._row_kernels._span``), so
        both paths use the same cells; ``tests/test_fast.py`` checks the two
        rules against each other cell for cell, circle-edge cases included.
        An infinite radius gives the whole grid.
        """
        c = np.asarray(center, dtype=float)[: self.dim]
        box = self.window(c, radius)
        if not math.isfinite(radius) or box.size == 0:
            return box
        if _box_inside(box, c, float(radius), self.lo, self.step):
            return box
        keep = _ball_mask(box.points, c, float(radius), self.lo[-1], self.step[-1],
                         (box.index % self.shape[-1]))
        return Window(box.start, box.stop, box.index[keep], box.points[keep])

    def memory_estimate(self, fields: int = 12, bytes_per_value: int = 8) -> int:
        """Rough bytes needed for ``fields`` dense float fields on this grid."""
        return int(self.size) * int(fields) * int(bytes_per_value)
