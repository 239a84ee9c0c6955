"""Numba kernel of :func:`._footprint.footprint_runs` (private).

The same cells, by the same arithmetic, as the NumPy version it replaces on
the moving-obstacle path (:func:`._footprint.footprint_runs`, kept as the reference
the tests compare it with): the even-odd row intervals of :func:`._footprint._row_intervals`
(the crossing of a ring edge with a row centre's height, computed as the NumPy
expression computes it, IEEE, no fast-math), then the column runs, found row
against row (the cells of row j not in row j - 1 start a column run, those of
row j - 1 not in row j end one), so the work stays proportional to the
footprints' boundary in cells.  One call for every moved obstacle of a step
replaces some forty NumPy calls (``docs/moving-obstacles.md``, "Cost").
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["column_runs", "footprint_runs_numba", "posed_column_runs", "posed_mask_changes",
           "run_change_cells"]
# (warm_up is not a kernel: fast.kernels_cached looks for the cache files of __all__)

#: numba options: serial, cached, exact IEEE arithmetic (no fastmath)
_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


@nb.njit(**_JIT)
def _crossings(seg, region, glo0, glo1, step0, step1, nx, ny):
    """Per (edge, row) crossing: region, row and x, in edge order (rows ascending)."""
    S = seg.shape[0]
    j0 = np.empty(S, np.int64)
    j1 = np.empty(S, np.int64)
    total = 0
    for s in range(S):
        ya = seg[s, 0, 1]
        yb = seg[s, 1, 1]
        lo = min(ya, yb)
        hi = max(ya, yb)
        a = min(max(np.ceil((lo - glo1) / step1 - 0.5) - 1.0, 0.0), float(ny))
        b = min(max(np.ceil((hi - glo1) / step1 - 0.5) + 1.0, 0.0), float(ny))
        j0[s] = int(a)
        j1[s] = max(int(b), int(a))
        total += j1[s] - j0[s]
    own = np.empty(total, np.int64)
    row = np.empty(total, np.int64)
    xs = np.empty(total)
    n = 0
    for s in range(S):
        xa = seg[s, 0, 0]
        ya = seg[s, 0, 1]
        xb = seg[s, 1, 0]
        yb = seg[s, 1, 1]
        lo = min(ya, yb)
        hi = max(ya, yb)
        for j in range(j0[s], j1[s]):
            y = glo1 + (j + 0.5) * step1
            if y >= lo and y < hi:
                own[n] = region[s]
                row[n] = j
                xs[n] = xa + (y - ya) / (yb - ya) * (xb - xa)
                n += 1
    return own[:n], row[:n], xs[:n]


@nb.njit(**_JIT)
def _intervals(own, row, xs, glo0, step0, nx, ny):
    """Sorted by (region, row, x), the crossings paired into merged cell intervals
    ``[i_lo, i_hi)`` per (region, row): arrays ``(key, i_lo, i_hi)``, ``key = region * (ny + 2)
    + row + 1`` (row -1 and row ny stay free for the sweep)."""
    n = xs.shape[0]
    by_x = np.argsort(xs, kind="mergesort")
    key = np.empty(n, np.int64)
    for t in range(n):
        key[t] = own[by_x[t]] * (ny + 2) + row[by_x[t]] + 1
    order = by_x[np.argsort(key, kind="mergesort")]
    m = n // 2
    k_out = np.empty(m, np.int64)
    lo_out = np.empty(m, np.int64)
    hi_out = np.empty(m, np.int64)
    c = 0
    for p in range(m):
        t0 = order[2 * p]
        a = xs[t0]
        b = xs[order[2 * p + 1]]
        il = int(min(max(np.ceil((a - glo0) / step0 - 0.5), 0.0), float(nx)))
        ih = int(min(max(np.floor((b - glo0) / step0 - 0.5) + 1.0, 0.0), float(nx)))
        if ih <= il:
            continue
        k = own[t0] * (ny + 2) + row[t0] + 1
        if c > 0 and k_out[c - 1] == k and il <= hi_out[c - 1]:  # touching or overlapping
            hi_out[c - 1] = max(hi_out[c - 1], ih)
        else:
            k_out[c] = k
            lo_out[c] = il
            hi_out[c] = ih
            c += 1
    return k_out[:c], lo_out[:c], hi_out[:c]


@nb.njit(**_JIT)
def _minus(a_lo, a_hi, a0, a1, b_lo, b_hi, b0, b1, out_i, n):
    """Append to ``out_i`` every i in the intervals ``a[a0:a1]`` and not in ``b[b0:b1]``
    (both sorted, disjoint); returns the new count."""
    q = b0
    for p in range(a0, a1):
        i = a_lo[p]
        end = a_hi[p]
        while i < end:
            while q < b1 and b_hi[q] <= i:
                q += 1
            if q < b1 and b_lo[q] <= i:
                i = b_hi[q]  # inside b: skip to its end
                continue
            stop = end if q >= b1 else min(end, b_lo[q])
            for v in range(i, stop):
                out_i[n] = v
                n += 1
            i = stop
    return n


@nb.njit(**_JIT)
def column_runs(seg, region, glo, step, nx, ny):
    """Cells of each region bounded by the ring edges ``seg`` ``(S, 2, 2)`` (``region`` (S,),
    ascending) as sorted, disjoint, merged runs of keys ``b * (G + 1) + c``, ``c = i * ny + j``:
    :func:`._footprint.footprint_runs`' output, computed in one pass."""
    G = nx * ny
    own, row, xs = _crossings(seg, region, glo[0], glo[1], step[0], step[1], nx, ny)
    key, ilo, ihi = _intervals(own, row, xs, glo[0], step[0], nx, ny)
    m = key.shape[0]
    # group the intervals by (region, row): [first[g], first[g + 1])
    first = np.empty(m + 1, np.int64)
    gkey = np.empty(m, np.int64)
    ng = 0
    for p in range(m):
        if p == 0 or key[p] != key[p - 1]:
            first[ng] = p
            gkey[ng] = key[p]
            ng += 1
    first[ng] = m
    # column-run starts (tag 1) at the cells of row j not in row j - 1, stops (tag 0) at the
    # cells of row j - 1 not in row j (the run ends before row j); ends of a region's rows
    # are compared with an empty row
    cap = 0
    for p in range(m):
        cap += 2 * (ihi[p] - ilo[p])
    buf = np.empty(max(cap, 1), np.int64)
    keys = np.empty(max(cap, 1), np.int64)
    nk = 0
    for g in range(ng):
        b = gkey[g] // (ny + 2)
        j = gkey[g] % (ny + 2) - 1
        below = g - 1 if g > 0 and gkey[g - 1] == gkey[g] - 1 else -1
        above = g + 1 if g + 1 < ng and gkey[g + 1] == gkey[g] + 1 else -1
        base = b * (G + 1)
        # side 0: starts in row j (tag 1); side 1: stops in row j + 1 (tag 0), the cells of
        # row j not in row j + 1
        for side in range(2):
            other = below if side == 0 else above
            o0 = first[other] if other >= 0 else 0
            o1 = first[other + 1] if other >= 0 else 0
            n = _minus(ilo, ihi, first[g], first[g + 1], ilo, ihi, o0, o1, buf, 0)
            for t in range(n):
                keys[nk] = 2 * (base + buf[t] * ny + j + side) + 1 - side
                nk += 1
    keys = np.sort(keys[:nk])
    half = nk // 2
    starts = np.empty(half, np.int64)
    stops = np.empty(half, np.int64)
    c = 0
    for p in range(half):
        s = keys[2 * p] >> 1
        e = keys[2 * p + 1] >> 1
        if c > 0 and s <= stops[c - 1]:  # a column's run meets the next column's
            stops[c - 1] = max(stops[c - 1], e)
        else:
            starts[c] = s
            stops[c] = e
            c += 1
    return starts[:c], stops[:c]


@nb.njit(**_JIT)
def run_change_cells(a_starts, a_stops, b_starts, b_stops):
    """``(A minus B, B minus A, A)`` as sorted cells, for two sets of integers given as sorted,
    disjoint runs: :func:`._footprint.run_changes` with its runs expanded
    (:func:`._footprint.expand_runs`), and A's cells, in one call; the work is the runs and
    the cells listed."""
    na = 0
    for p in range(a_starts.shape[0]):
        na += a_stops[p] - a_starts[p]
    nb_ = 0
    for p in range(b_starts.shape[0]):
        nb_ += b_stops[p] - b_starts[p]
    came = np.empty(na, np.int64)
    went = np.empty(nb_, np.int64)
    cells = np.empty(na, np.int64)
    n = 0
    for p in range(a_starts.shape[0]):
        for v in range(a_starts[p], a_stops[p]):
            cells[n] = v
            n += 1
    n_came = _minus(a_starts, a_stops, 0, a_starts.shape[0], b_starts, b_stops, 0,
                    b_starts.shape[0], came, 0)
    n_went = _minus(b_starts, b_stops, 0, b_starts.shape[0], a_starts, a_stops, 0,
                    a_starts.shape[0], went, 0)
    return came[:n_came], went[:n_went], cells


@nb.njit(**_JIT)
def _posed_edges(pts, who, ref, cos, sin, shift):
    """Edges ``pts`` (E, 2, 2) of the obstacles ``who`` (E,) turned by their yaw (``cos``,
    ``sin``) about ``ref`` and shifted by ``shift``: ``R(yaw) (x - ref) + (ref + shift)``, as
    ``MovingObstacles._moved_edges`` computes them in NumPy (the tests' reference)."""
    out = np.empty_like(pts)
    for e in range(pts.shape[0]):
        j = who[e]
        c = cos[j]
        s = sin[j]
        for v in range(2):
            r0 = pts[e, v, 0] - ref[j, 0]
            r1 = pts[e, v, 1] - ref[j, 1]
            out[e, v, 0] = (c * r0 - s * r1) + (ref[j, 0] + shift[j, 0])
            out[e, v, 1] = (s * r0 + c * r1) + (ref[j, 1] + shift[j, 1])
    return out


@nb.njit(**_JIT)
def _cuts(keys, n, stride):
    """Where each of the ``n`` obstacles' keys begin in the sorted ``keys``: (n + 1,)."""
    cut = np.empty(n + 1, np.int64)
    p = 0
    for j in range(n):
        while p < keys.shape[0] and keys[p] < j * stride:
            p += 1
        cut[j] = p
    cut[n] = keys.shape[0]
    return cut


@nb.njit(**_JIT)
def _local(keys, stride):
    out = np.empty_like(keys)
    for p in range(keys.shape[0]):
        out[p] = keys[p] % stride
    return out


@nb.njit(**_JIT)
def posed_column_runs(pts, who, ref, cos, sin, shift, glo, step, nx, ny):
    """:func:`column_runs` of the obstacles ``who`` whose map-frame edges ``pts`` are moved to
    their poses by :func:`_posed_edges`: the footprints every moving 2-D mask comes from."""
    return column_runs(_posed_edges(pts, who, ref, cos, sin, shift), who, glo, step, nx, ny)


@nb.njit(**_JIT)
def posed_mask_changes(pts, who, ref, cos, sin, shift, old_starts, old_stops, glo, step, nx, ny):
    """One step of the 2-D moving masks, in one call: the footprints of ``n = len(cos)``
    obstacles at their new poses (:func:`_posed_edges`, then :func:`column_runs`) against their
    old runs ``old_*`` (keys ``j (G + 1) + c``), as :func:`run_change_cells`.

    Returns the new runs, the new cells, the entered and the left cells, each in the
    obstacles' own flat cells (the key mod ``G + 1``) with per-obstacle cut indices
    ``(n + 1,)``: ``(starts, stops, run_cut, cells, cell_cut, came, came_cut, went,
    went_cut)``."""
    n = cos.shape[0]
    stride = nx * ny + 1
    starts, stops = posed_column_runs(pts, who, ref, cos, sin, shift, glo, step, nx, ny)
    came, went, cells = run_change_cells(starts, stops, old_starts, old_stops)
    return (_local(starts, stride), _local(stops, stride), _cuts(starts, n, stride),
            _local(cells, stride), _cuts(cells, n, stride), _local(came, stride),
            _cuts(came, n, stride), _local(went, stride), _cuts(went, n, stride))


def footprint_runs_numba(edges, grid):
    """:func:`._footprint.footprint_runs` (same arguments, same runs) by :func:`column_runs`.

    ``edges``: a sequence of ``(E_b, 2, 2)`` ring-edge arrays, one per region.
    """
    counts = [len(e) for e in edges]
    if not sum(counts):
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty.copy()
    seg = np.concatenate([np.asarray(e, dtype=float).reshape(-1, 2, 2) for e in edges])
    region = np.repeat(np.arange(len(edges), dtype=np.int64), counts)
    nx, ny = (int(v) for v in grid.shape)
    return column_runs(np.ascontiguousarray(seg, dtype=float),
                       np.ascontiguousarray(region, dtype=np.int64),
                       np.asarray(grid.lo, dtype=float), np.asarray(grid.step, dtype=float),
                       nx, ny)


def warm_up():
    """Compile (or load from numba's cache) every kernel of this module on a tiny square."""
    from ..grid import Grid

    g = Grid.from_bounds([[0, 0], [4, 3]], 0.25)
    square = np.array([[1, 1], [2, 1], [2, 2], [1, 2], [1, 1]], dtype=float)
    ring = np.ascontiguousarray(np.stack([square[:-1], square[1:]], axis=1))
    starts, stops = footprint_runs_numba([ring], g)
    run_change_cells(starts, stops, starts + 1, stops + 1)
    one = np.ones(1)
    args = (ring, np.zeros(4, dtype=np.int64), np.array([[1.5, 1.5]]), one, 0.0 * one,
            np.zeros((1, 2)))
    grid_args = (np.asarray(g.lo, dtype=float), np.asarray(g.step, dtype=float),
                 *(int(v) for v in g.shape))
    posed_column_runs(*args, *grid_args)
    posed_mask_changes(*args, starts, stops, *grid_args)
