"""Sets of grid cells as disjoint, sorted runs of flat indices (:class:`Region`).

The fast controller (:mod:`descswarm_geo.fast`) and the incremental task
target (:mod:`descswarm_geo.task_target`) say with them where a field may
have changed.  :meth:`Region.from_boxes` uses the numba kernels (imported on
first use); everything else is NumPy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

__all__ = ["Region"]

#: runs longer than this are split so that one long run is still shared by the threads
_PIECE = 1 << 14


@dataclass(frozen=True, eq=False)
class Region:
    """A set of grid cells as disjoint, sorted runs of flat indices.

    Attributes
    ----------
    G : int
        Number of cells of the grid the region lives on.
    starts, stops : ndarray of shape (R,), int64
        Run j holds the flat indices ``starts[j] <= c < stops[j]``; runs are
        disjoint and sorted.

    Examples
    --------
    >>> r = Region.from_indices(10, [7, 2, 3, 4, 3])
    >>> r.starts.tolist(), r.stops.tolist(), r.size
    ([2, 7], [5, 8], 4)
    >>> Region.empty(10).size, Region.everything(10).size
    (0, 10)
    """

    G: int
    starts: np.ndarray
    stops: np.ndarray

    @classmethod
    def empty(cls, G: int) -> Region:
        """No cell."""
        z = np.zeros(0, dtype=np.int64)
        return cls(int(G), z, z.copy())

    @classmethod
    def everything(cls, G: int) -> Region:
        """Every cell."""
        return cls(int(G), np.zeros(1, dtype=np.int64), np.full(1, int(G), dtype=np.int64))

    @classmethod
    def from_indices(cls, G: int, index) -> Region:
        """The cells with the given flat indices (any order, repeats allowed)."""
        idx = np.unique(np.asarray(index).reshape(-1))
        if idx.size == 0:
            return cls.empty(G)
        if not np.issubdtype(idx.dtype, np.integer):
            raise ConfigError(
                f"changed: expected flat cell indices (integers), got dtype {idx.dtype}"
            )
        if idx[0] < 0 or idx[-1] >= G:
            raise ConfigError(
                f"changed: flat cell indices must be in [0, {G}), got {idx[0]} .. {idx[-1]}"
            )
        idx = idx.astype(np.int64)
        brk = np.flatnonzero(np.diff(idx) != 1)
        starts = np.concatenate([idx[:1], idx[brk + 1]])
        stops = np.concatenate([idx[brk] + 1, idx[-1:] + 1])
        return cls(int(G), starts, stops)

    @classmethod
    def from_boxes(cls, grid, start, stop) -> Region:
        """The union of boxes of cells, ``start[b] <= multi-index < stop[b]`` per axis.

        Parameters
        ----------
        grid : Grid
        start, stop : array_like of shape (B, m), int
            Per-axis index ranges, as :meth:`Grid.index_range` returns them.
        """
        lo = np.atleast_2d(np.asarray(start, dtype=np.int64))
        hi = np.atleast_2d(np.asarray(stop, dtype=np.int64))
        if lo.shape != hi.shape or lo.shape[1] != grid.dim:
            raise ConfigError(
                f"boxes: start and stop must both be (B, {grid.dim}), got {lo.shape} and {hi.shape}"
            )
        lo3, hi3 = boxes_3axis(grid, lo, hi)
        return runs_of_boxes(grid, lo3, hi3)

    @property
    def size(self) -> int:
        """Number of cells."""
        return int(np.sum(self.stops - self.starts))

    def indices(self) -> np.ndarray:
        """Flat indices ``(size,)``, increasing."""
        lengths = self.stops - self.starts
        if lengths.size == 0:
            return np.zeros(0, dtype=np.int64)
        first = np.repeat(self.starts - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
        return first + np.arange(int(lengths.sum()), dtype=np.int64)

    def pieces(self, length: int = _PIECE):
        """``(starts, stops)`` with runs longer than ``length`` split (for parallel kernels)."""
        n = self.stops - self.starts
        if n.size == 0 or n.max() <= length:
            return self.starts, self.stops
        parts = np.maximum(1, -(-n // length))
        owner = np.repeat(np.arange(n.size), parts)
        k = np.arange(owner.size) - np.repeat(np.cumsum(parts) - parts, parts)
        starts = self.starts[owner] + k * length
        stops = np.minimum(starts + length, self.stops[owner])
        return starts.astype(np.int64), stops.astype(np.int64)


def boxes_3axis(grid, lo, hi):
    """Per-axis boxes ``(B, m)`` to the kernels' 3-axis layout ``(B, 3)``."""
    if grid.dim == 3:
        return np.ascontiguousarray(lo, dtype=np.int64), np.ascontiguousarray(hi, dtype=np.int64)
    B = lo.shape[0]
    lo3 = np.zeros((B, 3), dtype=np.int64)
    hi3 = np.ones((B, 3), dtype=np.int64)
    lo3[:, 1:] = lo
    hi3[:, 1:] = hi
    return lo3, hi3


def shape_3axis(grid):
    """The grid's shape in the kernels' 3-axis layout (a 2-D grid gets a dummy axis 0)."""
    return (1, *grid.shape) if grid.dim == 2 else tuple(grid.shape)


def runs_of_boxes(grid, lo3, hi3) -> Region:
    """The union of boxes ``[lo3, hi3)`` (B, 3) in the 3-axis layout, as a :class:`Region`."""
    from . import _kernels as k

    n0, n1, n2 = shape_3axis(grid)
    if lo3.shape[0] == 0:
        return Region.empty(grid.size)
    order = np.argsort(lo3[:, 2], kind="stable").astype(np.int64)
    none = np.zeros_like(lo3)
    rows, ptr, seg, _ = k.build_rows(none, none, lo3, hi3, order, n0, n1)
    starts, stops = k.rows_to_runs(rows, ptr, seg, lo3, hi3, n2)
    return Region(grid.size, starts, stops)


