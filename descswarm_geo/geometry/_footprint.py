r"""Footprints of 2-D regions on a grid as runs of flat cells, and set operations on runs.

A footprint is the set of cells whose centre lies in a region bounded by ring
edges (exteriors and holes).  :func:`scanline_keys` lists those cells (the
reference); :func:`footprint_runs` gives the same cells as sorted, disjoint,
merged runs ``[start, stop)`` of flat indices, with work proportional to the
region's boundary, not its area: on a grid with flat index ``i * ny + j`` a
column's cells are one contiguous run, so a disc of radius R cells is about 2R
runs.  :func:`run_changes` compares two footprints run against run, and
:func:`expand_runs` lists the cells of runs (``docs/moving-obstacles.md``).

Examples
--------
>>> from descswarm_geo.grid import Grid
>>> grid = Grid.from_bounds([[0, 0], [4, 4]], 1.0)   # centres 0.5 .. 3.5, ny = 4
>>> square = np.array([[1, 1], [3, 1], [3, 3], [1, 3], [1, 1]], dtype=float)
>>> ring = np.stack([square[:-1], square[1:]], axis=1)
>>> starts, stops = footprint_runs([ring], grid)
>>> starts.tolist(), stops.tolist()
([5, 9], [7, 11])
>>> expand_runs(starts, stops).tolist() == scanline_keys([ring], grid).tolist()
True
"""

from __future__ import annotations

import numpy as np

__all__ = ["cells_to_runs", "expand_runs", "footprint_runs", "run_changes", "scanline_keys"]


def _row_intervals(edges, grid):
    """Cell intervals of each region along the grid rows (constant y).

    Returns ``(own, j, i_lo, i_hi)``, int64 arrays: region ``own`` holds the
    cells ``(i, j)`` with ``i_lo <= i < i_hi`` (non-empty intervals only, sorted
    by region, row and x; within a row two intervals may touch or share a cell).

    Even-odd rule along each grid row: every edge is crossed by the rows whose
    centre height lies in its y-range (half-open, so a vertex counts once);
    sorted by (region, row, x), each row's crossings pair up into the
    x-intervals inside (a closed ring crosses a row an even number of times),
    and the cells whose centre lies in an interval (ends included) are in.
    The work is the (edge, row) crossings.  Centres exactly on a horizontal
    edge may fall either way (the backends count the boundary in).
    """
    empty = (np.zeros(0, dtype=np.int64),) * 4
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
    keep = i_hi > i_lo
    return own[keep].astype(np.int64), j[keep], i_lo[keep], i_hi[keep]


def scanline_keys(edges, grid) -> np.ndarray:
    """Cells whose centre lies in each region bounded by ``edges``, as sorted keys.

    The reference for :func:`footprint_runs`: the row intervals of
    :func:`_row_intervals` (the rule is stated there) expanded to every cell and
    sorted, so the work is proportional to the regions' area.

    Parameters
    ----------
    edges : sequence of ndarray of shape (E_b, 2, 2), length B
        The ring edges (exteriors and holes) of each region, world coordinates.
    grid : Grid
        A 2-D grid.

    Returns
    -------
    ndarray of int64
        ``b * G + c`` for every cell c in region b, sorted (so grouped by
        region); a cell shared by two touching intervals of a row is listed twice.
    """
    own, j, i_lo, i_hi = _row_intervals(edges, grid)
    length = i_hi - i_lo
    total = int(length.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    ny = int(grid.shape[1])
    which = np.repeat(np.arange(length.size), length)
    i = i_lo[which] + np.arange(total) - np.repeat(np.cumsum(length) - length, length)
    return np.sort(own[which] * int(grid.size) + i * ny + j[which])


def expand_runs(starts, stops) -> np.ndarray:
    """Every integer of the runs ``[starts, stops)``, in run order ``(sum(stops - starts),)``.

    Sorted when the runs are sorted and disjoint; a copy, no sort.
    """
    n = np.asarray(stops, dtype=np.int64) - np.asarray(starts, dtype=np.int64)
    total = int(n.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    return np.arange(total, dtype=np.int64) + np.repeat(starts - (np.cumsum(n) - n), n)


def _where(u, sel):
    """Merged runs ``(starts, stops)`` of the segments ``[u_k, u_(k+1))`` with ``sel[k]``."""
    x = sel.view(np.int8)
    d = np.empty_like(x)
    d[0] = x[0]
    np.subtract(x[1:], x[:-1], out=d[1:])
    return u[d == 1], u[d == -1]


_CODE = np.arange(4, dtype=np.int64)  # start of A, stop of A, start of B, stop of B
_STEP = np.array([1, -1, 2, -2], dtype=np.int64)  # what each does to (in A) + 2 (in B)


def cells_to_runs(cells):
    """Sorted unique cells ``(n,)`` as sorted, disjoint, merged runs ``(starts, stops)``.

    Examples
    --------
    >>> s, e = cells_to_runs(np.array([2, 3, 4, 9, 11, 12]))
    >>> s.tolist(), e.tolist()
    ([2, 9, 11], [5, 10, 13])
    """
    c = np.asarray(cells, dtype=np.int64)
    if c.size == 0:
        return c.copy(), c.copy()
    cut = np.flatnonzero(np.diff(c) != 1) + 1
    return c[np.concatenate([[0], cut])], c[np.concatenate([cut - 1, [c.size - 1]])] + 1


def run_changes(a_starts, a_stops, b_starts, b_stops):
    """Runs of ``A minus B`` and of ``B minus A``, by one sweep over the run ends.

    Parameters
    ----------
    a_starts, a_stops, b_starts, b_stops : ndarray of int
        Two sets of integers as sorted, disjoint runs ``[start, stop)``.

    Returns
    -------
    (starts, stops), (starts, stops)
        Sorted, disjoint, merged runs of the integers in A but not B, and in B
        but not A.  The work is the number of runs, not the integers they cover.

    Examples
    --------
    >>> (s, e), (t, f) = run_changes(np.array([0, 10]), np.array([5, 12]),
    ...                              np.array([3]), np.array([11]))
    >>> s.tolist(), e.tolist(), t.tolist(), f.tolist()
    ([0, 11], [3, 12], [5], [10])
    """
    n = [len(x) for x in (a_starts, a_stops, b_starts, b_stops)]
    if not sum(n):
        empty = np.zeros(0, dtype=np.int64)
        return (empty, empty), (empty, empty)
    # the run ends with what they are in the two low bits, in one sort
    key = np.concatenate([a_starts, a_stops, b_starts, b_stops]).astype(np.int64) << 2
    key = np.sort(key | np.repeat(_CODE, n))
    pos = key >> 2
    state = np.cumsum(_STEP[key & 3])  # (in A) + 2 (in B) after each end
    last = np.flatnonzero(np.append(pos[1:] != pos[:-1], True))  # after all ends at a position
    u, state = pos[last], state[last]
    return _where(u, state == 1), _where(u, state == 2)


def footprint_runs(edges, grid):
    """Cells of each region bounded by ``edges`` as sorted runs of keys, work ∝ boundary.

    Parameters
    ----------
    edges : sequence of ndarray of shape (E_b, 2, 2), length B
        The ring edges (exteriors and holes) of each region, world coordinates.
    grid : Grid
        A 2-D grid of shape ``(nx, ny)``, flat cell index ``c = i * ny + j``.

    Returns
    -------
    starts, stops : ndarray of int64
        Sorted, disjoint, merged runs ``[start, stop)`` of keys ``b * (G + 1) + c``
        for the cells c of region b (the stride G + 1 keeps the regions' runs
        apart); :func:`expand_runs` of them is :func:`scanline_keys`' cells
        (with ``b * (G + 1)`` for ``b * G``, each cell once).

    Notes
    -----
    The same cells as :func:`scanline_keys`, by the same row intervals (so the
    same rule for centres on the boundary), turned into column runs without
    listing the cells: with the row intervals as runs A of the row-major key
    ``j * nx + i``, the cells that start a column run are ``A minus (A + nx)``
    (in the footprint, the cell below not) and those that end one (exclusive)
    ``(A + nx) minus A``; there are as many of each as column runs, and sorted by
    the flat index they pair up into the runs.  The work is the crossings, the
    row intervals and the column runs (sorting the runs' ends), all ∝ the
    boundary in cells.  A column scan (lines x = const) would be as cheap but
    counts centres on the boundary differently (half-open in x, closed in y).
    """
    own, j, i_lo, i_hi = _row_intervals(edges, grid)
    empty = np.zeros(0, dtype=np.int64)
    if not own.size:
        return empty, empty
    nx, ny = (int(v) for v in grid.shape)
    span = (ny + 2) * nx  # per region in the row-major key: rows 0..ny after the shift
    base = own * span + j * nx
    # the intervals come sorted by (region, row, x), their starts and stops both ascending
    # (two in a row share at most a cell): merging the overlapping and touching ones makes
    # them the canonical runs A
    a_s, a_e = _merge_sorted(base + i_lo, base + i_hi)
    (s, e), (t, f) = run_changes(a_s, a_e, a_s + nx, a_e + nx)
    # starts (tag 1) and stops (tag 0) in flat order in one sort; a stop sorts before a start
    # at the same cell, so they alternate start, stop, start, ...
    tag = np.repeat(np.array([1, 0], dtype=np.int64), [int((e - s).sum()), int((f - t).sum())])
    b, r = np.divmod(expand_runs(np.concatenate([s, t]), np.concatenate([e, f])), span)
    row, i = np.divmod(r, nx)
    key = np.sort(2 * (b * (int(grid.size) + 1) + i * ny + row) + tag) >> 1
    # a column run that reaches the top touches the next column's run from the bottom
    return _merge_sorted(key[0::2], key[1::2])


def _merge_sorted(starts, stops):
    """Runs with ascending starts and ascending stops, each starting at or before the stop of
    the one before it joined into one (sorted, disjoint, merged)."""
    cut = starts[1:] > stops[:-1]
    if cut.all():
        return starts, stops
    return (np.concatenate([starts[:1], starts[1:][cut]]),
            np.concatenate([stops[:-1][cut], stops[-1:]]))
