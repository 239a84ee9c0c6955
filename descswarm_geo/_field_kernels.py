"""Numba kernels of the fast path on grid fields: d* over runs of cells, the effective-coverage
update, the cost sum and the obstacle descriptor (eq. 8) on the masks.

They are re-exported by :mod:`descswarm_geo._kernels`, which the fast path imports; the window
pass (descriptors on their windows) stays there. ``docs/fast-path.md`` explains both.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numba import prange

from ._kernel_args import _PARALLEL, _SERIAL

__all__ = [
    "cost_sum",
    "mask_weights",
    "obstacle_exact",
    "obstacle_update",
    "runs_dstar",
    "runs_effective",
    "runs_reset",
]


# ------------------------------------------------------------------- runs
@nb.njit(**_PARALLEL)
def runs_dstar(starts, stops, dstar, ds, cells, nchunk):
    """New target on runs: ``ds = dstar`` (0 on obstacle cells) and ``e += new ds - old ds``.

    Only cells whose target changes are touched.  Returns the change of
    sum f sigma per chunk.
    """
    e, obst, imp, has_imp = cells.error, cells.on_obstacle, cells.importance, cells.has_importance
    gfree, gobs = cells.clip_free, cells.clip_obstacle
    out = np.zeros(nchunk)
    nr = starts.shape[0]
    for ch in prange(nchunk):
        acc = 0.0
        for j in range(ch, nr, nchunk):
            a, b = starts[j], stops[j]
            dsr, dr, er, obr = dstar[a:b], ds[a:b], e[a:b], obst[a:b]
            for c in range(dr.shape[0]):
                if obr[c]:
                    new = 0.0
                    g = gobs
                else:
                    new = dsr[c]
                    g = gfree
                old = dr[c]
                if new == old:
                    continue
                dr[c] = new
                fo = max(er[c], g)
                ee = er[c] + (new - old)
                er[c] = ee
                fn = max(ee, g)
                acc += (fn * fn - fo * fo) * (imp[a + c] if has_imp else 1.0)
        out[ch] = acc
    return out


@nb.njit(**_PARALLEL)
def runs_reset(starts, stops, ds, e, dobs, nchunk):
    """Exact restart on runs: no coverage there, ``e = ds - d_obs``."""
    nr = starts.shape[0]
    for ch in prange(nchunk):
        for j in range(ch, nr, nchunk):
            a, b = starts[j], stops[j]
            er, dsr, dor = e[a:b], ds[a:b], dobs[a:b]
            for c in range(er.shape[0]):
                er[c] = dsr[c] - dor[c]


@nb.njit(**_PARALLEL)
def runs_effective(starts, stops, Z, dstar, D, ds, dobs, e, from_error, demand, dt, nchunk):
    """Effective coverage (eq. 7) on runs: ``Z += dt D``, ``d* = max(0, demand - Z)``.

    ``D`` is read from ``D``, or (``from_error``) taken as ``ds - d_obs - e``.
    """
    dfield, has_demand, demand0 = demand.field, demand.has_field, demand.value
    nr = starts.shape[0]
    for ch in prange(nchunk):
        for j in range(ch, nr, nchunk):
            a, b = starts[j], stops[j]
            Zr, dr = Z[a:b], dstar[a:b]
            dmr = dfield[a:b] if has_demand else dfield
            if from_error:
                dsr, dor, er = ds[a:b], dobs[a:b], e[a:b]
                for c in range(Zr.shape[0]):
                    z = Zr[c] + dt * (dsr[c] - dor[c] - er[c])
                    Zr[c] = z
                    dr[c] = max(0.0, (dmr[c] if has_demand else demand0) - z)
            else:
                Dr = D[a:b]
                for c in range(Zr.shape[0]):
                    z = Zr[c] + dt * Dr[c]
                    Zr[c] = z
                    dr[c] = max(0.0, (dmr[c] if has_demand else demand0) - z)


@nb.njit(**_PARALLEL)
def cost_sum(cells, nchunk):
    """``sum_c f(e_c) sigma_c`` over the whole grid (eqs. 12-15, dV left out)."""
    e, obst, imp, has_imp = cells.error, cells.on_obstacle, cells.importance, cells.has_importance
    gfree, gobs = cells.clip_free, cells.clip_obstacle
    G = e.shape[0]
    out = np.zeros(nchunk)
    step = (G + nchunk - 1) // nchunk
    for ch in prange(nchunk):
        a = min(G, ch * step)
        b = min(G, (ch + 1) * step)
        er, obr = e[a:b], obst[a:b]
        acc = 0.0
        if has_imp:
            ir = imp[a:b]
            for c in range(er.shape[0]):
                g = gobs if obr[c] else gfree
                f = max(er[c], g)
                acc += f * f * ir[c]
        else:
            for c in range(er.shape[0]):
                g = gobs if obr[c] else gfree
                f = max(er[c], g)
                acc += f * f
        out[ch] = acc
    # in chunk order: out.sum() in a parallel kernel is itself a parallel reduction, whose
    # grouping follows the thread count (fig6b's J differed between 1 and 2 threads)
    total = 0.0
    for ch in range(nchunk):
        total += out[ch]
    return total


# -------------------------------------------------------------- obstacles
@nb.njit(**_SERIAL)
def obstacle_update(masks, krows, dH, cells, dobs):
    """``d_obs += dH_k``, ``e -= dH_k`` on the cells of obstacles ``krows`` (eq. 8).

    Returns the change of sum f sigma.
    """
    indptr, indices = masks.indptr, masks.indices
    e, imp, has_imp, gobs = cells.error, cells.importance, cells.has_importance, cells.clip_obstacle
    acc = 0.0
    for t in range(krows.shape[0]):
        k = krows[t]
        h = dH[k]
        for q in range(indptr[k], indptr[k + 1]):
            c = indices[q]
            fo = max(e[c], gobs)
            ee = e[c] - h
            e[c] = ee
            dobs[c] += h
            fn = max(ee, gobs)
            acc += (fn * fn - fo * fo) * (imp[c] if has_imp else 1.0)
    return acc


@nb.njit(**_SERIAL)
def obstacle_exact(masks, H, dobs, obstacle_cells, ds, e):
    """Exact ``d_obs = masks^T H`` (eq. 8) and ``e = ds - d_obs`` on the obstacle cells (no
    coverage yet)."""
    indptr, indices = masks.indptr, masks.indices
    cells = obstacle_cells
    for t in range(cells.shape[0]):
        dobs[cells[t]] = 0.0
    K = indptr.shape[0] - 1
    for k in range(K):
        h = H[k]
        if h == 0.0:
            continue
        for q in range(indptr[k], indptr[k + 1]):
            dobs[indices[q]] += h
    for t in range(cells.shape[0]):
        c = cells[t]
        e[c] = ds[c] - dobs[c]


@nb.njit(**_PARALLEL)
def mask_weights(masks, krows, cells):
    """``sum_{c in Q_obs^k} f_e sigma`` for obstacles ``krows`` (u_obs, eq. 10; dV left out)."""
    indptr, indices = masks.indptr, masks.indices
    e, imp, has_imp, gobs = cells.error, cells.importance, cells.has_importance, cells.clip_obstacle
    n = krows.shape[0]
    out = np.zeros(n)
    for t in prange(n):
        k = krows[t]
        acc = 0.0
        for q in range(indptr[k], indptr[k + 1]):
            c = indices[q]
            ee = e[c]
            if ee > gobs:
                acc += 2.0 * ee * (imp[c] if has_imp else 1.0)
        out[t] = acc
    return out
