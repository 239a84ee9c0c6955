"""Numba kernels behind :mod:`descswarm_geo.fast` (private).

Imported lazily by :class:`~descswarm_geo.fast.FastController`,
:class:`~descswarm_geo.task_target.TaskTarget` and
:meth:`~descswarm_geo.region.Region.from_boxes`: ``import descswarm_geo``
never imports numba.  Every kernel is compiled with ``cache=True`` so that a
process loads the machine code compiled by an earlier one.  The grid is seen
as three axes ``(n0, n1, n2)`` (a 2-D grid as ``(1, nx, ny)``), a *row* is a
pair ``(a0, a1)`` whose cells are contiguous, an *entry* is one agent's old
and new window; rows are processed in parallel in a fixed number of chunks
reduced in chunk order (results do not depend on the thread count).
Arguments are the named tuples of :mod:`descswarm_geo._kernel_args`,
descriptor parameters a structured array of
:data:`descswarm_geo.descriptors.KERNEL_PARAMS` read by field name, the
weight's clip levels those of :func:`descswarm_geo.controller.clip_levels`.
``docs/fast-path.md`` has the details.
"""

from __future__ import annotations

import os

# Worker threads that sleep between parallel regions instead of spinning.  On a
# loaded machine a spinning OpenMP worker uses up its time slice and every
# parallel region then waits a scheduler tick for it (measured: 4-24 ms per
# region instead of ~10 us).  Read when numba starts its thread pool (first
# parallel call); an explicit setting by the user wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba as nb
import numpy as np
from numba import prange

from ._field_kernels import (
    cost_sum,
    mask_weights,
    obstacle_exact,
    obstacle_update,
    runs_dstar,
    runs_effective,
    runs_reset,
)
from ._kernel_args import _PARALLEL, _SERIAL
from ._row_kernels import (
    _box_row,
    _gauss_move,
    _gauss_peaks,
    _gauss_task,
    _row_runs,
    _sort_merge,
    _union_update,
    _vdot,
    _vdot3,
)
from ._sigmoid_kernels import exp_neg, sigmoid_row

#: sha256 (first 16 hex digits) of _sigmoid_kernels.py and _row_kernels.py, whose functions
#: window_pass inlines.
#: numba keys a cached kernel on the text of its own file only: a change there must change
#: this file too, or processes would load a window_pass built from the old callees
#: (tests/test_kernel_cache.py checks it)
SIGMOID_KERNELS_SHA256 = "13be2cc1da98931f"
ROW_KERNELS_SHA256 = "846b7220f80a30fc"
from .descriptors import KIND_FOV, KIND_GAUSSIAN, KIND_SIGMOID

__all__ = [
    "KIND_FOV",
    "KIND_GAUSSIAN",
    "KIND_SIGMOID",
    "build_rows",
    "cost_sum",
    "entry_order",
    "gaussian_tables",
    "gaussian_tables_parallel",
    "incremental_entries",
    "mask_weights",
    "obstacle_exact",
    "obstacle_update",
    "rows_to_runs",
    "runs_dstar",
    "runs_effective",
    "runs_reset",
    "window_pass",
]

# the decorator flags (no fast-math: see _kernel_args) are shared with _field_kernels

#: consecutive rows a chunk processes before moving on (locality of the per-row table
#: reads); blocks are dealt to the chunks in turn (load balance)
ROW_BLOCK = 32

@nb.njit(inline="always", **_SERIAL)
def _agent_tables(i, agents, states, lo, hi, table_offset, layout, tab, dtab):
    """:func:`gaussian_tables` of agent ``i``."""
    kind, par = agents.kind, agents.params
    st, off = states, table_offset
    lo3, step3, dim = layout.lo, layout.step, layout.dim
    if kind[i] != KIND_GAUSSIAN:
        return
    s2 = par[i].sigma2
    for a in range(3):
        o = off[i, a] - lo[i, a]
        if a == 0 and dim == 2:
            if hi[i, 0] > lo[i, 0]:
                tab[o + lo[i, 0]] = 1.0
                dtab[o + lo[i, 0]] = 0.0
            continue
        # slices from 0 (a loop indexing tab[o + k] keeps numba's wrap-around test of
        # negative indices, which stops vectorisation)
        k0, n = lo[i, a], hi[i, a] - lo[i, a]
        t = tab[off[i, a]:off[i, a] + n]
        dt = dtab[off[i, a]:off[i, a] + n]
        q0, h, p = lo3[a], step3[a], st[i, a]
        for j in range(n):
            d = q0 + (k0 + j + 0.5) * h - p
            t[j] = exp_neg(-0.5 * (d * d) / s2)
            dt[j] = d


@nb.njit(**_SERIAL)
def gaussian_tables(agents, states, lo, hi, table_offset, layout, tab, dtab):
    """Per-axis tables of the separable Gaussian windows.

    For Gaussian agent i (state ``states[i]``, box ``[lo[i], hi[i])``) and
    axis a, at ``table_offset[i, a] + k - lo[i, a]`` for k in the window:
    ``dtab = q_a(k) - p_a`` and ``tab = exp(-dtab^2 / (2 sigma^2))`` (the window value is
    ``A * t0 * t1 * t2``; the exponential is ``exp_neg``, which vectorises, within 2 ulp of
    NumPy's); the dummy axis of a 2-D grid gets ``tab = 1`` and ``dtab = 0``.
    """
    for i in range(agents.kind.shape[0]):
        _agent_tables(i, agents, states, lo, hi, table_offset, layout, tab, dtab)


@nb.njit(**_PARALLEL)
def gaussian_tables_parallel(agents, states, lo, hi, table_offset, layout, tab, dtab):
    """:func:`gaussian_tables`, the agents in parallel (the same numbers: each agent's tables
    are its own), for swarms with enough table cells to pay for a parallel region
    (:data:`descswarm_geo.fast.PARALLEL_TABLES_MIN`)."""
    for i in prange(agents.kind.shape[0]):
        _agent_tables(i, agents, states, lo, hi, table_offset, layout, tab, dtab)


# ------------------------------------------------------------------ rows
@nb.njit(inline="always", **_SERIAL)
def _entry_rows(olo, ohi, nlo, nhi, s):
    """``(has old box, has new box, l0, h0, l1, h1)``: the rows ``[l0, h0) x [l1, h1)`` that entry
    ``s``'s boxes span (an empty range when it has neither)."""
    ho = ohi[s, 0] > olo[s, 0] and ohi[s, 1] > olo[s, 1] and ohi[s, 2] > olo[s, 2]
    hn = nhi[s, 0] > nlo[s, 0] and nhi[s, 1] > nlo[s, 1] and nhi[s, 2] > nlo[s, 2]
    if ho and hn:
        return (
            ho,
            hn,
            min(olo[s, 0], nlo[s, 0]),
            max(ohi[s, 0], nhi[s, 0]),
            min(olo[s, 1], nlo[s, 1]),
            max(ohi[s, 1], nhi[s, 1]),
        )
    if ho:
        return ho, hn, olo[s, 0], ohi[s, 0], olo[s, 1], ohi[s, 1]
    if hn:
        return ho, hn, nlo[s, 0], nhi[s, 0], nlo[s, 1], nhi[s, 1]
    return ho, hn, olo[s, 0], olo[s, 0], olo[s, 1], olo[s, 1]


@nb.njit(**_SERIAL)
def build_rows(olo, ohi, nlo, nhi, order, n0, n1):
    """Rows crossed by entries, and per row the entries crossing it.

    An entry is an agent's old box ``[olo, ohi)`` and new box ``[nlo, nhi)``
    (3-axis layout, either may be empty); it crosses the rows of either.

    Parameters
    ----------
    olo, ohi, nlo, nhi : (E, 3) int64
    order : (E,) int64
        Order to list the entries in (by where they start along axis 2, so
        that each row's list is nearly sorted).

    Returns
    -------
    rows : (R,) int64 flat row indices, increasing
    ptr : (R + 1,) int64
    seg : (ptr[-1],) int64 entry indices, per row in ``order``
    maxcount : int
    """
    nrows = n0 * n1
    cnt = np.zeros(nrows + 1, np.int64)
    E = order.shape[0]
    for t in range(E):
        s = order[t]
        ho, hn, l0, h0, l1, h1 = _entry_rows(olo, ohi, nlo, nhi, s)
        for a0 in range(l0, h0):
            for a1 in range(l1, h1):
                ino = ho and olo[s, 0] <= a0 < ohi[s, 0] and olo[s, 1] <= a1 < ohi[s, 1]
                inn = hn and nlo[s, 0] <= a0 < nhi[s, 0] and nlo[s, 1] <= a1 < nhi[s, 1]
                if ino or inn:
                    cnt[a0 * n1 + a1 + 1] += 1
    nact = 0
    maxcount = 0
    for r in range(nrows):
        c = cnt[r + 1]
        if c > 0:
            nact += 1
            maxcount = max(maxcount, c)
    rows = np.empty(nact, np.int64)
    ptr = np.zeros(nact + 1, np.int64)
    where = np.empty(nrows, np.int64)
    j = 0
    for r in range(nrows):
        c = cnt[r + 1]
        if c > 0:
            rows[j] = r
            ptr[j + 1] = ptr[j] + c
            where[r] = ptr[j]
            j += 1
    seg = np.empty(ptr[nact], np.int64)
    # the same row test as the counting pass, written out: as an inlined helper returning
    # the "or" of both boxes it made this function 13x slower (agents1000: 2.5 -> 32 ms)
    for t in range(E):
        s = order[t]
        ho, hn, l0, h0, l1, h1 = _entry_rows(olo, ohi, nlo, nhi, s)
        for a0 in range(l0, h0):
            for a1 in range(l1, h1):
                ino = ho and olo[s, 0] <= a0 < ohi[s, 0] and olo[s, 1] <= a1 < ohi[s, 1]
                inn = hn and nlo[s, 0] <= a0 < nhi[s, 0] and nlo[s, 1] <= a1 < nhi[s, 1]
                if ino or inn:
                    r = a0 * n1 + a1
                    seg[where[r]] = s
                    where[r] += 1
    return rows, ptr, seg, maxcount


@nb.njit(**_SERIAL)
def incremental_entries(ost, olo, ohi, ooff, ovoff, nst, nlo, nhi, noff, nvoff):
    """The entries of an incremental window pass, from every agent's previous window (``o*``:
    state, box, table and value offsets) and new one (``n*``).

    Agent i is entry i: old window removed, new one added, or its new window's task term
    only (``skip``) when state and box are unchanged.  An agent whose new box does not meet
    its old one (both non-empty) is two entries, i with the new box only and one more, after
    the N agents in agent order, with the old box only.  Returns the E entries' agents and
    skip flags, then their old sides' boxes, table offsets, states and value offsets, then
    their new sides' (an empty side: the box 0).
    """
    N = ost.shape[0]
    moved = np.empty(N, np.bool_)
    split = np.zeros(N, np.bool_)
    E = N
    for i in range(N):
        same = True
        for a in range(ost.shape[1]):
            if ost[i, a] != nst[i, a]:
                same = False
        meet = True
        full_o = True
        full_n = True
        for a in range(3):
            if olo[i, a] != nlo[i, a] or ohi[i, a] != nhi[i, a]:
                same = False
            if not max(olo[i, a], nlo[i, a]) < min(ohi[i, a], nhi[i, a]):
                meet = False
            full_o = full_o and ohi[i, a] > olo[i, a]
            full_n = full_n and nhi[i, a] > nlo[i, a]
        moved[i] = not same
        if moved[i] and not meet and full_o and full_n:
            split[i] = True
            E += 1
    eag = np.empty(E, np.int64)
    skip = np.zeros(E, np.bool_)
    olo2 = np.zeros((E, 3), np.int64)
    ohi2 = np.zeros((E, 3), np.int64)
    ooff2 = np.empty((E, 3), np.int64)
    ost2 = np.empty((E, ost.shape[1]))
    ovoff2 = np.empty(E, np.int64)
    nlo2 = np.zeros((E, 3), np.int64)
    nhi2 = np.zeros((E, 3), np.int64)
    noff2 = np.empty((E, 3), np.int64)
    nst2 = np.empty((E, nst.shape[1]))
    nvoff2 = np.empty(E, np.int64)
    j = N
    for i in range(N):
        for side in range(2 if split[i] else 1):
            s = i if side == 0 else j
            eag[s] = i
            keep_old = moved[i] and (side == 1 or not split[i])
            keep_new = side == 0
            skip[s] = side == 0 and not moved[i]
            for a in range(3):
                if keep_old:
                    olo2[s, a] = olo[i, a]
                    ohi2[s, a] = ohi[i, a]
                if keep_new:
                    nlo2[s, a] = nlo[i, a]
                    nhi2[s, a] = nhi[i, a]
                ooff2[s, a] = ooff[i, a]
                noff2[s, a] = noff[i, a]
            for a in range(ost.shape[1]):
                ost2[s, a] = ost[i, a]
                nst2[s, a] = nst[i, a]
            ovoff2[s] = ovoff[i]
            nvoff2[s] = nvoff[i]
            if side == 1:
                j += 1
    return eag, skip, olo2, ohi2, ooff2, ost2, ovoff2, nlo2, nhi2, noff2, nst2, nvoff2


@nb.njit(**_SERIAL)
def entry_order(olo, ohi, nlo, nhi):
    """The entries by where their boxes start along axis 2 (the new box's start for an entry
    with no old box, the old one's with no new box, else the smaller), ties in entry order:
    each row's list of :func:`build_rows` then comes nearly sorted."""
    E = olo.shape[0]
    key = np.empty(E, np.int64)
    for s in range(E):
        empty_o = ohi[s, 0] <= olo[s, 0] or ohi[s, 1] <= olo[s, 1] or ohi[s, 2] <= olo[s, 2]
        empty_n = nhi[s, 0] <= nlo[s, 0] or nhi[s, 1] <= nlo[s, 1] or nhi[s, 2] <= nlo[s, 2]
        if empty_o:
            key[s] = nlo[s, 2]
        elif empty_n:
            key[s] = olo[s, 2]
        else:
            key[s] = min(olo[s, 2], nlo[s, 2])
    return np.argsort(key, kind="mergesort").astype(np.int64)


@nb.njit(**_SERIAL)
def rows_to_runs(rows, ptr, seg, lo, hi, n2):
    """Disjoint sorted runs ``[start, stop)`` of flat indices covered by the boxes ``[lo, hi)``.

    ``rows, ptr, seg`` from :func:`build_rows` with the boxes as new boxes.
    """
    total = ptr[rows.shape[0]]
    starts = np.empty(total, np.int64)
    stops = np.empty(total, np.int64)
    n = 0
    for j in range(rows.shape[0]):
        base = rows[j] * n2
        first = n
        for t in range(ptr[j], ptr[j + 1]):
            s = seg[t]
            starts[n] = lo[s, 2]
            stops[n] = hi[s, 2]
            n += 1
        m = _sort_merge(starts[first:n], stops[first:n], n - first)
        for t in range(first, first + m):
            starts[t] += base
            stops[t] += base
        n = first + m
    return starts[:n].copy(), stops[:n].copy()


# ------------------------------------------------------------ window pass
@nb.njit(**_PARALLEL)
def window_pass(cells, layout, row_lists, entry_agent, old, new, skip, agents, nchunk, sigmoid,
                block):
    """Move every agent's descriptor from its old to its new window, in one pass per row.

    ``cells`` (its error updated in place), ``layout``, ``row_lists`` (from
    :func:`build_rows` over the old and new boxes), ``entry_agent`` (E,) the
    agent of each entry, ``old``/``new`` the entries' :class:`Windows` before
    and after the move (either may be an empty box), ``skip`` (E,) the
    entries that did not move (task term only), ``agents``.  A window is the
    agent's cells within ``agents.radius[i]`` (:meth:`Grid.ball`): on each
    row, the run of :func:`_span` inside the window's box ``[lo, hi)``.

    Per row: (1) the change of coverage ``dv`` of every entry crossing the
    row is accumulated in a row buffer (new window added, old subtracted, in
    one sweep where they overlap); (2) on the union of the entries' runs
    ``e -= dv`` (D is not stored: it is ``d* - d_obs - e``), the change of
    ``sum f(e) sigma`` is accumulated and the buffer becomes ``w = f_e
    sigma`` (dV left out); (3) each entry whose new window crosses the row
    accumulates its agent's ``sum_c w dd/dp`` (the task term of eq. 10).

    ``sigmoid``: None when no agent has a sigmoid kind (their code is then left out of the
    compiled kernel: numba prunes a branch on an argument that is None at compile time, so
    a Gaussian-only mission compiles about half as much), else True.

    ``block``: None (row by row), or B: rows in sub-blocks of B rows, steps (1) and (3) entry by
    entry over a sub-block's rows, so that an entry's axis-2 tables are read once for B rows
    (``row_lists.rank`` orders the merged lists); for Gaussian-only swarms (``sigmoid`` None)
    with more tables per row than the caches hold (:data:`descswarm_geo.fast.BLOCK_MIN_BYTES`).
    Each row gets its entries in its own order and each agent its rows in row order, so the
    bits are those of the row-by-row pass (an agent's task term comes from one entry: the
    old-only entry of a far jump has no new runs). Like ``sigmoid``, each value type is its own
    compiled kernel, holding only its own path.

    Returns
    -------
    dJ : (nchunk,) change of sum f sigma per chunk
    U : (nchunk, N, 4) partial u_task per chunk, state layout
        (2-D: x, y, theta; 3-D: x, y, z, psi), dV left out.
    """
    # e: error; obst: known-obstacle flags; imp, has_imp: importance; gfree, gobs: clip levels
    e, obst, imp, has_imp = cells.error, cells.on_obstacle, cells.importance, cells.has_importance
    gfree, gobs = cells.clip_free, cells.clip_obstacle
    n1, n2, lo3, step3, dim = layout.n1, layout.n2, layout.lo, layout.step, layout.dim
    # seg: the entries crossing each row
    rows, ptr, seg, maxcount = row_lists.rows, row_lists.ptr, row_lists.entries, row_lists.maxcount
    rank = row_lists.rank
    if block is not None and sigmoid is not None:
        raise ValueError("window_pass: sub-blocks are for Gaussian-only swarms (sigmoid None)")
    eag = entry_agent
    # o*: old side, n*: new side (lo, hi boxes; off table offsets; st states; tab tables;
    # voff, vals: the sigmoid entries' values on their boxes)
    olo, ohi, ooff, ost, tab_old = old.lo, old.hi, old.table_offset, old.state, old.table
    ovoff, ovals, nvoff, nvals = old.value_offset, old.values, new.value_offset, new.values
    nlo, nhi, noff, nst, tab_new, dtab_new = (
        new.lo,
        new.hi,
        new.table_offset,
        new.state,
        new.table,
        new.dtable,
    )
    rad, kind, par = agents.radius, agents.kind, agents.params
    N = kind.shape[0]
    nrows = rows.shape[0]
    dJ = np.zeros(nchunk)
    U = np.zeros((nchunk, N, 4))
    lo2 = lo3[2]
    step2 = step3[2]
    nblocks = (nrows + ROW_BLOCK - 1) // ROW_BLOCK
    E = olo.shape[0]
    wsig = 0  # widest new box of a sigmoid entry (its row of gradients)
    for s in range(E):
        if kind[eag[s]] != KIND_GAUSSIAN:
            wsig = max(wsig, nhi[s, 2] - nlo[s, 2])
    for ch in prange(nchunk):
        # change of sum f sigma over this chunk's rows, in row order
        jacc = 0.0
        # the cell centres along axis 2: the task term's offsets q - p are computed from them,
        # as gaussian_tables computes dtab (the same operations, the same bits), rather than
        # read from dtab: with many agents a row's tables do not fit in L2, and one table
        # fewer to stream per entry is 6-12 % of agents1000's window pass (issue 16)
        xs = np.empty(n2)
        for c in range(n2):
            xs[c] = lo2 + (c + 0.5) * step2
        mine = (nblocks - ch + nchunk - 1) // nchunk if ch < nblocks else 0
        mc = max(maxcount, 1)
        if block is None:
            buf = np.empty(n2)
            sp0 = np.empty(2 * mc, np.int64)
            sp1 = np.empty(2 * mc, np.int64)
            os0 = np.empty(mc, np.int64)
            os1 = np.empty(mc, np.int64)
            ns0 = np.empty(mc, np.int64)
            ns1 = np.empty(mc, np.int64)
            # per entry of the row (sigmoid kinds), the gradient on its new run
            grads = np.empty((mc if wsig > 0 else 1, 4, max(wsig, 1)))
            for jj in range(mine * ROW_BLOCK):
                j = (ch + (jj // ROW_BLOCK) * nchunk) * ROW_BLOCK + jj % ROW_BLOCK
                if j >= nrows:
                    continue
                r = rows[j]
                a0 = r // n1
                a1 = r - a0 * n1
                q0 = lo3[0] + (a0 + 0.5) * step3[0]
                q1 = lo3[1] + (a1 + 0.5) * step3[1]
                base = r * n2
                p0 = ptr[j]
                # (0) each entry's old and new runs on this row, and their union
                ns = _row_runs(p0, ptr[j + 1], seg, eag, rad, olo, ohi, ost, nlo, nhi, nst, a0,
                               a1, lo3, step3, dim, os0, os1, ns0, ns1, sp0, sp1, buf)
                # (1) coverage change
                for t in range(p0, ptr[j + 1]):
                    s = seg[t]
                    u = t - p0
                    i = eag[s]
                    if skip[s] and kind[i] == KIND_GAUSSIAN:
                        continue
                    ob0 = os0[u]
                    ob1 = os1[u]
                    nb0 = ns0[u]
                    nb1 = ns1[u]
                    ino = ob1 > ob0
                    inn = nb1 > nb0
                    if not (ino or inn):
                        continue
                    if kind[i] == KIND_GAUSSIAN:
                        po, pn = _gauss_peaks(par[i].peak, s, a0, a1, ino, inn, tab_old, ooff,
                                              olo, tab_new, noff, nlo)
                        oo = ooff[s, 2] - olo[s, 2]  # old table index of cell c: oo + c
                        no = noff[s, 2] - nlo[s, 2]
                        _gauss_move(buf, tab_old, oo, ob0, ob1, po, tab_new, no, nb0, nb1, pn)
                    elif sigmoid is not None:
                        # sigmoid kinds: the old values are those the previous call stored
                        if ino and not skip[s]:
                            vo = ovoff[s] + _box_row(olo, ohi, s, a0, a1)
                            bo = buf[ob0:ob1]  # slices from 0: the loop vectorises
                            vs = ovals[vo + ob0 : vo + ob1]
                            for c in range(ob1 - ob0):
                                bo[c] -= vs[c]
                        if inn:
                            vn = nvoff[s] + _box_row(nlo, nhi, s, a0, a1)
                            sigmoid_row(buf, nvals, vn, grads[u], nb0, nb1, not skip[s], kind[i],
                                        par[i], nst[s], q0, q1, lo2, step2, dim)
                # (2) D, e, J and w on the union
                jacc += _union_update(e, obst, imp, has_imp, gfree, gobs, base, sp0, sp1, ns,
                                      buf)
                # (3) task term of the agents whose new window crosses the row
                for t in range(p0, ptr[j + 1]):
                    u = t - p0
                    b0 = ns0[u]
                    b1 = ns1[u]
                    if b1 <= b0:
                        continue
                    s = seg[t]
                    i = eag[s]
                    if kind[i] == KIND_GAUSSIAN:
                        _gauss_task(U, ch, i, s, a0, a1, b0, b1, buf, par[i].peak,
                                    par[i].inv_sigma2, nst[s, 2], tab_new, dtab_new, noff, nlo,
                                    xs, dim)
                    elif sigmoid is not None:
                        gu = grads[u]
                        ws = buf[b0:b1]
                        nc = ws.shape[0]
                        if dim == 3:
                            U[ch, i, 0] += _vdot(ws, gu[0][:nc])
                        g1, g2, gh = _vdot3(ws, gu[1][:nc], gu[2][:nc], gu[3][:nc])
                        a = 1 if dim == 3 else 0  # state index of axis 1
                        U[ch, i, a] += g1
                        U[ch, i, a + 1] += g2
                        U[ch, i, a + 2] += gh
        else:
            # sub-blocks of `block` rows, entry by entry (Gaussian entries only): an entry's
            # axis-2 tables are read once for all its rows of the sub-block, not once a row;
            # each row still receives its entries in its own order, and each agent its rows in
            # row order, so the result has the same bits as row by row (docs/fast-path.md,
            # "Sub-blocks")
            bufs = np.empty((block, n2))
            sp0s = np.empty((block, 2 * mc), np.int64)
            sp1s = np.empty((block, 2 * mc), np.int64)
            os0s = np.empty((block, mc), np.int64)
            os1s = np.empty((block, mc), np.int64)
            ns0s = np.empty((block, mc), np.int64)
            ns1s = np.empty((block, mc), np.int64)
            nsb = np.empty(block, np.int64)
            cur = np.empty(block, np.int64)
            # the sub-block's entries (ment, in the rows' common order) and for each its
            # (row, position in the row's list) pairs mb, mu[mstart[m]:mstart[m + 1]]
            ment = np.empty(block * mc, np.int64)
            mstart = np.empty(block * mc + 1, np.int64)
            mb = np.empty(block * mc, np.int64)
            mu = np.empty(block * mc, np.int64)
            for blk in range(mine):
                jb = (ch + blk * nchunk) * ROW_BLOCK
                je = min(jb + ROW_BLOCK, nrows)
                for j0 in range(jb, je, block):
                    nbr = min(block, je - j0)
                    # (0) per row: each entry's old and new runs, their union, cleared
                    for b in range(nbr):
                        j = j0 + b
                        r = rows[j]
                        a0 = r // n1
                        a1 = r - a0 * n1
                        p0 = ptr[j]
                        ns = _row_runs(p0, ptr[j + 1], seg, eag, rad, olo, ohi, ost, nlo, nhi,
                                       nst, a0, a1, lo3, step3, dim, os0s[b], os1s[b], ns0s[b],
                                       ns1s[b], sp0s[b], sp1s[b], bufs[b])
                        nsb[b] = ns
                        cur[b] = p0
                    # merge the rows' lists (each in build_rows' order, rank) into one
                    nm = 0
                    q = 0
                    while True:
                        best = -1
                        for b in range(nbr):
                            if cur[b] < ptr[j0 + b + 1]:
                                rk = rank[seg[cur[b]]]
                                if best < 0 or rk < best:
                                    best = rk
                        if best < 0:
                            break
                        mstart[nm] = q
                        for b in range(nbr):
                            if cur[b] < ptr[j0 + b + 1] and rank[seg[cur[b]]] == best:
                                ment[nm] = seg[cur[b]]
                                mb[q] = b
                                mu[q] = cur[b] - ptr[j0 + b]
                                q += 1
                                cur[b] += 1
                        nm += 1
                    mstart[nm] = q
                    # (1) coverage change, entry by entry over its rows
                    for m in range(nm):
                        s = ment[m]
                        i = eag[s]
                        if skip[s]:
                            continue
                        A = par[i].peak
                        oo = ooff[s, 2] - olo[s, 2]
                        no = noff[s, 2] - nlo[s, 2]
                        for qq in range(mstart[m], mstart[m + 1]):
                            b = mb[qq]
                            u = mu[qq]
                            r = rows[j0 + b]
                            a0 = r // n1
                            a1 = r - a0 * n1
                            ob0 = os0s[b, u]
                            ob1 = os1s[b, u]
                            nb0 = ns0s[b, u]
                            nb1 = ns1s[b, u]
                            ino = ob1 > ob0
                            inn = nb1 > nb0
                            if not (ino or inn):
                                continue
                            po, pn = _gauss_peaks(A, s, a0, a1, ino, inn, tab_old, ooff, olo,
                                                  tab_new, noff, nlo)
                            _gauss_move(bufs[b], tab_old, oo, ob0, ob1, po, tab_new, no, nb0, nb1,
                                        pn)
                    # (2) D, e, J and w on each row's union
                    for b in range(nbr):
                        jacc += _union_update(e, obst, imp, has_imp, gfree, gobs,
                                              rows[j0 + b] * n2, sp0s[b], sp1s[b], nsb[b],
                                              bufs[b])
                    # (3) task term, entry by entry over its rows (in row order)
                    for m in range(nm):
                        s = ment[m]
                        i = eag[s]
                        y = nst[s, 2]
                        for qq in range(mstart[m], mstart[m + 1]):
                            b = mb[qq]
                            u = mu[qq]
                            b0 = ns0s[b, u]
                            b1 = ns1s[b, u]
                            if b1 <= b0:
                                continue
                            r = rows[j0 + b]
                            a0 = r // n1
                            _gauss_task(U, ch, i, s, a0, r - a0 * n1, b0, b1, bufs[b],
                                        par[i].peak, par[i].inv_sigma2, y, tab_new, dtab_new,
                                        noff, nlo, xs, dim)
        dJ[ch] = jacc
    return dJ, U
